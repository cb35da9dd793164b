"""A ``policy.npz`` file as a batched policy, features included (numpy only).

``policy.npz`` (docs/deployment.md, "Policy file") holds the deterministic actor MLP and
its observation statistics; its optional ``features`` entry (a JSON text of the agent
config's ``features`` spec) names the agent-side features of
:mod:`flexdisassembly.agents.features`. With features, the network sees the feature
vector (and ``obs_mean``/``obs_var`` are its statistics) and its action is turned back
to the world frame by the feature object: the composition this class makes, and the
reference the ONNX runtime is checked against.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents.features import LocalFrameHistory
from flexdisassembly.agents.jax_backend.policy import JaxPolicy
from flexdisassembly.agents.sb3_export import POLICY_KEYS, read_npz


def read_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Every array of a ``policy.npz``, checked (no pickle; a missing, truncated or incomplete
    file is one clear line): the loader that evaluation uses."""
    return read_npz(path, POLICY_KEYS)


def features_spec(arrays: dict[str, np.ndarray]) -> dict[str, Any] | None:
    """The ``features`` spec of a ``policy.npz`` (None: the paper's observation)."""
    text = str(arrays["features"]) if "features" in arrays else ""
    if not text:
        return None
    try:
        spec = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"policy.npz: 'features' is not JSON ({exc}): {text[:80]!r}") from None
    if not isinstance(spec, dict):
        raise ValueError(f"policy.npz: 'features' must be a JSON object, got {text[:80]!r}")
    return None if spec.get("type", "paper") == "paper" else spec


class NpzPolicy:
    """``reset(n)`` / ``__call__(obs (n, 5), info) -> actions (n, 3)``: the MLP of a
    ``policy.npz`` behind its features (if any).

    Args:
        arrays: the file's arrays (:func:`read_arrays`).
        horizon: episode length, for features with a clock (50, the paper's).
    """

    def __init__(self, arrays: dict[str, np.ndarray], horizon: int = 50, name: str = "policy.npz"):
        self.spec = features_spec(arrays)  # checked here: a malformed spec is one clear line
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
