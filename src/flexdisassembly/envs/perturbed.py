"""The per-episode perturbation state of ``n`` numpy episodes (the single, vector and
MuJoCo envs): levels, sensor memory, the position before the step and the length of
the step's move (the sensor's motion term).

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
        self.motion = config.level_range("force_motion_gain") != (0.0, 0.0)  # else no step lengths to keep
        zeros = np.zeros(n)
        self.levels = Levels(zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(), np.zeros(n, np.int64),
                             zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(), np.ones(n), zeros.copy())
        self.sensor = sensor_start((n,), self.depth, np)
        self.drift = np.zeros((n, config.horizon + 1))
        self.d_prev = zeros.copy()
        self.e_prev = np.zeros((n, 3))
        self.fresh = np.ones(n, bool)  # no move yet in the episode
        self.moved = zeros.copy()
        self.reading = zeros.copy()

    def start(self, idx: np.ndarray, draws: EpisodeDraws) -> None:
        """New episodes in rows ``idx``: their drawn levels, a tared sensor, no previous distance."""
        for mine, drawn in zip(self.levels, draws.levels):
            mine[idx] = drawn
        self.drift[idx] = draws.drift
        for part in self.sensor:
            part[idx] = 0.0
        self.d_prev[idx] = 0.0
        self.fresh[idx] = True

    def before_move(self, ex: Any, ey: Any, ez: Any) -> None:
        """Remember the position and distance before the step (hysteresis: is the step
        unloading? the sensor's motion term: how far did it move?)."""
        self.d_prev = np.sqrt(np.asarray(ex) ** 2 + np.asarray(ey) ** 2 + np.asarray(ez) ** 2).reshape(self.d_prev.shape)
        if self.motion:
            self.e_prev = np.stack([np.asarray(v, dtype=np.float64).reshape(-1) for v in (ex, ey, ez)], axis=-1)
            self.fresh[:] = False

    def force(self, ex: Any, ey: Any, ez: Any, px: Any, py: Any, pz: Any, k: Any) -> ForceState:
        """The true force state under the episodes' force law (at the position after the
        step, whose length the next reading's motion term uses: 0 in a new episode)."""
        cfg = self.config
        if self.motion:
            e = np.stack([np.asarray(v, dtype=np.float64).reshape(-1) for v in (ex, ey, ez)], axis=-1)
            self.moved = np.where(self.fresh, 0.0, np.sqrt(np.sum((e - self.e_prev) ** 2, axis=-1)))
        return element_force(ex, ey, ez, px, py, pz, k, cfg.constraint_force, self.levels, self.d_prev,
                             cfg.extraction_distance)

    def read(self, rows: np.ndarray, true_force: np.ndarray, t: np.ndarray, noise: np.ndarray | None,
             moved: np.ndarray | None = None) -> np.ndarray:
        """Advance the sensor of ``rows`` by one reading of ``true_force`` (their values) at
        steps ``t``; returns every row's latest reading (rows not read keep theirs).
        ``moved``: the rows' step lengths (m; default: those :meth:`force` saw)."""
        levels = Levels(*(part[rows] for part in self.levels))
        state = type(self.sensor)(*(part[rows] for part in self.sensor))
        n = 0.0 if noise is None else noise[rows, t]
        moved = self.moved[rows] if moved is None else np.asarray(moved, dtype=np.float64)
        value, state = sensor_step(state, np.asarray(true_force, dtype=np.float64), levels, n, self.drift[rows, t], moved)
        for mine, new in zip(self.sensor, state):
            mine[rows] = new
        self.reading[rows] = value
        return self.reading
