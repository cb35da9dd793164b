"""Local planners: what extracts the seal at one grasp point.

The same policies as the analytic env, unchanged: a trained agent (a run folder of either
backend, through :func:`flexdisassembly.agents.load_policy`) or a scripted controller
(:func:`flexdisassembly.baselines.make_controller`: ``ideal``, ``force_feedback``,
``deg45``). They see ``[ex, ey, ez, F, d]`` in the point's local frame and answer a
normalised displacement in that frame; the privileged ``ideal`` reads the point's
configured direction from ``info["phi_deg"]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.agents import load_policy
from flexdisassembly.agents.pretrained import resolve_run_dir
from flexdisassembly.baselines.controllers import CONTROLLERS, make_controller
from flexdisassembly.task import TaskConfig


class LocalPlanner:
    """A batched policy (``reset(n)``, ``policy(obs (n, 5), info) -> (n, 3)``) used one
    point at a time.

    Args:
        policy: the batched policy.
        name: shown in tables and the JSON.
        kind: ``"scripted"`` or ``"agent"``.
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
    """``ideal``, ``force_feedback``, ``deg45``, a run folder (RUN_DIR) or ``pretrained:NAME``."""
    task = task or TaskConfig()
    if spec in CONTROLLERS:
        return LocalPlanner(make_controller(spec, task), spec, "scripted")
    path = resolve_run_dir(spec)
    if not path.is_dir():
        raise FileNotFoundError(f"--local-planner: {spec!r} is neither a run folder, pretrained:NAME nor a scripted "
                                f"controller ({', '.join(CONTROLLERS)})")
    policy = load_policy(path)
    return LocalPlanner(policy, getattr(policy, "name", path.name), "agent")


__all__ = ["LocalPlanner", "make_local_planner"]
