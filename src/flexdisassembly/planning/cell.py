"""The door cell at run time: the arm on its mobile base, the gripper, the seal's force,
and sensing in a grasp point's local frame.

One :class:`DoorCell` owns the compiled scene; the arm in it is a
:class:`~flexdisassembly.robot.runtime.SimulatedArm` (the runtime the extraction env
drives too: its ``MjData``, controller, F/T tare, element pull, minimum-jerk moves,
renderer and clock). The planners call the cell's motion primitives (base moves,
joint-space moves, straight Cartesian moves, one local control step), all simulated
through the arm's tick: every controller tick (20 ms) the force source acts, the IK (or
the joint-space reference) updates the servos, MuJoCo steps, then the seal's attachments
are checked.

Force sources (``seal``):

* ``"analytic"``: while the gripper holds point i, the task's force model with the point's
  ``k`` and preferred direction pulls the TCP back toward the grasp position, applied as
  an external wrench on the tool (exactly as ``FlexibleExtractionMujoco-v0`` does).
* ``"deformable"``: the gripper holds the seal's vertex by a constraint; the force is
  whatever the simulated seal transmits (:mod:`~flexdisassembly.planning.seal`).

Either way the local planner observes ``[ex, ey, ez, F, d]`` in the point's local frame:
``e`` the measured TCP minus the grasp position, rotated into the frame, ``F`` the norm of
the F/T sensor's force tared at rest just before the grasp, ``d = |e|`` — the analytic
env's observation, so trained agents run unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from flexdisassembly.physics.force import force_components
from flexdisassembly.planning.door_config import DoorConfig
from flexdisassembly.planning.grasp import GraspPoint, grasp_points
from flexdisassembly.planning.scene import ROBOT_PREFIX, base_pose_quat, compile_scene
from flexdisassembly.planning.seal import SealState
from flexdisassembly.robot.runtime import ElementPull, SimulatedArm
from flexdisassembly.robot.timing import RobotTiming
from flexdisassembly.robot.trajectory import min_jerk
from flexdisassembly.task import TaskConfig, move

#: The cell's clock, the extraction env's default one: controller tick, control step
#: (one local-planner step) and the step's minimum-jerk move time (s).
TIMING = RobotTiming()
TICK = TIMING.tick
CONTROL_DT = TIMING.control_dt
MOVE_TIME = TIMING.move_time


@dataclass
class Grip:
    """What the gripper holds: point, grasp position (the local frame's origin) and, for
    the analytic source, the element."""

    point: GraspPoint
    origin: np.ndarray
    k: float
    p: tuple[float, float, float]


@dataclass
class TickLog:
    """Peak of the sensed force over ticks, reset by the caller."""

    peak_force: float = 0.0


class DoorCell:
    """The simulated cell of one door (see the module docstring).

    Args:
        config: the door.
        seal: ``"analytic"`` or ``"deformable"``.
        render: ``None`` or a dict ``{"width", "height", "camera", "every"}``: take a frame
            every ``every`` ticks into :attr:`frames`.
    """

    def __init__(self, config: DoorConfig, seal: str = "analytic", *, render: dict | None = None):
        import mujoco

        self._mj = mujoco
        self.config = config
        self.seal_model = seal
        self.points = grasp_points(config)
        self.model = compile_scene(config, seal)
        self.arm = SimulatedArm(self.model, self.points[0].tool_quat(), TIMING, prefix=ROBOT_PREFIX)
        self.data = self.arm.data
        m, d = self.model, self.data
        self.nsub = self.arm.nsub
        self.joints = self.arm.joints
        self.controller = self.arm.controller
        self._base = int(m.body("base").mocapid[0])
        self.grip: Grip | None = None
        self.task = TaskConfig(horizon=config.process.horizon)
        self._a = float(self.task.constraint_force)
        self.seal = None
        if seal == "deformable":
            self.seal = SealState(m, d, config)
            self._grasp_eq = np.array([m.eq(f"grasp{p.index}").id for p in self.points])
        else:
            verts_per_span = config.seal.segments_per_span
            self._vis = [[m.geom(f"sealvis{i * verts_per_span + s}").id for s in range(verts_per_span)]
                         for i in range(len(self.points))]
        self.removed = np.zeros(len(self.points), dtype=bool)
        self.render_opts = render
        self.frames: list[np.ndarray] = []
        self._ticks = 0
        self.tick_log = TickLog()
        self.on_tick: list[Callable[[], None]] = []
        self.arm.after_tick.append(self._after_tick)

    # -- state ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def tcp(self) -> np.ndarray:
        return self.arm.tcp().copy()

    def joint_positions(self) -> np.ndarray:
        return self.controller.joint_positions.copy()

    def base_pose(self) -> tuple[np.ndarray, float]:
        q = self.data.mocap_quat[self._base]
        return self.data.mocap_pos[self._base].copy(), 2.0 * math.atan2(q[3], q[0])

    def reset(self, q: np.ndarray, base_pos: np.ndarray, base_yaw: float, quat: np.ndarray) -> None:
        """Place the base and the arm at rest (start of a door)."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        self._set_base(base_pos, base_yaw)
        self.controller.quat_des[:] = quat
        self.arm.reset(q, home=q)
        mj.mj_forward(m, d)
        self.grip = None
        self.arm.element = None

    def _set_base(self, pos, yaw) -> None:
        quat = base_pose_quat(yaw)
        for d in (self.data, self.controller.ref):
            d.mocap_pos[self._base] = pos
            d.mocap_quat[self._base] = quat

    # -- sensing ---------------------------------------------------------------------
    def tare(self) -> None:
        """Zero the F/T sensor at rest (its bias and the tool's weight)."""
        self.arm.tare()

    def sensor_force_world(self) -> np.ndarray:
        """Tared F/T force (what link 7 exerts on the tool) in world axes (N)."""
        return self.arm.sensor_force_world()

    def observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The local planner's observation in the held point's frame, and an info dict."""
        g = self.grip
        e = g.point.to_local(self.tcp() - g.origin)
        f = self.arm.sensed_force()
        dist = float(np.linalg.norm(e))
        obs = np.array([e[0], e[1], e[2], f, dist], dtype=np.float32)
        info = {"phi_deg": g.point.element.phi_deg, "k": g.point.element.k, "sensed_force": f, "distance": dist}
        if self.seal_model == "analytic":
            px, py, pz = g.p
            st = force_components(*(self.tcp() - g.origin), px, py, pz, g.k, self._a)
            info["force"] = float(st.total)
            info["along"] = float(st.along)
        return obs, info

    # -- the loop ---------------------------------------------------------------------
    def _tick(self, ref=None, vel=(0.0, 0.0, 0.0), q=None, dq=None) -> None:
        """One controller tick of the arm (force source, controller, physics), then
        :meth:`_after_tick`."""
        self.arm.tick(ref, vel, q, dq)

    def _after_tick(self) -> None:
        """After each tick's physics: the seal's attachments, the peak force, a frame."""
        if self.seal is not None:
            self.seal.update()
        if self.grip is not None:
            f = self.arm.sensed_force()
            if f > self.tick_log.peak_force:
                self.tick_log.peak_force = f
        self._ticks += 1
        if self.render_opts is not None and self._ticks % self.render_opts.get("every", 10) == 0:
            self.frames.append(self.render())
        for cb in self.on_tick:
            cb()

    # -- motion primitives -------------------------------------------------------------
    def hold(self, duration: float) -> None:
        """Hold the current Cartesian target (the measured TCP) for ``duration`` s."""
        self.arm.hold(duration)

    def move_joints(self, q_target: np.ndarray, duration: float) -> None:
        """Minimum-jerk joint-space move from the current reference to ``q_target``."""
        self.arm.move_joints(q_target, duration)

    def move_linear(self, x_target: np.ndarray, duration: float) -> None:
        """Straight minimum-jerk Cartesian move of the TCP at the held orientation."""
        self.arm.move_linear(x_target, duration)

    def move_base(self, waypoints: list[tuple[np.ndarray, float]], speed: float) -> float:
        """Drive the mobile base through ``(position, yaw)`` waypoints at about ``speed``
        (m/s) with the arm held in joint space; returns the time taken (s)."""
        t0 = self.time
        q = self.controller.q_ref.copy()
        pos, yaw = self.base_pose()
        for p1, y1 in waypoints:
            p1 = np.asarray(p1, dtype=np.float64)
            dyaw = math.atan2(math.sin(y1 - yaw), math.cos(y1 - yaw))
            dist = float(np.linalg.norm(p1 - pos)) + 0.4 * abs(dyaw)
            n = max(1, int(math.ceil(1.875 * dist / speed / TICK)))
            for i in range(n):
                s, _ = min_jerk((i + 1) / n)
                self._set_base(pos + s * (p1 - pos), yaw + s * dyaw)
                self._tick(q=q)
            pos, yaw = p1, yaw + dyaw
        for _ in range(10):
            self._tick(q=q)
        return self.time - t0

    def set_orientation(self, quat: np.ndarray) -> None:
        self.controller.quat_des[:] = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)

    # -- gripper ----------------------------------------------------------------------
    def seal_position(self, point: GraspPoint) -> np.ndarray:
        """Where the seal is at this grasp point now (what a camera would see)."""
        if self.seal is not None:
            return self.seal.vertex_position(point.index)
        return point.position.copy()

    def grasp(self, point: GraspPoint) -> tuple[bool, str]:
        """Close the gripper on the seal at ``point``; fails if the seal is not within
        the grasp tolerance of the TCP. Tares the sensor first (arm at rest)."""
        x = self.tcp()
        gap = float(np.linalg.norm(self.seal_position(point) - x))
        if gap > self.config.cell.grasp_tolerance:
            return False, f"seal {gap * 1000:.0f} mm from the gripper (tolerance {self.config.cell.grasp_tolerance * 1000:.0f} mm)"
        self.hold(0.1)
        self.tare()
        p = point.preferred_direction()
        if self.seal is not None:
            self.data.eq_active[self._grasp_eq[point.index]] = 1
        self.grip = Grip(point, self.tcp(), point.element.k, (float(p[0]), float(p[1]), float(p[2])))
        if self.seal_model == "analytic":
            self.arm.element = ElementPull(tuple(self.grip.origin), self.grip.p, self.grip.k, self._a)
        self.controller.home[:] = self.controller.q_ref
        self.hold(0.1)
        return True, ""

    def release(self) -> None:
        """Open the gripper."""
        if self.grip is not None and self.seal is not None:
            self.data.eq_active[self._grasp_eq[self.grip.point.index]] = 0
        self.grip = None
        self.arm.element = None  # the next tick takes the pull off the tool
        self.hold(0.1)

    def mark_removed(self, index: int) -> None:
        """Record a point's seal as removed (analytic source: grey its seal drawing out)."""
        self.removed[index] = True
        if self.seal is None:
            for g in self._vis[index]:
                self.model.geom_rgba[g] = (0.15, 0.25, 0.55, 0.12)

    def attached_count(self) -> int | None:
        return None if self.seal is None else self.seal.attached_count

    def is_detached(self, index: int) -> bool:
        return bool(self.seal is not None and not self.seal.attached[index])

    # -- one local-planner step ----------------------------------------------------------
    def local_step(self, action: np.ndarray, force_limit: float | None = None) -> bool:
        """Apply a normalised action (local frame) like the env: displacement of at most
        0.05 m per axis from the measured TCP, inside the 0.5 m workspace ball around
        the grasp position, reached along a minimum-jerk path in 0.15 s; 0.2 s per step.

        ``force_limit``: checked at every 20 ms tick; the step stops at the first tick
        whose sensed force exceeds it and returns True (the caller aborts the attempt)."""
        g = self.grip
        cfg = self.task
        a = np.asarray(action, dtype=np.float64).reshape(3)
        e = g.point.to_local(self.tcp() - g.origin)
        e1 = np.array(move(float(e[0]), float(e[1]), float(e[2]), float(a[0]), float(a[1]), float(a[2]),
                           cfg.max_step, cfg.workspace_radius))
        x0 = self.tcp()
        x1 = g.origin + g.point.to_world(e1)
        self.arm.plan_posture()

        def over_limit(_: int) -> bool:
            return force_limit is not None and self.tick_log.peak_force > force_limit

        return self.arm.move(x0, x1, CONTROL_DT, on_tick=over_limit)

    # -- rendering ---------------------------------------------------------------------
    def render(self) -> np.ndarray:
        o = self.render_opts or {}
        return self.arm.render(width=o.get("width", 640), height=o.get("height", 480), camera=o.get("camera", "overview"))

    def close(self) -> None:
        self.arm.close()


__all__ = ["CONTROL_DT", "DoorCell", "Grip", "TICK"]
