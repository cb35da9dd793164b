"""The extraction task as a functional JAX environment (for ``jit``/``vmap``-ed training).

Same MDP as :class:`~flexdisassembly.envs.FlexibleExtractionEnv`, written as pure
functions of an explicit :class:`EnvState` (gymnax / Gymnasium ``FuncEnv`` style), and
evaluated by the *same* formula code: :func:`~flexdisassembly.physics.force.force_components`,
:func:`~flexdisassembly.physics.force.preferred_direction`,
:func:`~flexdisassembly.physics.force.sensed_force`, :class:`~flexdisassembly.rewards.RewardSpec`
and :func:`~flexdisassembly.task.move` / :func:`~flexdisassembly.task.success`, which pick
``jax.numpy`` when handed JAX arrays. Nothing here re-states a formula.

Differences from the numpy env, all in how, never in what:

* randomness comes from ``jax.random`` keys (the numpy env's generator stream is not
  reproduced; tests feed both envs the same elements through ``reset_to`` / reset
  options ``k``, ``phi_deg``, ``offset``);
* arithmetic is float32 (the numpy env computes in float64 and returns float32
  observations); the equivalence test bounds the difference at 1e-5;
* :meth:`JaxExtractionEnv.step_autoreset` resets a finished element *in the same step*
  (the Stable-Baselines3 VecEnv convention used by both training backends) and returns
  the true last observation separately.

Observation ``[ex, ey, ez, F_ee, d]``, action in ``[-1, 1]^3`` scaled to ``max_step``,
reward the normalised reward of docs/task.md, truncation at ``horizon``; optional
terminations ``terminate_on_success`` and ``force_limit`` as in the numpy env.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from flexdisassembly import scenarios
from flexdisassembly.envs.spaces import force_bound
from flexdisassembly.physics.force import force_components, preferred_direction, sensed_force
from flexdisassembly.physics.perturbations import LEVEL_FIELDS, Levels, SensorState, draw_levels, element_force, \
    sensor_start, sensor_step
from flexdisassembly.rewards import RewardCoefficients
from flexdisassembly.task import TaskConfig, damage, guarded_move, success


class EnvParams(NamedTuple):
    """What differs between training scenarios and reward variants, as data.

    The env's own values come from its scenario and task config (:attr:`JaxExtractionEnv.params`);
    passing them as arguments instead of closing over them lets one compiled training
    program serve every scenario, both reward variants and every ``k_ref``
    (:mod:`flexdisassembly.agents.jax_backend.trainer`). ``span``: ``hi - lo`` of a range,
    computed in float64 and then rounded, as the closed-over constant was."""

    k_lo: jax.Array  # () N/m
    k_span: jax.Array  # ()
    phi_lo: jax.Array  # () deg
    phi_span: jax.Array  # ()
    adaptive: jax.Array  # () bool: adaptive reward (else fixed at k_ref)
    k_ref: jax.Array  # () N/m


def env_params(scenario: scenarios.Scenario, config: TaskConfig) -> EnvParams:
    """The :class:`EnvParams` of a scenario and task config."""
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    return EnvParams(f32(scenario.k.lo), f32(scenario.k.hi - scenario.k.lo), f32(scenario.phi_deg.lo),
                     f32(scenario.phi_deg.hi - scenario.phi_deg.lo), jnp.asarray(config.reward == "adaptive"),
                     f32(config.k_ref))


class EnvState(NamedTuple):
    """One element's episode (batch it with ``vmap``)."""

    e: jax.Array  # (3,) end-effector position relative to G (m)
    p: jax.Array  # (3,) unit preferred direction
    k: jax.Array  # () elastic constant (N/m)
    phi_deg: jax.Array  # () extraction angle (deg)
    coeffs: RewardCoefficients  # alpha, R_min, R_max of this element
    noise: jax.Array  # (horizon + 1,) standard normals of the force sensor (zeros without noise)
    t: jax.Array  # () int32 steps taken
    # perturbed tasks only (None otherwise, so the paper's task carries nothing more):
    pert: Levels | None = None  # this episode's perturbation levels
    sensor: SensorState | None = None  # the sensor's memory
    drift: jax.Array | None = None  # (horizon + 1,) standard normals of the sensor drift
    d_prev: jax.Array | None = None  # () distance before the last step (m)


