"""Per-episode random draws, shared by the single and the vector environment.

Each sub-environment owns one numpy ``Generator`` (the single env's ``np_random``;
sub-env ``i`` of a vector env seeded with ``s`` gets the generator of seed ``s + i``,
as Gymnasium's ``SyncVectorEnv`` does). Draws are taken in blocks of
:data:`EPISODES_PER_BLOCK` episodes with one generator call per block, so a vector env
of 65,536 elements resets without a Python loop per episode, and a single env with the
same seed consumes exactly the same numbers. A perturbed task
(:attr:`~flexdisassembly.task.TaskConfig.perturbed`) draws its levels after the other
draws of a block, so its elements, starts and noise are those of the clean task.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from flexdisassembly.physics.perturbations import LEVEL_FIELDS, Levels, draw_levels
from flexdisassembly.scenarios import K_MAX, PHI_LIMIT_DEG, Scenario
from flexdisassembly.task import TaskConfig

#: Episodes drawn per generator call. Part of the random stream's definition: the
#: single and the vector env must use the same value to stay equal.
EPISODES_PER_BLOCK = 16
#: Uniforms per episode: k, phi, and the start offset (x, y, z).
UNIFORMS_PER_EPISODE = 5


class EpisodeDraws(NamedTuple):
    """The random content of a batch of new episodes."""

    k: np.ndarray
    """Elastic constants (N/m), shape ``(n,)``."""
    phi_deg: np.ndarray
    """Extraction angles (deg), shape ``(n,)``."""
    offset: np.ndarray
    """Start positions relative to G (m), shape ``(n, 3)``."""
    noise: np.ndarray | None
    """Standard normals for the force sensor, ``(n, horizon + 1)``; None without noise."""
    levels: Levels | None = None
    """The episodes' perturbation levels, shape ``(n,)`` each; None for the paper's task."""
    drift: np.ndarray | None = None
    """Standard normals of the sensor drift, ``(n, horizon + 1)``; None for the paper's task."""


class EpisodeSampler:
    """Draws episodes for ``len(generators)`` sub-environments."""

    def __init__(self, generators: list[np.random.Generator], scenario: Scenario, config: TaskConfig):
        self.scenario = scenario
        self.config = config
        self.generators = list(generators)
        n = len(self.generators)
        self._uniform = np.zeros((n, EPISODES_PER_BLOCK, UNIFORMS_PER_EPISODE))
        self._with_noise = config.noise_max > 0
        self._normal = np.zeros((n, EPISODES_PER_BLOCK, config.horizon + 1)) if self._with_noise else None
        self._perturbed = config.perturbed
        self._ranges = {name: config.level_range(name) for name in LEVEL_FIELDS}
        if self._perturbed:  # level uniforms; bias normal + drift normals
            self._level_u = np.zeros((n, EPISODES_PER_BLOCK, len(LEVEL_FIELDS)))
            self._level_n = np.zeros((n, EPISODES_PER_BLOCK, config.horizon + 2))
        self._next = np.full(n, EPISODES_PER_BLOCK, dtype=np.int64)

    def set_generator(self, i: int, generator: np.random.Generator) -> None:
        """Replace sub-env ``i``'s generator (a reseed) and drop its unused draws."""
        self.generators[i] = generator
        self._next[i] = EPISODES_PER_BLOCK

    def draw(self, idx: np.ndarray) -> EpisodeDraws:
        """Draw one new episode for each sub-environment in ``idx`` (unique indices)."""
        idx = np.asarray(idx, dtype=np.int64)
        for i in idx[self._next[idx] >= EPISODES_PER_BLOCK]:
            gen = self.generators[i]
            self._uniform[i] = gen.random((EPISODES_PER_BLOCK, UNIFORMS_PER_EPISODE))
            if self._with_noise:
                self._normal[i] = gen.standard_normal((EPISODES_PER_BLOCK, self.config.horizon + 1))
            if self._perturbed:
                self._level_u[i] = gen.random((EPISODES_PER_BLOCK, len(LEVEL_FIELDS)))
                self._level_n[i] = gen.standard_normal((EPISODES_PER_BLOCK, self.config.horizon + 2))
            self._next[i] = 0
        slot = self._next[idx]
        u = self._uniform[idx, slot]
        self._next[idx] = slot + 1
        k, phi = self.scenario.sample(u[:, 0], u[:, 1])
        offset = self.config.start_offset * (2.0 * u[:, 2:5] - 1.0)
        noise = self._normal[idx, slot] if self._with_noise else None
        levels = drift = None
        if self._perturbed:
            normals = self._level_n[idx, slot]
            levels, drift = draw_levels(self._ranges, self._level_u[idx, slot], normals[:, 0]), normals[:, 1:]
        return EpisodeDraws(np.asarray(k, dtype=np.float64), np.asarray(phi, dtype=np.float64), offset, noise,
                            levels, drift)


#: Keys of ``reset(options=...)`` that fix an episode's element or start.
OVERRIDE_KEYS = ("k", "offset", "phi_deg")


def override_draws(options: dict[str, Any], k: np.ndarray, phi_deg: np.ndarray, offset: np.ndarray,
                   radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``reset(options=...)`` applied to a batch of ``n`` draws (``k``, ``phi_deg``: ``(n,)``,
    ``offset``: ``(n, 3)``), each value checked against what the task admits (the
    scenario's ranges, a finite start inside the workspace ball of ``radius``): one
    line naming the key and the range, for the single and the vector envs alike."""
    for key in options:
        if key not in OVERRIDE_KEYS:
            raise ValueError(f"reset options: unknown key {key!r}; allowed: {', '.join(OVERRIDE_KEYS)}")
    n = len(k)

    def values(key: str, shape: tuple[int, ...]) -> np.ndarray:
        try:
            return np.broadcast_to(np.asarray(options[key], dtype=np.float64), shape).copy()
        except (TypeError, ValueError):
            raise ValueError(f"reset options: {key} must be numbers of shape {shape[1:] or '()'} or {shape}, "
                             f"got {options[key]!r}") from None

    if "k" in options:
        k = values("k", (n,))
        if not np.all((k > 0) & (k <= K_MAX)):  # NaN fails too
            raise ValueError(f"reset options: k must be in (0, {K_MAX:g}] (N/m), got {options['k']!r}")
    if "phi_deg" in options:
        phi_deg = values("phi_deg", (n,))
        if not np.all(np.abs(phi_deg) <= PHI_LIMIT_DEG):
            raise ValueError(f"reset options: phi_deg must be in [-{PHI_LIMIT_DEG:g}, {PHI_LIMIT_DEG:g}] (deg), "
                             f"got {options['phi_deg']!r}")
    if "offset" in options:
        offset = values("offset", (n, 3))
        if not np.all(np.linalg.norm(offset, axis=-1) <= radius):  # NaN fails too
            raise ValueError(f"reset options: offset must be 3 finite numbers with |offset| <= {radius:g} m "
                             f"(the workspace radius), got {options['offset']!r}")
    return k, phi_deg, offset
