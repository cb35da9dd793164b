"""The extraction task on a simulated KUKA LBR iiwa 14 in MuJoCo (sim-to-sim transfer target)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import gymnasium as gym
import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.envs.extraction import _apply_overrides
from flexdisassembly.envs.perturbed import EpisodePerturbations
from flexdisassembly.envs.sampling import EpisodeSampler
from flexdisassembly.envs.spaces import HorizonSpec, action_space, observation_space
from flexdisassembly.physics.force import force_components, preferred_direction, sensed_force
from flexdisassembly.robot.controller import solve_ik
from flexdisassembly.robot.model import (
    DEFAULT_TIMESTEP,
    JOINT_NAMES,
    ROBOT_PREFIX,
    RobotLayout,
    check_model_limits,
    scene_spec,
)
from flexdisassembly.robot.render import draw_task
from flexdisassembly.robot.runtime import ElementPull, SimulatedArm
from flexdisassembly.robot.timing import RobotTiming
from flexdisassembly.task import TaskConfig, damage, move, step_outcome
from flexdisassembly.validation import finite_actions

#: Desired TCP orientation (w, x, y, z): tool axis (site z) along world +x, the door
#: normal; tool x axis pointing down, so the fingers open horizontally.
TOOL_QUAT = (0.5 ** 0.5, 0.0, 0.5 ** 0.5, 0.0)


@dataclass(frozen=True)
class RobotConfig:
    """Settings of the simulated robot (the task settings stay in :class:`TaskConfig`).

    The five clock fields are checked, and shared with the door cell, as one
    :class:`~flexdisassembly.robot.timing.RobotTiming` (:attr:`timing`).

    Args:
        control_dt: time of one RL step (s): the arm moves to the new target and settles.
        move_time: the target is reached along a minimum-jerk path in this time (s);
            the rest of ``control_dt`` is for settling.
        physics_dt: MuJoCo time step (s); the joint servos act at this rate.
        ik_every: physics steps per differential-IK tick (the IK, the integral action
            and the element's force are refreshed every tick).
        settle_time: at reset, after taring the F/T sensor, the arm holds the start
            pose this long under the element's pull before the first observation (s).
        layout: where G sits relative to the robot (:class:`RobotLayout`).
        width, height: size of rendered frames (pixels).
        camera: camera of ``render()``: ``"overview"`` or ``"top"``.
        frames_per_step: with ``render_mode="rgb_array"``, frames taken during each step
            (evenly spaced in its simulated time) into ``env.step_frames``, for videos.
    """

    control_dt: float = 0.2
    move_time: float = 0.15
    physics_dt: float = DEFAULT_TIMESTEP
    ik_every: int = 10
    settle_time: float = 0.1
    layout: RobotLayout = field(default_factory=RobotLayout)
    width: int = 640
    height: int = 480
    camera: str = "overview"
    frames_per_step: int = 1

    def __post_init__(self) -> None:
        timing = RobotTiming(control_dt=self.control_dt, move_time=self.move_time, physics_dt=self.physics_dt,
                             ik_every=self.ik_every, settle_time=self.settle_time)
        object.__setattr__(self, "_timing", timing)
        if not isinstance(self.layout, RobotLayout):
            object.__setattr__(self, "layout", RobotLayout(**dict(self.layout)))
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= 4096:
                raise ValueError(f"{name}: must be an integer in [16, 4096] pixels, got {v!r}")
        fps = self.frames_per_step
        if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= self.ticks_per_step:
            raise ValueError(f"frames_per_step: must be an integer in [1, {self.ticks_per_step}] (IK ticks per step), got {fps!r}")
        if self.camera not in ("overview", "top"):
            raise ValueError(f"camera: unknown camera {self.camera!r}; allowed: overview, top")

    @property
    def timing(self) -> RobotTiming:
        """The clock fields as the simulated arm's :class:`RobotTiming`."""
        return self._timing

    @property
    def tick(self) -> float:
        return self._timing.tick

    @property
    def ticks_per_step(self) -> int:
        return self._timing.ticks_per_step

    @classmethod
    def names(cls) -> set[str]:
        return {f.name for f in fields(cls)}

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class FlexibleExtractionMujocoEnv(HorizonSpec, gym.Env):
    """The extraction task of :class:`~flexdisassembly.envs.extraction.FlexibleExtractionEnv`
    performed by a simulated KUKA LBR iiwa 14 R820 (MuJoCo), for sim-to-sim transfer.

    Same task, same spaces, same element draws; what changes is that a robot has to
    make the motion and a sensor has to measure the force. The element pulls on the
    gripper with the docs/task.md force model, applied in MuJoCo as an external force at the
    tool centre point (TCP) toward the grasp point G; the observed force is read from a
    simulated force/torque sensor between flange and gripper (tared at reset), so arm
    dynamics, tracking error and sensing show up as they would on a robot.

    ## Action space
    ``Box(-1, 1, (3,), float32)``, as the analytic env: a Cartesian TCP displacement of
    at most ``max_step`` (0.05 m) per axis, clipped and projected onto the workspace
    ball by :func:`~flexdisassembly.task.move`, from the *measured* TCP position. The
    target is reached along a minimum-jerk path in ``move_time`` (0.15 s) by
    differential IK (damped least squares on MuJoCo's Jacobian, null space toward the
    home posture) over stiff joint servos with integral action, at fixed orientation
    (tool axis along +x), within joint position, speed and torque limits; one step
    lasts ``control_dt`` (0.2 s).

    ## Observation space
    ``Box(5,)`` float32 ``[ex, ey, ez, F_ee, d]`` as the analytic env, with ``e`` the
    measured TCP position minus G (world axes: x the door normal, z up) and ``F_ee``
    the norm of the tared F/T sensor force (plus the optional Gaussian noise). Values
    are clipped into the analytic env's bounds (a settled arm is within 1 mm of them).

    ## Reward, starting state, episode end
    As the analytic env, evaluated at the measured TCP position with the model force.
    At reset the element is drawn by the same :class:`EpisodeSampler` from the same
    seed (so both simulators meet the same elements), the arm is placed by IK at G plus
    the start offset, the sensor is tared with the element not yet pulling, and the arm
    holds the pose under the element's pull for ``settle_time`` (0.1 s).

    ## Info
    The analytic env's keys: ``force`` (the model force at the measured TCP, N),
    ``sensed_force``, ``distance``, ``theta_deg``, ``k``, ``phi_deg``, ``step``
    (``success``/``is_success`` on the last step), plus ``orientation_error_deg``
    (tool orientation error), ``tracking_error`` (m, measured TCP to the step's
    target), ``joint_pos`` and ``joint_vel`` (rad, rad/s; arrays of 7),
    ``min_joint_margin_deg`` (closest approach to a joint limit), ``max_torque_ratio``
    (largest joint torque over its limit: 1 means the element's pull saturates a joint
    and drags the arm off its target).

    ## Arguments
    ``scenario`` and every :class:`~flexdisassembly.task.TaskConfig` keyword as the
    analytic env; ``render_mode``: ``None`` or ``"rgb_array"`` (offscreen MuJoCo: set
    ``MUJOCO_GL=egl`` or ``osmesa`` on a machine without a display); every
    :class:`RobotConfig` keyword (``control_dt``, ``move_time``, ``physics_dt``,
    ``ik_every``, ``settle_time``, ``layout``, ``width``, ``height``, ``camera``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, scenario: Any = "S", *, render_mode: str | None = None, **settings: Any):
        import mujoco

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not supported; allowed: None, 'rgb_array'")
        robot_names = RobotConfig.names()
        robot_settings = {k: v for k, v in settings.items() if k in robot_names}
        task_settings = {k: v for k, v in settings.items() if k not in robot_names}
        self.scenario = scenarios.parse(scenario)
        self.config = TaskConfig.from_kwargs(**task_settings)
        if self.config.law_perturbed:
            raise ValueError("friction_force, stiffness_hardening, hysteresis, tracking_gain: not on the MuJoCo "
                             "robot (its element and arm are its own); allowed there: the sensor perturbations")
        self._pert = EpisodePerturbations(1, self.config) if self.config.perturbed else None
        self.robot = RobotConfig(**robot_settings)
        self.reward_spec = self.config.reward_spec()
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=max(1, int(round(1.0 / self.robot.control_dt))))
        self.action_space = action_space()
        self.observation_space = observation_space(self.config)
        self._obs_low = self.observation_space.low.astype(np.float64)
        self._obs_high = self.observation_space.high.astype(np.float64)

        self._mj = mujoco
        self.model, self.home = _cell(self.robot.layout, self.robot.physics_dt)
        # Nothing in the cell collides (the element acts through an external force).
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.arm = SimulatedArm(self.model, TOOL_QUAT, self.robot.timing)
        self.data = self.arm.data
        self.controller = self.arm.controller
        self._joints = self.arm.joints
        self._tcp = self.arm._tcp
        self._tool = self.arm._tool
        self._G = np.asarray(self.robot.layout.grasp_point, dtype=np.float64)
        self._Gx, self._Gy, self._Gz = (float(v) for v in self._G)
        self._joint_range = self.arm.joint_range
        self._sampler: EpisodeSampler | None = None
        self.step_frames: list[np.ndarray] = []
        self._t = 0
        self._target = self._G.copy()
        self._k = 1.0
        self._p = (1.0, 0.0, 0.0)
        self._phi_deg = 0.0
        self._a = float(self.config.constraint_force)

    # -- episode -------------------------------------------------------------------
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
        self._k, self._phi_deg = k, phi_deg
        self.arm.element = ElementPull(origin=(self._Gx, self._Gy, self._Gz), p=self._p, k=k, a=self._a)
        self._coeffs = self.reward_spec.coefficients(k)
        self._noise = None if draws.noise is None else [float(x) for x in draws.noise[0]]
        if self._pert is not None:
            self._pert.start(np.zeros(1, dtype=np.int64), draws)
        self._t = 0

        mj, m, d = self._mj, self.model, self.data
        start = self._G + np.asarray(offset, dtype=np.float64)
        mj.mj_resetData(m, d)
        q, ok = solve_ik(m, d, ROBOT_PREFIX + "tcp", self._joints, start, np.array(TOOL_QUAT), self.home, home=self.home)
        if not ok:
            raise RuntimeError(f"reset: no IK solution for the start pose G + {np.round(offset, 4).tolist()} m")
        self.arm.reset(q, home=self.home)
        self.arm.tare()  # at rest, before the element pulls (a real sensor's bias)
        self._target = start.copy()
        self._run(start, start, self.robot.settle_time)
        obs, info, _ = self._observe()
        return obs, info

    def step(self, action: Any):
        a = finite_actions(action, (3,))  # NaN / inf refused before they reach IK
        cfg = self.config
        x = self.data.site_xpos[self._tcp]
        x_before = x.copy()
        e = move(x[0] - self._Gx, x[1] - self._Gy, x[2] - self._Gz, float(a[0]), float(a[1]), float(a[2]),
                 cfg.max_step, cfg.workspace_radius)
        start = self._target
        self._target = np.array((self._Gx + e[0], self._Gy + e[1], self._Gz + e[2]))
        self.arm.plan_posture()
        self.step_frames = []
        self._run(start, self._target, self.robot.control_dt, record=self.render_mode == "rgb_array")
        self._t += 1
        obs, info, state = self._observe(float(np.linalg.norm(self.data.site_xpos[self._tcp] - x_before)))
        crossed = self.arm.stopped_at_limit
        reward, terminated, truncated, ok = step_outcome(state, self._t, cfg, self.reward_spec, self._coeffs, crossed)
        info["damaged"] = bool(damage(state.total, crossed, cfg))
        if ok is not None:
            info["success"] = info["is_success"] = ok
        return obs, reward, terminated, truncated, info

    # -- simulation ------------------------------------------------------------------
    def _run(self, x0: np.ndarray, x1: np.ndarray, duration: float, record: bool = False) -> None:
        """The arm's control-step move (:meth:`SimulatedArm.move`: minimum-jerk path of
        ``move_time``, the element force and the IK every tick, the F/T sensor computed
        in the last tick) from ``x0`` to ``x1``, simulated for ``duration`` s. With
        ``force_limit`` set, the target stops where the TCP is at the first tick whose
        predicted force is over the limit, so the arm halts before it (as the analytic
        envs' :func:`~flexdisassembly.task.guarded_move`); the step then ends the
        episode as damage.
        ``record``: append ``frames_per_step`` frames to ``step_frames`` on the way."""
        on_tick = None
        if record:
            fps = self.robot.frames_per_step
            every = max(1, self.robot.timing.ticks(duration) // fps)
            frames = self.step_frames

            def on_tick(i: int) -> None:
                if (i + 1) % every == 0 and len(frames) < fps:
                    frames.append(self.render())

        self.arm.move(x0, x1, duration, force_limit=self.config.force_limit, sense_every_tick=False, on_tick=on_tick)

    def _apply_element_force(self) -> float:
        """The element's pull on the tool now (:meth:`SimulatedArm.apply_element_force`);
        returns ``F_ee`` (N)."""
        return self.arm.apply_element_force()

    def _observe(self, moved: float = 0.0):
        """Observation, info and the model force state; ``moved``: the TCP's travel in the
        step (m), for the sensor's motion term (a perturbation on top of the arm's own)."""
        d = self.data
        x = d.site_xpos[self._tcp]
        ex, ey, ez = float(x[0]) - self._Gx, float(x[1]) - self._Gy, float(x[2]) - self._Gz
        state = force_components(ex, ey, ez, *self._p, self._k, self._a)
        sensed = self.arm.sensed_force()
        if self._pert is not None:  # the sensor perturbations on the arm's F/T reading
            noise = None if self._noise is None else np.asarray([self._noise])
            sensed = float(self._pert.read(np.zeros(1, np.int64), np.array([sensed]), np.array([self._t]), noise,
                                         np.array([moved]))[0])
        elif self._noise is not None:
            sensed = float(sensed_force(sensed, self.config.force_noise_std, self._noise[self._t]))
        raw = np.array((ex, ey, ez, sensed, state.distance))
        obs = np.minimum(np.maximum(raw, self._obs_low), self._obs_high).astype(np.float32)
        tx, ty, tz = self._target
        info = {
            "force": state.total,
            "sensed_force": sensed,
            "distance": state.distance,
            "theta_deg": math.degrees(state.theta),
            "k": self._k,
            "phi_deg": self._phi_deg,
            "step": self._t,
            "orientation_error_deg": self.controller.orientation_error_deg(),
            "tracking_error": math.sqrt((x[0] - tx) ** 2 + (x[1] - ty) ** 2 + (x[2] - tz) ** 2),
            "min_joint_margin_deg": self.arm.min_joint_margin_deg(),
            "max_torque_ratio": self.arm.max_torque_ratio(),
            "joint_pos": self.controller.joint_positions.copy(),
            "joint_vel": self.controller.joint_velocities.copy(),
        }
        return obs, info, state

    # -- rendering ---------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None

        def overlay(scene) -> None:
            draw_task(scene, self._G, self._p, self.config.extraction_distance, self.data.site_xpos[self._tcp])

        return self.arm.render(width=self.robot.width, height=self.robot.height, camera=self.robot.camera,
                               overlay=overlay)

    def close(self):
        self.arm.close()


_CELLS: dict[tuple, tuple[Any, np.ndarray]] = {}


def _cell(layout: RobotLayout, physics_dt: float):
    """Compiled model and home posture (TCP at G, tool along +x) for a layout; the home
    IK is solved once per layout and cached (each env still gets its own model copy)."""
    import copy

    import mujoco

    key = (layout, float(physics_dt))
    if key not in _CELLS:
        model = scene_spec(layout, timestep=physics_dt).compile()
        check_model_limits(model)
        data = mujoco.MjData(model)
        joints = tuple(ROBOT_PREFIX + j for j in JOINT_NAMES)
        q, ok = solve_ik(model, data, ROBOT_PREFIX + "tcp", joints, np.asarray(layout.grasp_point, dtype=np.float64),
                         np.array(TOOL_QUAT), np.radians(layout.home_guess_deg), iterations=1000)
        if not ok:
            raise ValueError(f"layout: G = {layout.grasp_point} is not reachable with the tool along +x from "
                             f"home_guess_deg = {layout.home_guess_deg}")
        _CELLS[key] = (model, q)
    model, q = _CELLS[key]
    return copy.copy(model), q.copy()
