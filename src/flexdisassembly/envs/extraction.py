"""The flexible-element extraction task as a Gymnasium environment."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.envs.perturbed import EpisodePerturbations
from flexdisassembly.envs.sampling import EpisodeSampler, override_draws
from flexdisassembly.envs.spaces import HorizonSpec, action_space, force_bound, observation_space
from flexdisassembly.figures.topview import render_top_view
from flexdisassembly.physics.force import ForceState, force_components, preferred_direction, sensed_force
from flexdisassembly.task import TaskConfig, damage, guarded_move, step_outcome
from flexdisassembly.validation import finite_actions


class FlexibleExtractionEnv(HorizonSpec, gym.Env):
    """Extract a flexible element (a rubber seal, a cable) gripped at point G with as
    little force as possible (Tapia Sal Paz et al., *Mathematics* 2025, 13, 1120).

    The element pulls back on the gripper with the paper's force model: elastic force
    ``k d`` plus a gripper reaction that is low near the element's preferred extraction
    direction ``p`` and jumps by the constraint constant ``a`` when pulling into the
    constrained half-space (angle to ``p`` above 90 deg). The agent does not see ``k``
    or ``p``: it must find the low-force direction from position and force.

    ## Action space
    ``Box(-1, 1, (3,), float32)``: a Cartesian end-effector displacement with fixed
    orientation, scaled to at most ``max_step`` (0.05 m) per axis per step. Values
    outside [-1, 1] are clipped; NaN or infinite ones are refused (``ValueError``), never
    carried into the state.

    ## Observation space
    ``Box(5,)`` float32: ``[ex, ey, ez, F_ee, d]``, the end-effector position relative
    to G (m), the sensed force magnitude (N, with optional Gaussian noise) and the
    distance ``d = |e|`` (m). No scaling is applied here; training pipelines normalise.
    The bounds are the same for every scenario and noise level (:func:`force_bound`).
    ``env.spec.max_episode_steps`` is ``horizon``.

    ## Reward
    The normalised reward of docs/task.md in [-1, 1]: ``R = alpha d - beta F_ee**2`` mapped by
    ``2 (R - R_min) / (R_max - R_min) - 1`` and clipped. ``reward="adaptive"`` (default)
    takes ``alpha``, ``R_min``, ``R_max`` at the element's ``k`` (so the reward peaks at
    ``d = d_s`` along ``p`` for every material); ``reward="fixed"`` freezes them at
    ``k_ref``. ``r_min`` picks the ``R_min`` strategy (``symmetric``: ``-R_max``).

    ## Starting state
    The end effector at G plus ``U[-start_offset, start_offset]`` per axis (5 mm);
    the element's ``k`` (N/m) and angle ``phi`` (deg, ``p = (cos phi, sin phi, 0)``)
    drawn from the scenario. ``reset(options=...)`` may fix ``k``, ``phi_deg`` and
    ``offset`` (a 3-vector) for this episode; the random draws are consumed anyway.

    ## Episode end
    Truncation after ``horizon`` steps (50). Optional terminations:
    ``terminate_on_success`` (as soon as the success condition holds) and
    ``force_limit`` (``F_ee`` above the limit: damage, never a success). Success is
    judged on the last step: ``|d - d_s| <= success_distance_tol`` (0.10 m) and angle
    to ``p`` ``<= success_angle_deg`` (15 deg); ``info["success"]`` (and
    ``info["is_success"]``, the Stable-Baselines3 key) carries it on that step.

    ## Info
    Every step: ``force`` (true F_ee, N), ``sensed_force``, ``distance`` (m),
    ``theta_deg``, ``k``, ``phi_deg``, ``step``. Last step: ``success``, ``is_success``.

    ## Arguments
    ``scenario``: a scenario text (``"S"``, ``"UO"``, ``"k=450,phi=-20"``,
    ``"k=200:700,phi=-30:30"``), a YAML/TOML path, a mapping or a
    :class:`~flexdisassembly.scenarios.Scenario`. ``render_mode``: ``None`` or
    ``"rgb_array"`` (a top view). Every other keyword is a
    :class:`~flexdisassembly.task.TaskConfig` setting with its default.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    #: ``(width, height)`` of ``render()``'s top view, pixels (``flexdis render --width``).
    render_size = (320, 320)

    def __init__(self, scenario: Any = "S", *, render_mode: str | None = None, **task_settings: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not supported; allowed: None, 'rgb_array'")
        self.scenario = scenarios.parse(scenario)
        self.config = TaskConfig.from_kwargs(**task_settings)
        self.reward_spec = self.config.reward_spec()
        self.render_mode = render_mode
        self.action_space = action_space()
        self.observation_space = observation_space(self.config)
        self._force_bound = force_bound(self.config)
        self._sampler: EpisodeSampler | None = None
        self._pert = EpisodePerturbations(1, self.config) if self.config.perturbed else None
        self._cos_tol = self.config.cos_success_angle
        self._trace: list[tuple[float, float, float]] = []
        self._t = 0
        self._e = (0.0, 0.0, 0.0)

    # -- episode -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self._sampler is None or self._sampler.generators[0] is not self.np_random:
            self._sampler = EpisodeSampler([self.np_random], self.scenario, self.config)
        draws = self._sampler.draw(np.zeros(1, dtype=np.int64))
        k, phi_deg, offset = float(draws.k[0]), float(draws.phi_deg[0]), draws.offset[0]
        if options:
            k, phi_deg, offset = _apply_overrides(options, k, phi_deg, offset, self.config.workspace_radius)
        p = preferred_direction(np.radians(np.array([phi_deg])))[0]
        self._p = (float(p[0]), float(p[1]), float(p[2]))
        self._k = k
        self._phi_deg = phi_deg
        self._coeffs = self.reward_spec.coefficients(k)
        self._noise = None if draws.noise is None else [float(x) for x in draws.noise[0]]
        if self._pert is not None:
            self._pert.start(np.zeros(1, dtype=np.int64), draws)
        self._e = (float(offset[0]), float(offset[1]), float(offset[2]))
        self._t = 0
        self._trace = [self._e]
        obs, info, _ = self._observe()
        return obs, info

    def step(self, action: Any):
        a = finite_actions(action, (3,)).tolist()
        cfg = self.config
        if self._pert is None:
            *e, crossed = guarded_move(*self._e, a[0], a[1], a[2], cfg, *self._p, self._k)
            self._e = tuple(e)
        else:  # the perturbed path runs on one-element arrays
            e = [np.array([v]) for v in self._e]
            self._pert.before_move(*e)
            *moved, crossed = guarded_move(*e, *(np.array([v]) for v in a), cfg, *(np.array([v]) for v in self._p),
                                           np.array([self._k]), self._pert.levels)
            self._e = tuple(float(v[0]) for v in moved)
            crossed = bool(np.asarray(crossed).reshape(-1)[0])
        self._t += 1
        if self.render_mode is not None:
            self._trace.append(self._e)
        obs, info, state = self._observe()
        reward, terminated, truncated, ok = step_outcome(state, self._t, cfg, self.reward_spec, self._coeffs, crossed)
        info["damaged"] = bool(damage(state.total, crossed, cfg))
        if ok is not None:
            info["success"] = info["is_success"] = ok
        return obs, reward, terminated, truncated, info

    def _observe(self):
        ex, ey, ez = self._e
        if self._pert is None:
            state = force_components(ex, ey, ez, *self._p, self._k, self.config.constraint_force)
        else:
            st = self._pert.force(*(np.array([v]) for v in (ex, ey, ez, *self._p, self._k)))
            state = ForceState(*(float(np.asarray(v).reshape(-1)[0]) for v in st))
        sensed = state.total
        if self._pert is not None:
            noise = None if self._noise is None else np.asarray([self._noise])
            sensed = float(self._pert.read(np.zeros(1, np.int64), np.array([state.total]), np.array([self._t]), noise)[0])
        elif self._noise is not None:
            sensed = sensed_force(state.total, self.config.force_noise_std, self._noise[self._t])
        obs = np.array((ex, ey, ez, min(sensed, self._force_bound), state.distance), dtype=np.float32)
        info = {
            "force": state.total,
            "sensed_force": sensed,
            "distance": state.distance,
            "theta_deg": math.degrees(state.theta),
            "k": self._k,
            "phi_deg": self._phi_deg,
            "step": self._t,
        }
        return obs, info, state

    # -- rendering -----------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return render_top_view(np.asarray(self._trace), self._p, self.config, self.render_size)


def _apply_overrides(options: dict[str, Any], k: float, phi_deg: float, offset: np.ndarray, radius: float):
    """One episode's ``reset(options=...)`` (:func:`~flexdisassembly.envs.sampling.override_draws`)."""
    ks, phis, offsets = override_draws(options, np.array([k]), np.array([phi_deg]), np.asarray(offset)[None, :], radius)
    return float(ks[0]), float(phis[0]), offsets[0]
