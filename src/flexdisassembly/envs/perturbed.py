"""The per-episode perturbation state of ``n`` numpy episodes (the single, vector and
MuJoCo envs): levels, sensor memory and the distance before the step.

The formulas are :mod:`flexdisassembly.physics.perturbations`'; this class only keeps
their state between steps, row by row, so every numpy env runs them the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.envs.sampling import EpisodeDraws
from flexdisassembly.physics.force import ForceState
from flexdisassembly.physics.perturbations import Levels, element_force, sensor_start, sensor_step
from flexdisassembly.task import TaskConfig


class EpisodePerturbations:
    """Perturbation state of ``n`` episodes; rows restart with :meth:`start`."""

    def __init__(self, n: int, config: TaskConfig):
        self.config = config
        self.depth = config.level_range("force_delay")[1] + 1
        zeros = np.zeros(n)
        self.levels = Levels(zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(), np.zeros(n, np.int64),
                             zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(), np.ones(n))
        self.sensor = sensor_start((n,), self.depth, np)
        self.drift = np.zeros((n, config.horizon + 1))
        self.d_prev = zeros.copy()
        self.reading = zeros.copy()

    def start(self, idx: np.ndarray, draws: EpisodeDraws) -> None:
        """New episodes in rows ``idx``: their drawn levels, a tared sensor, no previous distance."""
        for mine, drawn in zip(self.levels, draws.levels):
            mine[idx] = drawn
        self.drift[idx] = draws.drift
        for part in self.sensor:
            part[idx] = 0.0
        self.d_prev[idx] = 0.0

    def before_move(self, ex: Any, ey: Any, ez: Any) -> None:
        """Remember the distance before the step (hysteresis: is the step unloading?)."""
        self.d_prev = np.sqrt(np.asarray(ex) ** 2 + np.asarray(ey) ** 2 + np.asarray(ez) ** 2).reshape(self.d_prev.shape)

    def force(self, ex: Any, ey: Any, ez: Any, px: Any, py: Any, pz: Any, k: Any) -> ForceState:
        """The true force state under the episodes' force law."""
        cfg = self.config
        return element_force(ex, ey, ez, px, py, pz, k, cfg.constraint_force, self.levels, self.d_prev,
                             cfg.extraction_distance)

    def read(self, rows: np.ndarray, true_force: np.ndarray, t: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """Advance the sensor of ``rows`` by one reading of ``true_force`` (their values) at
        steps ``t``; returns every row's latest reading (rows not read keep theirs)."""
        levels = Levels(*(part[rows] for part in self.levels))
        state = type(self.sensor)(*(part[rows] for part in self.sensor))
        n = 0.0 if noise is None else noise[rows, t]
        value, state = sensor_step(state, np.asarray(true_force, dtype=np.float64), levels, n, self.drift[rows, t])
        for mine, new in zip(self.sensor, state):
            mine[rows] = new
        self.reading[rows] = value
        return self.reading
