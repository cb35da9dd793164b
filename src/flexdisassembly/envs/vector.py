"""N extraction tasks stepped at once over numpy arrays (a native Gymnasium VectorEnv)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flexdisassembly import scenarios
from flexdisassembly.envs.perturbed import EpisodePerturbations
from flexdisassembly.envs.sampling import EpisodeSampler, override_draws
from flexdisassembly.envs.spaces import HorizonSpec, action_space, force_bound, observation_space
from flexdisassembly.physics.force import force_components, preferred_direction, sensed_force
from flexdisassembly.rewards import RewardCoefficients
from flexdisassembly.task import TaskConfig, damage, guarded_move, success
from flexdisassembly.validation import finite_actions


class FlexibleExtractionVectorEnv(HorizonSpec, VectorEnv):
    """``num_envs`` independent :class:`~flexdisassembly.envs.FlexibleExtractionEnv`
    tasks as one set of arrays: no Python loop per element and step.

    Equal, element for element, to ``SyncVectorEnv`` over single envs with the same
    seeds (``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``), including
    ``NEXT_STEP`` autoreset: the step after an episode ends resets that element,
    ignores its action, and returns reward 0. Infos are dicts of arrays with
    Gymnasium's ``_key`` masks; ``success``/``is_success`` are present (masked) only for
    elements whose episode ended on this step.

    Arguments: ``num_envs``, ``scenario``, ``render_mode`` (not supported: None) and the
    :class:`~flexdisassembly.task.TaskConfig` settings, as for the single env.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int, scenario: Any = "S", *, render_mode: str | None = None, **task_settings: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs: must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"render_mode: the vector env does not render; got {render_mode!r}, allowed: None")
        self.num_envs = int(num_envs)
        self.scenario = scenarios.parse(scenario)
        self.config = TaskConfig.from_kwargs(**task_settings)
        self.reward_spec = self.config.reward_spec()
        self.render_mode = None
        self.single_action_space = action_space()
        self.single_observation_space = observation_space(self.config)
        self._force_bound = force_bound(self.config)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self._sampler: EpisodeSampler | None = None
        self._ex, self._ey, self._ez = np.zeros(n), np.zeros(n), np.zeros(n)
        self._px, self._py, self._pz = np.ones(n), np.zeros(n), np.zeros(n)
        self._k = np.ones(n)
        self._phi_deg = np.zeros(n)
        self._alpha, self._r_min, self._r_max = np.zeros(n), -np.ones(n), np.ones(n)
        self._noise: np.ndarray | None = None
        self._pert = EpisodePerturbations(n, self.config) if self.config.perturbed else None
        self._t = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._obs = np.zeros((n, 5), dtype=np.float32)
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False
        self._arange = np.arange(n)

    # -- seeding & episode starts -----------------------------------------------------
    def _seed(self, seed: int | list[int | None] | None) -> None:
        n = self.num_envs
        if isinstance(seed, (int, np.integer)):
            seeds: list[int | None] = [int(seed) + i for i in range(n)]
        elif seed is None:
            seeds = [None] * n
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: a list of seeds must have num_envs={n} entries, got {len(seeds)}")
        if self._sampler is None:
            gens = [seeding.np_random(s)[0] for s in seeds]
            self._sampler = EpisodeSampler(gens, self.scenario, self.config)
            return
        for i, s in enumerate(seeds):
            if s is not None:
                self._sampler.set_generator(i, seeding.np_random(s)[0])

    def _start(self, idx: np.ndarray, options: dict[str, Any] | None) -> None:
        draws = self._sampler.draw(idx)
        k, phi_deg, offset = draws.k, draws.phi_deg, draws.offset
        if options:
            k, phi_deg, offset = override_draws(options, k, phi_deg, offset, self.config.workspace_radius)
        p = preferred_direction(np.radians(phi_deg))
        self._px[idx], self._py[idx], self._pz[idx] = p[:, 0], p[:, 1], p[:, 2]
        self._ex[idx], self._ey[idx], self._ez[idx] = offset[:, 0], offset[:, 1], offset[:, 2]
        self._k[idx], self._phi_deg[idx] = k, phi_deg
        coeffs = self.reward_spec.coefficients(k)
        self._alpha[idx], self._r_min[idx], self._r_max[idx] = coeffs
        if draws.noise is not None:
            if self._noise is None:
                self._noise = np.zeros((self.num_envs, self.config.horizon + 1))
            self._noise[idx] = draws.noise
        if self._pert is not None:
            self._pert.start(idx, draws)
        self._t[idx] = 0

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        options = dict(options) if options else {}
        mask = options.pop("reset_mask", None)
        self._seed(seed)
        if mask is None:
            idx = self._arange
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"reset_mask: must be a bool array of shape ({self.num_envs},) with a True entry")
            idx = np.flatnonzero(mask)
        self._start(idx, options)
        self._autoreset[idx] = False
        state = self._state()
        obs, info = self._observe(state, idx)
        if mask is not None:
            info = _masked(info, mask)
        return obs.copy(), info

    # -- stepping -----------------------------------------------------------------------
    def _state(self):
        if self._pert is not None:
            return self._pert.force(self._ex, self._ey, self._ez, self._px, self._py, self._pz, self._k)
        return force_components(
            self._ex, self._ey, self._ez, self._px, self._py, self._pz, self._k, self.config.constraint_force
        )

    def _observe(self, state, rows: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Observation and info now; ``rows``: the sensors that take a reading (default all)."""
        sensed = state.total
        if self._pert is not None:
            rows = self._arange if rows is None else rows
            sensed = self._pert.read(rows, state.total[rows], self._t[rows], self._noise).copy()
        elif self._noise is not None:
            sensed = sensed_force(state.total, self.config.force_noise_std, self._noise[self._arange, self._t])
        obs = self._obs
        sensed_obs = np.minimum(sensed, self._force_bound)
        obs[:, 0], obs[:, 1], obs[:, 2], obs[:, 3], obs[:, 4] = self._ex, self._ey, self._ez, sensed_obs, state.distance
        info = {
            "force": state.total,
            "sensed_force": sensed,
            "distance": state.distance,
            "theta_deg": np.degrees(state.theta),
            "k": self._k.copy(),
            "phi_deg": self._phi_deg.copy(),
            "step": self._t.copy(),
        }
        for key in list(info):
            info["_" + key] = self._all
        return obs, info

    def step(self, actions: Any):
        cfg = self.config
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 3):
            raise ValueError(f"actions: expected shape ({self.num_envs}, 3), got {a.shape}")
        finite_actions(a)  # NaN / inf refused: they would poison the state
        levels = None
        if self._pert is not None:
            self._pert.before_move(self._ex, self._ey, self._ez)
            levels = self._pert.levels
        self._ex, self._ey, self._ez, crossed = guarded_move(
            self._ex, self._ey, self._ez, a[:, 0], a[:, 1], a[:, 2], cfg, self._px, self._py, self._pz, self._k, levels
        )
        self._t += 1
        restart = self._autoreset
        any_restart = bool(restart.any())
        if any_restart:
            self._start(np.flatnonzero(restart), None)
        state = self._state()
        obs, info = self._observe(state)
        reward = self.reward_spec(state.distance, state.total, RewardCoefficients(self._alpha, self._r_min, self._r_max))
        ok = success(state.distance, state.along, cfg)
        terminated = np.zeros(self.num_envs, dtype=bool)
        damaged = np.zeros(self.num_envs, dtype=bool)
        if cfg.force_limit is not None:
            damaged = damage(state.total, crossed, cfg)
            if any_restart:
                damaged = damaged & ~restart
            terminated |= damaged
            ok = ok & ~damaged
        stepped = ~restart if any_restart else self._all  # a sub-env that was reset has no step info
        if stepped.any():
            info["damaged"], info["_damaged"] = damaged, stepped
        if cfg.terminate_on_success:
            terminated |= ok
        truncated = ~terminated & (self._t >= cfg.horizon)
        if any_restart:
            reward[restart] = 0.0
            terminated[restart] = False
            truncated[restart] = False
        done = terminated | truncated
        if done.any():
            info["success"] = ok & done
            info["_success"] = done
            info["is_success"] = info["success"]
            info["_is_success"] = done
        self._autoreset = done
        return obs.copy(), reward, terminated, truncated, info


def _masked(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    return {key: (mask if key.startswith("_") else value) for key, value in info.items()}
