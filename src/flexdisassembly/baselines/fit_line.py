"""``fit_line``: a scripted, non-privileged controller built on the least-squares direction fit.

Out along the door normal until the force clears the noise, an arc at that radius until
the readings bracket the estimate, then the pull along the running estimate
(:class:`~flexdisassembly.observation.line_fit.LineFitResidual` with a zero residual). The
estimate is the maximum-likelihood direction under white sensor noise with a bias, the
robot's motion term and a first-order lag fitted as nuisances, so it is the scripted
controller meant to hold under the sim gap; it is also the ``line_fit`` agents' base.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.observation.line_fit import LineFitResidual
from flexdisassembly.task import TaskConfig


class FitLineController:
    """Batched: ``reset(n)``, then ``controller(obs (n, 5), info) -> actions (n, 3)``.

    Keyword arguments are :class:`LineFitResidual`'s (``force_threshold``, ``probe_max``,
    ``nuisance``, ...); the task's step and extraction distance come from ``config``.
    """

    privileged = False
    name = "fit_line"

    def __init__(self, config: TaskConfig, **kwargs: Any):
        self.config = config
        self.features = LineFitResidual(horizon=config.horizon, max_step=config.max_step,
                                        extraction_distance=config.extraction_distance, **kwargs)
        self._fresh = True

    def reset(self, n: int) -> None:
        del n
        self._fresh = True

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if self._fresh:
            self.features.reset(obs)
            self._fresh = False
        else:
            self.features.push(obs)
        return self.features.to_world(np.zeros((len(obs), 3)))
