"""A ``policy.npz`` file as a batched policy, features included (numpy only).

``policy.npz`` (docs/deployment.md, "Policy file") holds the deterministic actor MLP and
its observation statistics; its optional ``features`` entry (a JSON text of the agent
config's ``features`` spec) names the agent-side features of
:mod:`flexdisassembly.observation.features`. With features, the network sees the feature
vector (and ``obs_mean``/``obs_var`` are its statistics) and its action is turned back
to the world frame by the feature object: the composition this class makes, and the
reference the ONNX runtime is checked against.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.observation.features import LocalFrameHistory
from flexdisassembly.agents.jax_backend.policy import JaxPolicy
from flexdisassembly.agents.policy_file import check_policy, features_spec, read_policy

__all__ = ["NpzPolicy", "features_spec", "read_arrays"]


def read_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Every array of a ``policy.npz``, checked by the one policy reader
    (:func:`flexdisassembly.agents.policy_file.read_policy`: no pickle, known activation
    and squash, shapes that chain, finite values): what evaluation and export use."""
    return read_policy(path)


class NpzPolicy:
    """``reset(n)`` / ``__call__(obs (n, 5), info) -> actions (n, 3)``: the MLP of a
    ``policy.npz`` behind its features (if any).

    Args:
        arrays: the file's arrays (:func:`read_arrays`).
        horizon: episode length, for features with a clock (50, the paper's).
    """

    def __init__(self, arrays: dict[str, np.ndarray], horizon: int = 50, name: str = "policy.npz"):
        check_policy(arrays, name)  # arrays from anywhere: checked as a file would be
        self.spec = features_spec(arrays, name)
        self.net = JaxPolicy(arrays, horizon)  # the MLP behind the features, as the training backend plays it
        self.features: LocalFrameHistory | None = self.net._features
        self.name = name

    @classmethod
    def from_file(cls, path: str | Path, horizon: int = 50) -> NpzPolicy:
        return cls(read_arrays(path), horizon, name=Path(path).name)

    @property
    def input_dim(self) -> int:
        return int(self.net.layers[0]["w"].shape[0])

    def reset(self, n: int) -> None:
        self.net.reset(n)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        return self.net(np.asarray(obs, dtype=np.float32), info)
