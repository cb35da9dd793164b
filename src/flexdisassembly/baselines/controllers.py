"""Scripted controllers: the reference paths and a classical force-feedback competitor.

Every controller is a batched policy: ``reset(n)`` before an episode batch, then
``controller(obs, info) -> actions`` with ``obs`` of shape ``(n, 5)`` and the vector
env's ``info`` (privileged controllers read the true ``phi_deg`` from it).

* ``ideal``: straight along the true preferred direction to ``d_s`` (privileged).
* ``deg45``: straight to ``d_s`` along a direction 45 deg off ``p`` in the horizontal
  plane (privileged; the paper's "deviated trajectory").
* ``force_feedback``: finds the low-force direction from the sensed force alone (see
  :class:`ForceFeedbackController`).
* ``estimate_line``: probes near G, estimates the direction from the force readings and pulls
  along the estimated line (:mod:`flexdisassembly.baselines.estimate_line`; non-privileged).
* ``fit_line``: probes out until the force clears the noise and along an arc, fits the direction
  by least squares over every reading, pulls along it (:mod:`flexdisassembly.baselines.fit_line`;
  non-privileged).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.baselines.estimate_line import EstimateLineController
from flexdisassembly.baselines.fit_line import FitLineController
from flexdisassembly.task import TaskConfig


def toward(e: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """Normalised action moving straight from ``e`` to ``target``: the displacement is
    scaled as a whole (never clipped per axis, which would bend the path) and the
    target is reached exactly once it is within one step."""
    delta = target - e
    biggest = np.max(np.abs(delta), axis=-1, keepdims=True)
    return (delta / np.maximum(biggest, max_step)).astype(np.float32)


def unit(az: np.ndarray, el: np.ndarray) -> np.ndarray:
    """Unit vector at azimuth ``az`` and elevation ``el`` (rad), shape ``(n, 3)``."""
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


class StraightLineController:
    """Moves straight to ``d_s`` along the true direction turned by ``offset_deg``."""

    privileged = True

    def __init__(self, config: TaskConfig, offset_deg: float = 0.0, name: str = "ideal"):
        self.config = config
        self.offset_deg = float(offset_deg)
        self.name = name

    def reset(self, n: int) -> None:
        self._n = n

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if "phi_deg" not in info:
            raise KeyError(f"{self.name}: needs info['phi_deg'] (a privileged controller)")
        az = np.radians(np.asarray(info["phi_deg"], dtype=np.float64) + self.offset_deg)
        target = self.config.extraction_distance * unit(az, np.zeros_like(az))
        return toward(obs[:, :3].astype(np.float64), target, self.config.max_step)


# Phases of the force-feedback controller.
_OUT, _SEARCH, _PULL = 0, 1, 2


class ForceFeedbackController:
    """A classical, non-privileged controller: pattern search for the lowest force.

    It knows neither ``k`` nor ``p``, only what the agents see (position and sensed
    force). The force model is memoryless and, at a fixed distance from G, lowest
    along the preferred direction (``F = k d (1 + sin theta)`` in front, higher in the
    constrained zone), so the direction can be found by comparing forces on a sphere:

    1. **Out**: move to ``probe_radius`` (0.1 m) along the nominal direction (the door
       normal, ``nominal_phi_deg``).
    2. **Search**: a Hooke-Jeeves compass search over the direction's azimuth and
       elevation on that sphere. Each step moves to a trial direction ``center + s h``
       and reads the force; a lower force moves the centre there (and keeps going),
       a higher one tries the other side; when both sides of both angles fail the
       step ``h`` halves, from ``initial_step_deg`` down to ``final_step_deg``.
    3. **Pull**: straight out along the best direction to ``d_s`` and hold.

    A trial point counts as reached within ``arrival_tolerance`` (0.5 mm): the analytic
    env lands exactly, a robot arm settles to a few micrometres.

    Every search step costs one control step at a small distance (low force), so the
    whole search fits in the 50-step horizon. Limits: it finds the minimum only if the
    nominal direction is within 90 deg of ``p`` (beyond, the constrained-zone force is
    flat in angle; with the door normal as nominal direction that holds for every
    direction the task admits, |phi| <= 90 deg, edges included: docs/evaluation.md), and sensor noise larger than the force differences between trial
    directions (about ``k r sin h``) makes it stop early.
    """

    privileged = False
    name = "force_feedback"

    def __init__(
        self,
        config: TaskConfig,
        *,
        probe_radius: float = 0.1,
        initial_step_deg: float = 16.0,
        final_step_deg: float = 1.0,
        nominal_phi_deg: float = 0.0,
        search_elevation: bool = True,
        max_search_steps: int | None = None,
        arrival_tolerance: float = 5e-4,
    ):
        if not 0 < probe_radius < config.extraction_distance:
            raise ValueError(f"probe_radius: must be in (0, d_s={config.extraction_distance:.3g}) m, got {probe_radius!r}")
        if not 0 < final_step_deg <= initial_step_deg <= 90:
            raise ValueError(
                "initial_step_deg/final_step_deg: need 0 < final_step_deg <= initial_step_deg <= 90, "
                f"got {initial_step_deg!r}/{final_step_deg!r}"
            )
        if not arrival_tolerance > 0:
            raise ValueError(f"arrival_tolerance: must be > 0 m, got {arrival_tolerance!r}")
        self.config = config
        self.arrival_tolerance = float(arrival_tolerance)
        self.probe_radius = float(probe_radius)
        self.h0 = np.radians(initial_step_deg)
        self.h_min = np.radians(final_step_deg)
        self.nominal_az = np.radians(nominal_phi_deg)
        self.n_coords = 2 if search_elevation else 1
        # Leave enough steps to pull out to d_s after the search.
        pull_steps = int(np.ceil((config.extraction_distance - probe_radius) / config.max_step)) + 2
        default_cap = config.horizon - pull_steps - int(np.ceil(probe_radius / config.max_step)) - 1
        self.max_search_steps = max(0, default_cap if max_search_steps is None else int(max_search_steps))

    def reset(self, n: int) -> None:
        self.phase = np.full(n, _OUT)
        self.center = np.zeros((n, 2))  # (az, el) of the best direction so far
        self.center[:, 0] = self.nominal_az
        self.f_center = np.full(n, np.inf)
        self.trial = self.center.copy()
        self.h = np.full(n, self.h0)
        self.coord = np.zeros(n, dtype=np.int64)
        self.sign = np.ones(n)
        self.flipped = np.zeros(n, dtype=bool)
        self.failed = np.zeros((n, self.n_coords), dtype=bool)
        self.search_steps = np.zeros(n, dtype=np.int64)
        self.target = self.probe_radius * unit(self.center[:, 0], self.center[:, 1])

    def _propose(self, m: np.ndarray) -> None:
        """Next trial direction for the envs in mask ``m``: centre + sign * h on coord."""
        trial = self.center[m].copy()
        rows = np.arange(trial.shape[0])
        trial[rows, self.coord[m]] += self.sign[m] * self.h[m]
        trial[:, 1] = np.clip(trial[:, 1], -np.pi / 2 + 1e-3, np.pi / 2 - 1e-3)
        self.trial[m] = trial
        self.target[m] = self.probe_radius * unit(trial[:, 0], trial[:, 1])

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        e = obs[:, :3].astype(np.float64)
        f = obs[:, 3].astype(np.float64)
        # a trial point counts as reached within arrival_tolerance (a robot settles to
        # micrometres, not exactly)
        arrived = np.max(np.abs(self.target - e), axis=-1) < self.arrival_tolerance
        self.search_steps[self.phase == _SEARCH] += 1

        # Out -> search: the probe sphere is reached along the nominal direction.
        m = arrived & (self.phase == _OUT)
        if m.any():
            self.f_center[m] = f[m]
            self.phase[m] = _SEARCH
            self._propose(m)

        # Search: judge the trial direction just reached, propose the next one.
        m = arrived & (self.phase == _SEARCH) & ~m
        if m.any():
            better = m & (f < self.f_center)
            worse = m & ~better
            if better.any():
                self.center[better] = self.trial[better]
                self.f_center[better] = f[better]
                self.flipped[better] = False
                self.failed[better] = False
            flip = worse & ~self.flipped
            self.sign[flip] = -self.sign[flip]
            self.flipped[flip] = True
            exhausted = worse & ~flip
            if exhausted.any():
                idx = np.flatnonzero(exhausted)
                self.failed[idx, self.coord[idx]] = True
                all_failed = self.failed[idx].all(axis=1)
                self.h[idx[all_failed]] /= 2.0
                self.failed[idx[all_failed]] = False
                self.coord[idx] = (self.coord[idx] + 1) % self.n_coords
                self.sign[idx] = 1.0
                self.flipped[idx] = False
            done = m & ((self.h < self.h_min) | (self.search_steps >= self.max_search_steps))
            self.phase[done] = _PULL
            self.target[done] = self.config.extraction_distance * unit(self.center[done, 0], self.center[done, 1])
            self._propose(m & ~done)

        return toward(e, self.target, self.config.max_step)


CONTROLLERS = ("ideal", "deg45", "force_feedback", "estimate_line", "fit_line")


def make_controller(name: str, config: TaskConfig, **kwargs: Any):
    """A scripted controller by name (see :data:`CONTROLLERS`)."""
    if name == "ideal":
        return StraightLineController(config, 0.0, "ideal")
    if name == "deg45":
        return StraightLineController(config, 45.0, "deg45")
    if name == "force_feedback":
        return ForceFeedbackController(config, **kwargs)
    if name == "estimate_line":
        return EstimateLineController(config, **kwargs)
    if name == "fit_line":
        return FitLineController(config, **kwargs)
    raise ValueError(f"controller: unknown name {name!r}; allowed: {', '.join(CONTROLLERS)}")
