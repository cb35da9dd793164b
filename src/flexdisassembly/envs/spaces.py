"""What one env id promises whatever its scenario: its spaces and its episode length.

A model saved against one env must load against an env of any other scenario or noise
level, so the spaces depend only on the task's geometry (workspace radius, constraint
force) and the admitted stiffness range, never on the scenario drawn from.

The envs truncate at ``horizon`` themselves (a task setting any ``gym.make`` may change),
so they are registered without a ``TimeLimit``, which would cut a longer horizon short;
:class:`HorizonSpec` writes the horizon into the spec ``make`` assigns, so tools that size
buffers or loops from ``env.spec.max_episode_steps`` see how long an episode really is.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium import spaces

from flexdisassembly import scenarios
from flexdisassembly.task import TaskConfig


def force_bound(config: TaskConfig) -> float:
    """The sensed force's range (N): the model's largest force in the workspace for any
    admitted element (constrained zone at the workspace radius, ``k = scenarios.K_MAX``).

    A reading above it (sensor noise on the stiffest element) saturates there, as a real
    force sensor does at the end of its range.
    """
    return float(np.float32(config.constraint_force + 2.0 * scenarios.K_MAX * config.workspace_radius))


def observation_space(config: TaskConfig) -> spaces.Box:
    """``[ex, ey, ez, F_ee, d]``: positions within the workspace, force up to :func:`force_bound`."""
    r = config.workspace_radius
    low = np.array([-r, -r, -r, 0.0, 0.0], dtype=np.float32)
    high = np.array([r, r, r, force_bound(config), r], dtype=np.float32)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def action_space() -> spaces.Box:
    return spaces.Box(low=-1.0, high=1.0, shape=(3,), dtype=np.float32)


class HorizonSpec:
    """Mixin (before ``gym.Env``/``VectorEnv``) for envs with a ``config.horizon``."""

    _spec: Any = None

    @property
    def spec(self) -> Any:
        return self._spec

    @spec.setter
    def spec(self, value: Any) -> None:
        if value is not None:
            value = dataclasses.replace(value, max_episode_steps=int(self.config.horizon))
        self._spec = value
