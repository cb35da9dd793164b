"""Relative force-sensor noise at evaluation time, as a policy wrapper.

The environment's ``force_noise_std`` is absolute (N). A force/torque sensor's error
grows with the load, so the shipped-policy cards and the direction study also test
with noise *proportional* to the force: the policy reads ``F (1 + rel n)``,
``n ~ N(0, 1)`` (clipped at 0): :func:`flexdisassembly.observation.relative_noise.sensed_force`,
the formula (and range) the JAX backend's ``force_noise_rel`` trains with. Only what the policy sees changes; rewards and metrics keep the true force, as
with the environment's own noise.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.observation.relative_noise import noise_range, sensed_force

FORCE_COLUMN = 3  # observation [ex, ey, ez, F, d]


class RelativeForceNoise:
    """Wraps a batched policy (``reset(n)``, ``policy(obs, info)``); the noise stream
    restarts from ``seed`` at every ``reset``, so two evaluations draw the same noise."""

    def __init__(self, policy: Any, rel: float, seed: int = 0):
        if isinstance(rel, (list, tuple)):
            raise ValueError(f"rel: must be one number in [0, 1] (a fraction of the force), got {rel!r}")
        self.policy, self.rel, self.seed = policy, noise_range(rel, "rel")[0], int(seed)
        self.name = getattr(policy, "name", "policy")
        self.privileged = getattr(policy, "privileged", False)

    def reset(self, n: int) -> None:
        self._rng = np.random.default_rng(self.seed)
        self.policy.reset(n)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        noisy = np.array(obs, copy=True)
        f = noisy[:, FORCE_COLUMN]
        noisy[:, FORCE_COLUMN] = sensed_force(f, self.rel, self._rng.standard_normal(f.shape[0]))
        return self.policy(noisy, info)


__all__ = ["RelativeForceNoise"]
