"""A residual agent's scripted base, run alone: its features' policy with a zero residual.

The ``local_residual`` and ``line_fit`` features each carry a scripted base action (probe,
estimate the direction, pull along it) that a residual policy corrects. With the residual
at zero that base is a non-privileged controller of its own (``estimate_line``,
``fit_line``); this class is the one wrapper both use, so the controller and the agents'
base are the same code by construction.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from flexdisassembly.task import TaskConfig


class ResidualBaseController:
    """Batched: ``reset(n)``, then ``controller(obs (n, 5), info) -> actions (n, 3)``.

    Subclasses name their features class (``features_class``); keyword arguments are that
    class's, and the task's step and extraction distance come from ``config``.
    """

    privileged = False
    name: ClassVar[str]
    features_class: ClassVar[type]

    def __init__(self, config: TaskConfig, **kwargs: Any):
        self.config = config
        self.features = self.features_class(horizon=config.horizon, max_step=config.max_step,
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
