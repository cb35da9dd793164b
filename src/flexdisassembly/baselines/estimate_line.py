"""``estimate_line``: a scripted, non-privileged controller built from the agents' direction estimate.

Probe three times near G (1.5 cm out), estimate the extraction direction from the force
readings as the ``local_estimate`` agents' features do
(:class:`~flexdisassembly.observation.features.LocalFrameEstimate`: the direction whose ``k``
estimates agree), then pull out along the estimated line, going back onto it in every
step (:func:`~flexdisassembly.observation.features.line_pull_action`); the estimate stops
moving once the readings that fix it are in. It is the ``local_residual`` agents' base
(their policy with a zero residual) and, alone, a second classical baseline beside
``force_feedback``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.observation.features import LocalFrameResidual
from flexdisassembly.task import TaskConfig


class EstimateLineController:
    """Batched: ``reset(n)``, then ``controller(obs (n, 5), info) -> actions (n, 3)``.

    Keyword arguments are :class:`LocalFrameResidual`'s (``probe``, ``probe_radius``,
    ``freeze_step``, ``history``, ...); the task's step and extraction distance come from ``config``.
    """

    privileged = False
    name = "estimate_line"

    def __init__(self, config: TaskConfig, **kwargs: Any):
        self.config = config
        self.features = LocalFrameResidual(horizon=config.horizon, max_step=config.max_step,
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