class StepInfo(NamedTuple):
    """What a step reports besides observation and reward (all of the step's last state)."""

    force: jax.Array  # true F_ee (N)
    distance: jax.Array  # d (m)
    theta_deg: jax.Array  # angle to p (deg)
    success: jax.Array  # bool: success condition at this step (meaningful when done)
    done: jax.Array  # bool: terminated | truncated


class JaxExtractionEnv:
    """Functional extraction task for one element; ``jax.vmap`` it for a batch.

    Args:
        scenario: any scenario form (``"SS"``, ``"OO"``, ``"k=200:700,phi=-30:30"``, ...).
        config: :class:`~flexdisassembly.task.TaskConfig` (default: docs/task.md's); keyword
            task settings may be given instead, as for the numpy env.
    """

    obs_dim = 5
    action_dim = 3

    def __init__(self, scenario: Any = "S", config: TaskConfig | None = None, **task_settings: Any):
        if config is not None and task_settings:
            raise TypeError("give either config or task settings, not both")
        self.scenario = scenarios.parse(scenario)
        self.config = config if config is not None else TaskConfig.from_kwargs(**task_settings)
        self.reward_spec = self.config.reward_spec()

    @property
    def params(self) -> EnvParams:
        """This env's scenario ranges and reward variant as data (the default of every
        ``params`` argument below)."""
        return env_params(self.scenario, self.config)

    # -- episode starts -------------------------------------------------------------
    def reset_to(self, k: Any, phi_deg: Any, offset: Any, noise: Any = None,
                 params: EnvParams | None = None, levels: Levels | None = None,
                 drift: Any = None) -> tuple[jax.Array, EnvState]:
        """Start an episode on a given element and start offset (deterministic); a
        perturbed task also takes the episode's ``levels`` and drift normals (default:
        every range's low end, no bias, no drift)."""
        cfg = self.config
        params = self.params if params is None else params
        k = jnp.asarray(k, jnp.float32)
        phi_deg = jnp.asarray(phi_deg, jnp.float32)
        p = preferred_direction(jnp.deg2rad(phi_deg))
        if noise is None:
            noise = jnp.zeros(cfg.horizon + 1, jnp.float32)
        state = EnvState(
            e=jnp.asarray(offset, jnp.float32).reshape(3),
            p=p,
            k=k,
            phi_deg=phi_deg,
            coeffs=RewardCoefficients(*(jnp.asarray(c, jnp.float32)
                                        for c in self.reward_spec.coefficients(k, params.adaptive, params.k_ref))),
            noise=jnp.asarray(noise, jnp.float32),
            t=jnp.zeros((), jnp.int32),
        )
        if cfg.perturbed:
            if levels is None:
                levels = draw_levels(self._ranges, jnp.zeros(len(LEVEL_FIELDS), jnp.float32), jnp.zeros((), jnp.float32))
            drift = jnp.zeros(cfg.horizon + 1, jnp.float32) if drift is None else jnp.asarray(drift, jnp.float32)
            levels = Levels(*(jnp.asarray(v, jnp.int32 if i == 4 else jnp.float32) for i, v in enumerate(levels)))
            state = state._replace(pert=levels, sensor=sensor_start((), self._depth, jnp), drift=drift,
                                   d_prev=jnp.zeros((), jnp.float32))
        obs, _, state = self._observe(state)
        return obs, state

    def reset(self, key: jax.Array, params: EnvParams | None = None) -> tuple[jax.Array, EnvState]:
        """Draw an element from the scenario and a start offset, as the numpy env does
        (``k, phi = scenario.sample(u_k, u_phi)``, offset ``start_offset * (2u - 1)``);
        ``params``: another scenario / reward variant as data (default: this env's)."""
        cfg = self.config
        params = self.params if params is None else params
        key_u, key_n = jax.random.split(key)
        u = jax.random.uniform(key_u, (5,), jnp.float32)
        k = scenarios.uniform(params.k_lo, params.k_span, u[0])
        phi_deg = scenarios.uniform(params.phi_lo, params.phi_span, u[1])
        offset = cfg.start_offset * (2.0 * u[2:5] - 1.0)
        noise = levels = drift = None
        if cfg.noise_max > 0:
            noise = jax.random.normal(key_n, (cfg.horizon + 1,), jnp.float32)
        if cfg.perturbed:  # its own key: elements, starts and noise stay those of the clean task
            key_l, key_d = jax.random.split(jax.random.fold_in(key, 1))
            normals = jax.random.normal(key_d, (cfg.horizon + 2,), jnp.float32)
            levels = draw_levels(self._ranges, jax.random.uniform(key_l, (len(LEVEL_FIELDS),), jnp.float32), normals[0])
            drift = normals[1:]
        return self.reset_to(k, phi_deg, offset, noise, params, levels, drift)

    # -- dynamics -------------------------------------------------------------------
    @property
    def _ranges(self) -> dict[str, tuple[float, float]]:
        return {name: self.config.level_range(name) for name in LEVEL_FIELDS}

    @property
    def _depth(self) -> int:
        return self.config.level_range("force_delay")[1] + 1

    def _forces(self, state: EnvState):
        e, p, cfg = state.e, state.p, self.config
        if state.pert is not None:
            return element_force(e[0], e[1], e[2], p[0], p[1], p[2], state.k, cfg.constraint_force, state.pert,
                                 state.d_prev, cfg.extraction_distance)
        return force_components(e[0], e[1], e[2], p[0], p[1], p[2], state.k, cfg.constraint_force)

    def _observe(self, state: EnvState, moved: Any = 0.0):
        """Observation, true force state, and the state with the sensor advanced by this
        reading; ``moved``: the length of the step's move (m; 0 at the reset)."""
        fs = self._forces(state)
        sensed = fs.total
        if state.pert is not None:
            sensed, sensor = sensor_step(state.sensor, fs.total, state.pert, state.noise[state.t], state.drift[state.t],
                                         moved)
            state = state._replace(sensor=sensor)
        elif self.config.force_noise_std > 0:
            sensed = sensed_force(fs.total, self.config.force_noise_std, state.noise[state.t])
        if state.pert is not None or self.config.noise_max > 0:  # a sensor saturates at its range
            sensed = jnp.minimum(sensed, force_bound(self.config))
        obs = jnp.stack([state.e[0], state.e[1], state.e[2], sensed, fs.distance]).astype(jnp.float32)
        return obs, fs, state

    def step(self, state: EnvState, action: jax.Array):
        """One step: ``(obs, state, reward, terminated, truncated, info)``; no autoreset."""
        cfg = self.config
        a = jnp.asarray(action, jnp.float32)
        ex, ey, ez, crossed = guarded_move(state.e[0], state.e[1], state.e[2], a[0], a[1], a[2], cfg,
                                           state.p[0], state.p[1], state.p[2], state.k, state.pert)
        if state.pert is not None:
            state = state._replace(d_prev=jnp.sqrt(jnp.sum(state.e * state.e)))
        e_new = jnp.stack([ex, ey, ez])
        moved = jnp.sqrt(jnp.sum((e_new - state.e) ** 2))
        state = state._replace(e=e_new, t=state.t + 1)
        obs, fs, state = self._observe(state, moved)
        reward = self.reward_spec(fs.distance, fs.total, state.coeffs)
        ok = success(fs.distance, fs.along, cfg)
        terminated = jnp.zeros((), bool)
        if cfg.force_limit is not None:
            damaged = damage(fs.total, crossed, cfg)
            terminated = terminated | damaged
            ok = ok & ~damaged
        if cfg.terminate_on_success:
            terminated = terminated | ok
        truncated = ~terminated & (state.t >= cfg.horizon)
        info = StepInfo(fs.total, fs.distance, jnp.rad2deg(fs.theta), ok, terminated | truncated)
        return obs, state, reward.astype(jnp.float32), terminated, truncated, info

    def step_autoreset(self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams | None = None):
        """Step, and where the episode ended start a new one at once.

        Returns ``(obs, state, reward, terminated, truncated, info, last_obs)``: ``obs``
        and ``state`` are the new episode's where it ended, ``last_obs`` always the true
        observation after this step (what a replay buffer stores as next observation).
        """
        last_obs, stepped, reward, terminated, truncated, info = self.step(state, action)
        new_obs, fresh = self.reset(key, params)
        done = info.done
        obs = jnp.where(done, new_obs, last_obs)
        state = jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), fresh, stepped)
        return obs, state, reward, terminated, truncated, info, last_obs
