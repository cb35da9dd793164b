"""The simulated iiwa 14 at run time: one arm in a compiled MuJoCo scene, and its loops.

:class:`SimulatedArm` is the one place that drives the simulated robot. It owns

* the scene's ``MjData`` and the :class:`~flexdisassembly.robot.controller.CartesianController`
  (differential IK over the joint servos);
* the F/T sensor: :meth:`~SimulatedArm.tare` (zero it at rest), the tared force in world
  axes (:meth:`~SimulatedArm.sensor_force_world`) and its norm, the sensed force of the
  task (:meth:`~SimulatedArm.sensed_force`);
* the analytic element's pull (:class:`ElementPull`), applied every controller tick as
  a wrench on the tool (:func:`~flexdisassembly.robot.wrench.element_wrench`, built on
  the shared force model of :mod:`flexdisassembly.physics.force`);
* the tick loop (element force, controller, ``ik_every`` physics steps, the caller's
  per-tick hooks) and the motions built on it: holding, minimum-jerk Cartesian and
  joint-space moves (:func:`~flexdisassembly.robot.trajectory.min_jerk`) and the control
  step's move with its per-tick force limit (:meth:`~SimulatedArm.move`);
* the offscreen renderer (:meth:`~SimulatedArm.render`, the caller draws its overlay);
* the clock: one :class:`~flexdisassembly.robot.timing.RobotTiming`.

Who uses it: the extraction env :class:`~flexdisassembly.envs.mujoco_env.FlexibleExtractionMujocoEnv`
(and through it ``flexdis ros2 sim --robot``, ``flexdis render`` and every ``--sim mujoco``
evaluation), and the door cell :class:`~flexdisassembly.planning.cell.DoorCell`. What it
does not own: the scene (``robot.model.scene_spec`` builds the extraction cell,
``planning.scene`` the door), the task (``TaskConfig``: actions, rewards, episode end),
the seal model and the mobile base (the door cell's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from flexdisassembly.physics.force import pull_components
from flexdisassembly.robot.controller import CartesianController
from flexdisassembly.robot.model import JOINT_NAMES, ROBOT_PREFIX
from flexdisassembly.robot.timing import RobotTiming
from flexdisassembly.robot.trajectory import min_jerk
from flexdisassembly.robot.wrench import element_wrench

_ZERO3 = (0.0, 0.0, 0.0)
#: From this joint torque over its limit on, the element's force is refreshed every physics step.
FOLLOW_TORQUE_RATIO = 0.9


@dataclass(frozen=True)
class ElementPull:
    """The analytic element the gripper holds: it pulls the TCP back toward ``origin``.

    Args:
        origin: the grasp point G in world axes (m).
        p: unit preferred extraction direction in world axes.
        k: elastic constant (N/m), >= 0.
        a: constraint constant (N), >= 0.
    """

    origin: tuple[float, float, float]
    p: tuple[float, float, float]
    k: float
    a: float

    def __post_init__(self) -> None:
        for name in ("origin", "p"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"{name}: must be 3 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        if abs(math.sqrt(sum(x * x for x in self.p)) - 1.0) > 1e-6:
            raise ValueError(f"p: must be a unit vector, got {self.p!r}")
        if not (math.isfinite(self.k) and self.k >= 0):
            raise ValueError(f"k: must be >= 0 N/m, got {self.k!r}")
        if not (math.isfinite(self.a) and self.a >= 0):
            raise ValueError(f"a: must be >= 0 N, got {self.a!r}")
        object.__setattr__(self, "k", float(self.k))
        object.__setattr__(self, "a", float(self.a))


#: How far ahead :meth:`SimulatedArm.move` predicts the element force against a force
#: limit: the measured TCP moved on at its velocity for 3 ticks (a stop ordered at a
#: tick takes about that long to halt it), and the reference path 1 tick ahead (the TCP
#: lags it by about a tick). Chosen by measurement: with (3, 1) no 20 ms tick went over
#: 150 N or 50 N for ideal, deg45, force_feedback and estimate_line on SS, UU and the
#: held-out elements (2 episodes each); (2, 1) went 1 % over at 50 N.
LIMIT_LOOKAHEAD_TICKS = 3
LIMIT_REF_AHEAD_TICKS = 1


class UnstableSimulationError(ValueError):
    """MuJoCo met NaN, Inf or huge accelerations and reset the state: the run stops
    here (a ``ValueError``: the inputs drove it there), instead of stepping on from a
    reset arm with nonsense forces."""


class SimulatedArm:
    """One iiwa 14 (joints, F/T sensor, tool) in a compiled MuJoCo ``model``.

    Args:
        model: the compiled scene holding the arm, its physics step ``timing.physics_dt``.
        orientation: desired TCP orientation, unit quaternion (w, x, y, z) in world.
        timing: the clock (:class:`RobotTiming`; default: 2 ms physics, 20 ms ticks).
        prefix: the name prefix the arm was attached with (``robot.model.ROBOT_PREFIX``).

    Attributes:
        model, data, controller, timing, joints: the scene, its state, the IK, the clock
            and the arm's joint names.
        element: the :class:`ElementPull` acting on the tool, or ``None`` (no pull; a
            deformable seal acts through the scene instead).
        after_tick: callables run after every tick's physics (a seal's attachments,
            logging, frames), in order.
    """

    def __init__(self, model, orientation, timing: RobotTiming | None = None, *, prefix: str = ROBOT_PREFIX):
        import mujoco

        self._mj = mujoco
        self.timing = RobotTiming() if timing is None else timing
        if not isinstance(self.timing, RobotTiming):
            raise TypeError(f"timing: must be a RobotTiming, got {type(timing).__name__}")
        if abs(float(model.opt.timestep) - self.timing.physics_dt) > 1e-12:
            raise ValueError(f"timing.physics_dt: {self.timing.physics_dt:g} s differs from the model's physics step "
                             f"{model.opt.timestep:g} s; build the scene with timestep=physics_dt")
        self.model = model
        self.data = mujoco.MjData(model)
        self.joints = tuple(prefix + j for j in JOINT_NAMES)
        self.controller = CartesianController(model, self.data, prefix + "tcp", self.joints,
                                              np.asarray(orientation, dtype=np.float64), tick=self.timing.tick)
        self.nsub = self.timing.ik_every
        m = model
        self._tcp = m.site(prefix + "tcp").id
        self._tool = m.body(prefix + "tool").id
        self._fadr = int(m.sensor_adr[m.sensor(prefix + "ft_force").id])
        self._ft_site = m.site(prefix + "ft_sensor").id
        jids = [m.joint(j).id for j in self.joints]
        self.joint_range = m.jnt_range[jids]
        self._inv_torque_limit = 1.0 / m.jnt_actfrcrange[jids, 1]
        self._no_sensor = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self.bias = np.zeros(3)
        self.element: ElementPull | None = None
        self.after_tick: list[Callable[[], None]] = []
        self.stopped_at_limit = False  # the last move() stopped before its force limit
        self._renderer = None
        self._renderer_size: tuple[int, int] | None = None

    # -- state ------------------------------------------------------------------------
    def reset(self, q: np.ndarray, home: np.ndarray | None = None) -> None:
        """The arm at rest at joints ``q`` (servo references on it); ``home`` (default
        ``q``) is the posture the IK's null space pulls toward."""
        self.controller.reset(q, home=home)

    def tcp(self) -> np.ndarray:
        """The measured TCP position in world axes (a view into ``data``; copy to keep)."""
        return self.data.site_xpos[self._tcp]

    @property
    def joint_positions(self) -> np.ndarray:
        return self.controller.joint_positions

    @property
    def joint_velocities(self) -> np.ndarray:
        return self.controller.joint_velocities

    def min_joint_margin_deg(self) -> float:
        """Closest approach of a joint to its position limit (deg)."""
        q = self.controller.joint_positions
        lo, hi = self.joint_range[:, 0], self.joint_range[:, 1]
        return math.degrees(float(np.min(np.minimum(q - lo, hi - q))))

    def max_torque_ratio(self) -> float:
        """Largest joint torque over its limit (1: the servo saturates)."""
        return float(np.max(np.abs(self.data.qfrc_actuator[self.controller._dof]) * self._inv_torque_limit))

    # -- sensing ----------------------------------------------------------------------
    def tare(self) -> None:
        """Zero the F/T sensor at rest (its bias and the tool's weight), as on a robot."""
        self._mj.mj_forward(self.model, self.data)
        self.bias[:] = self.data.sensordata[self._fadr:self._fadr + 3]

    def sensor_force_world(self) -> np.ndarray:
        """Tared F/T force (what link 7 exerts on the tool) in world axes (N)."""
        d = self.data
        f = d.sensordata[self._fadr:self._fadr + 3] - self.bias
        return d.site_xmat[self._ft_site].reshape(3, 3) @ f

    def sensed_force(self) -> float:
        """Norm of the tared F/T force (N): the ``F_ee`` a robot observes."""
        return float(np.linalg.norm(self.sensor_force_world()))

    def plan_posture(self) -> float:
        """Let the null space move the elbow for the pull the sensor feels now (once per
        control step; :meth:`CartesianController.plan_posture`)."""
        return self.controller.plan_posture(self.sensor_force_world())

    # -- the element --------------------------------------------------------------------
    def apply_element_force(self) -> float:
        """Put the :attr:`element`'s pull on the tool (zero without one): ``F_ee`` toward
        G applied at the TCP, as a wrench at the tool's centre of mass; returns ``F_ee`` (N)."""
        d = self.data
        wrench = d.xfrc_applied[self._tool]
        el = self.element
        if el is None:
            wrench[:] = 0.0
            return 0.0
        x = d.site_xpos[self._tcp]
        c = d.xipos[self._tool]
        x0, x1, x2 = float(x[0]), float(x[1]), float(x[2])
        g = el.origin
        total, w = element_wrench((x0 - g[0], x1 - g[1], x2 - g[2]),
                                  (x0 - float(c[0]), x1 - float(c[1]), x2 - float(c[2])), el.p, el.k, el.a)
        wrench[:] = w
        return total

    # -- the loop ---------------------------------------------------------------------
    def tick(self, ref=None, vel=_ZERO3, q=None, dq=None) -> float:
        """One controller tick: the element's force, then the controller (Cartesian target
        ``ref`` moving at ``vel``, or joint reference ``q`` moving at ``dq``; neither:
        the servos keep their last commands), ``ik_every`` physics steps and the
        :attr:`after_tick` hooks. Returns the element force applied (N)."""
        force = self.apply_element_force()
        self._drive(ref, vel, q, dq)
        return force

    def _drive(self, ref, vel, q=None, dq=None) -> None:
        if q is not None:
            self.controller.set_joint_reference(q, dq)
        elif ref is not None:
            self.controller.update(ref, vel)
        if self.element is None or self.max_torque_ratio() < FOLLOW_TORQUE_RATIO:
            self._mj.mj_step(self.model, self.data, self.nsub)
        else:
            # Near saturation the element's force follows the TCP every physics step. Held
            # for a whole tick (20 ms) it pumped energy into an arm whose joint gives way:
            # ideal on k=1500, phi=-85 was flung 0.6 to 0.9 m from G, at up to 2.8 kN
            # (docs/robot.md). Below it the stiff servos make the hold harmless, and cheaper.
            for i in range(self.nsub):
                if i:
                    self.apply_element_force()
                self._mj.mj_step(self.model, self.data)
        for hook in self.after_tick:
            hook()
        if self.data.warning[self._bad_qacc].number:  # MuJoCo reset the state: nothing after this is physics
            raise UnstableSimulationError(
                f"simulation: unstable at t = {self.data.time:.3f} s (MuJoCo: NaN, Inf or huge value in QACC); "
                f"the element (k = {self.element.k if self.element else 0:g} N/m) or the settings drove the arm "
                f"beyond what its physics step resolves")

    def hold(self, duration: float) -> None:
        """Hold the measured TCP position for ``duration`` s (at least one tick)."""
        x = self.tcp().copy()
        for _ in range(max(1, self.timing.ticks(duration))):
            self.tick(ref=x)

    def move(self, x0, x1, duration: float, *, force_limit: float | None = None, sense_every_tick: bool = True,
             on_tick: Callable[[int], Any] | None = None) -> bool:
        """One control step's move: the Cartesian target goes from ``x0`` to ``x1`` along
        a minimum-jerk path of ``timing.move_time``, simulated for ``duration`` s.

        Args:
            force_limit: the element force is predicted every tick (:meth:`_predicted_force`);
                at the first tick whose prediction is over it the target stops at the
                measured TCP, no further pull, and :attr:`stopped_at_limit` is set: the
                arm halts before the force crosses the limit (as the analytic envs'
                :func:`~flexdisassembly.task.guarded_move`).
            sense_every_tick: ``False`` computes the F/T sensor only in the last tick
                (it is read once per step; the sensor costs an extra dynamics pass).
            on_tick: called with the tick's index after each tick; a true result ends
                the move there.

        Returns ``True`` if ``on_tick`` ended the move early.
        """
        m, d = self.model, self.data
        tick = self.timing.tick
        T = self.timing.move_time
        dx, dy, dz = float(x1[0] - x0[0]), float(x1[1] - x0[1]), float(x1[2] - x0[2])
        x0x, x0y, x0z = float(x0[0]), float(x0[1]), float(x0[2])
        ref = [x0x, x0y, x0z]
        vel = [0.0, 0.0, 0.0]
        moving = dx != 0.0 or dy != 0.0 or dz != 0.0
        limit = force_limit
        self.stopped_at_limit = False
        prev = d.site_xpos[self._tcp].copy()
        s_now = 0.0
        n_ticks = self.timing.ticks(duration)
        opt = m.opt
        if not sense_every_tick:
            opt.disableflags |= self._no_sensor
        try:
            for i in range(n_ticks):
                if i == n_ticks - 1:
                    opt.disableflags &= ~self._no_sensor
                if moving:
                    tau = i * tick / T
                    s, rate = min_jerk(tau)
                    if tau >= 1.0:
                        moving = False
                    ref[0], ref[1], ref[2] = x0x + dx * s, x0y + dy * s, x0z + dz * s
                    s_now = s
                    vel[0], vel[1], vel[2] = dx * rate / T, dy * rate / T, dz * rate / T
                self.apply_element_force()
                if limit is not None:
                    s_ahead = min_jerk(min(1.0, (i + LIMIT_REF_AHEAD_TICKS) * tick / T))[0] if moving else s_now
                if limit is not None and self._predicted_force(prev, x0, x1, s_ahead) > limit:  # stop before it
                    x = d.site_xpos[self._tcp]
                    ref[0], ref[1], ref[2] = float(x[0]), float(x[1]), float(x[2])
                    vel[0] = vel[1] = vel[2] = 0.0
                    moving, limit = False, None
                    self.stopped_at_limit = True
                prev = d.site_xpos[self._tcp].copy()
                self._drive(ref, vel)
                if on_tick is not None and on_tick(i):
                    return True
        finally:
            opt.disableflags &= ~self._no_sensor
        return False

    def _predicted_force(self, prev: np.ndarray, x0, x1, s_ahead: float) -> float:
        """The element force where the TCP may be when a stop ordered now has taken hold:
        the measured TCP moved on at its velocity for :data:`LIMIT_LOOKAHEAD_TICKS`
        ticks (``prev``: where it was a tick ago), or the reference path from ``x0`` to
        ``x1`` :data:`LIMIT_REF_AHEAD_TICKS` ahead (at ``s_ahead`` of the way), whichever
        pulls harder."""
        el = self.element
        if el is None:
            return 0.0
        x = self.data.site_xpos[self._tcp]
        g = el.origin
        best = 0.0
        for c in (x + LIMIT_LOOKAHEAD_TICKS * (x - prev), [a + s_ahead * (b - a) for a, b in zip(x0, x1)]):
            f = pull_components(c[0] - g[0], c[1] - g[1], c[2] - g[2], el.p[0], el.p[1], el.p[2], el.k, el.a)[0]
            best = max(best, float(f))
        return best

    def move_linear(self, x_target, duration: float, settle_ticks: int = 5) -> None:
        """Straight minimum-jerk Cartesian move of the TCP from where it is to ``x_target``
        over ``duration`` (whole ticks, at least one), then ``settle_ticks`` on the target."""
        x0 = self.tcp().copy()
        dx = np.asarray(x_target, dtype=np.float64) - x0
        n = max(1, int(math.ceil(duration / self.timing.tick)))
        T = n * self.timing.tick
        for i in range(n):
            s, rate = min_jerk(i / n)
            self.tick(ref=x0 + s * dx, vel=dx * rate / T)
        for _ in range(settle_ticks):
            self.tick(ref=x0 + dx)

    def move_joints(self, q_target, duration: float, settle_ticks: int = 5) -> None:
        """Minimum-jerk joint-space move from the servo reference to ``q_target`` over
        ``duration`` (whole ticks, at least one), then ``settle_ticks`` on the target."""
        q0 = self.controller.q_ref.copy()
        dq = np.asarray(q_target, dtype=np.float64) - q0
        n = max(1, int(math.ceil(duration / self.timing.tick)))
        T = n * self.timing.tick
        for i in range(n):
            s, rate = min_jerk((i + 1) / n)
            self.tick(q=q0 + s * dq, dq=dq * rate / T)
        for _ in range(settle_ticks):
            self.tick(q=q0 + dq)

    # -- rendering ---------------------------------------------------------------------
    def render(self, *, width: int = 640, height: int = 480, camera: str = "overview",
               overlay: Callable[[Any], None] | None = None) -> np.ndarray:
        """One RGB frame ``(height, width, 3)`` uint8 from ``camera``; ``overlay(scene)``
        may add geoms to the scene before it is drawn. Needs an offscreen GL backend
        (``MUJOCO_GL=egl`` or ``osmesa``; :func:`~flexdisassembly.robot.render.gl_backend_available`)."""
        if self._renderer is None or self._renderer_size != (height, width):
            self.close()
            self._renderer = self._mj.Renderer(self.model, height=height, width=width)
            self._renderer_size = (height, width)
        self._renderer.update_scene(self.data, camera=camera)
        if overlay is not None:
            overlay(self._renderer.scene)
        return self._renderer.render()

    def close(self) -> None:
        """Free the renderer (the arm itself holds no other resource)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._renderer_size = None


__all__ = ["ElementPull", "SimulatedArm", "UnstableSimulationError"]
