"""Local planners: what extracts the seal at one grasp point.

The same policies as the analytic env, unchanged, named as everywhere else and resolved
by the one resolver (:func:`flexdisassembly.deployment.policy.load_policy`): a trained
agent (a run folder of either backend, ``pretrained:NAME``), a scripted controller
(``ideal``, ``force_feedback``, ``deg45``, ``estimate_line``) or a policy file. They see
``[ex, ey, ez, F, d]`` in the point's local frame and answer a normalised displacement in
that frame; the privileged ``ideal`` reads the point's configured direction from
``info["phi_deg"]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.deployment.policy import load_policy, run_label
from flexdisassembly.task import TaskConfig


class LocalPlanner:
    """A batched policy (``reset(n)``, ``policy(obs (n, 5), info) -> (n, 3)``) used one
    point at a time.

    Args:
        policy: the batched policy.
        name: shown in tables and the JSON.
        kind: ``"scripted"``, ``"agent"``, ``"npz"`` or ``"onnx"`` (:class:`~flexdisassembly.deployment.policy.Policy`'s).
    """

    def __init__(self, policy: Any, name: str, kind: str):
        self.policy = policy
        self.name = name
        self.kind = kind

    def reset(self) -> None:
        self.policy.reset(1)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        batch = {k: np.asarray([v]) for k, v in info.items() if np.isscalar(v)}
        a = self.policy(np.asarray(obs, dtype=np.float32)[None, :], batch)
        return np.asarray(a, dtype=np.float64).reshape(-1, 3)[0]


def make_local_planner(spec: str, task: TaskConfig | None = None) -> LocalPlanner:
    """``ideal``, ``force_feedback``, ``deg45``, ``estimate_line``, a run folder (RUN_DIR),
    ``pretrained:NAME`` or a policy file (``.npz``, ``.onnx``)."""
    policy = load_policy(spec, config=task or TaskConfig(), field="--local-planner")
    return LocalPlanner(policy, run_label(policy, spec), policy.kind)


__all__ = ["LocalPlanner", "make_local_planner"]
