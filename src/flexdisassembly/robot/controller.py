"""Cartesian position control with fixed orientation: differential IK over joint servos.

Two loops, as on a position-controlled industrial arm:

* **Joint servos** (MuJoCo actuators, every physics step): torque
  ``kp (q_ref - q) + kv (dq_ref - dq)`` per joint, clipped to the joint torque limits,
  gravity compensated. The servo integrates its reference ``q_ref`` from the commanded
  joint velocity ``dq_ref`` at the physics rate (an ``integrator`` actuator), so the
  reference ramps smoothly between controller ticks, as a robot's joint interpolator
  does.
* **Differential IK** (this class, every ``tick``: a few physics steps): damped least
  squares on MuJoCo's TCP Jacobian,

  ``dq_ref = z + J^T (J J^T + lambda^2 I)^-1 (v - J z)``,
  ``v = [v_ff + K_p (x_ref - x(q_ref)) ; K_o * orientation error of q_ref]``,

  with ``z`` the null-space motion (7 joints, 6 task coordinates): a weak pull toward
  the home posture plus the posture objective of :meth:`CartesianController.plan_posture`
  (joint torque load, singularity and joint-limit barriers). The IK runs on the
  kinematics of the reference ``q_ref`` (closed-loop inverse kinematics: exact geometry,
  stable at high gain). An integral term on ``q_ref - q`` then makes the servos hold the
  reference against the element's steady pull (the deflection of stiff but finite joint
  servos), and an inertial feed-forward ``M ddq_ref`` removes most of the lag while
  accelerating.

Limits: ``dq_ref`` is scaled as a whole so no joint exceeds its speed limit (clipping
joints one by one would bend the TCP path), ``q_ref`` stays a margin inside the joint
limits, and the integral term is bounded.

Hot path: everything is preallocated and MuJoCo's C routines do the quaternion algebra,
the 6x6 Cholesky solve and the small vector operations.
"""

from __future__ import annotations

import math

import numpy as np

from flexdisassembly.robot.kinematics import TORQUE_LIMITS, VELOCITY_LIMITS


class CartesianController:
    """Moves the TCP site of a 7-joint arm to Cartesian targets at a fixed orientation.

    Args:
        model, data: the compiled MuJoCo model and its data.
        site: name of the controlled site (the TCP).
        joints: names of the 7 arm joints, base to flange. Each needs an ``integrator``
            position servo and a ``velocity`` damper actuator (see ``iiwa14.xml``).
        orientation: desired TCP orientation, a unit quaternion (w, x, y, z) in world.
        tick: controller period (s), a multiple of the physics step.
        position_gain: ``K_p`` (1/s) of the IK's position error.
        orientation_gain: ``K_o`` (1/s) of the IK's orientation error.
        damping: ``lambda`` of the damped least squares (m).
        null_gain: gain (1/s) of the pull toward ``home`` in the null space.
        integral_gain: ``K_i`` (1/s) of the servos' integral action on ``q_ref - q``.
        max_integral: bound of the integral correction per joint (rad).
        limit_margin: ``q_ref`` stays this far inside the joint limits (rad).
        speed_scale: fraction of the data-sheet joint speed limits ``dq_ref`` may use.
        posture_gain: rad/s of self-motion per unit gradient of the posture cost
            (see :meth:`plan_posture`); 0 turns the posture objective off.
        posture_speed: largest self-motion speed from the posture objective (rad/s).
        sigma_0: scale of the singularity barrier (smallest singular value of the TCP
            Jacobian).
    """

    def __init__(
        self,
        model,
        data,
        site: str,
        joints: tuple[str, ...],
        orientation: np.ndarray,
        *,
        tick: float,
        position_gain: float = 50.0,
        orientation_gain: float = 50.0,
        damping: float = 0.01,
        null_gain: float = 1.0,
        integral_gain: float = 20.0,
        max_integral: float = 0.05,
        limit_margin: float = math.radians(2.0),
        speed_scale: float = 0.95,
        posture_gain: float = 3.0,
        posture_speed: float = 1.0,
        sigma_0: float = 0.15,
    ):
        import mujoco

        self._mj = mujoco
        self.model, self.data = model, data
        self.ref = mujoco.MjData(model)  # kinematics of the reference joints q_ref
        self.site = model.site(site).id
        self.n = len(joints)
        self._bind_joints(joints, limit_margin, speed_scale)
        self._set_gains(tick, position_gain, orientation_gain, integral_gain, null_gain, posture_gain, posture_speed,
                        sigma_0)
        self.quat_des = np.asarray(orientation, dtype=np.float64).reshape(4) / np.linalg.norm(orientation)
        self._init_state(max_integral)
        self._allocate(damping)

    def _bind_joints(self, joints: tuple[str, ...], limit_margin: float, speed_scale: float) -> None:
        """Find the arm's joints, servos and dampers in the model (consecutive, in joint
        order: the hot path works on slices) and their position and speed limits."""
        model, n = self.model, self.n
        jids = [model.joint(j).id for j in joints]
        qadr = np.array([model.jnt_qposadr[j] for j in jids])
        dadr = np.array([model.jnt_dofadr[j] for j in jids])
        if not (np.all(np.diff(qadr) == 1) and np.all(np.diff(dadr) == 1)):
            raise ValueError("joints: must be consecutive in qpos/qvel (one serial arm)")
        self._q = slice(int(qadr[0]), int(qadr[0]) + n)
        self._dof = slice(int(dadr[0]), int(dadr[0]) + n)
        servo = [self._actuator(j, name, integrator=True) for j, name in zip(jids, joints)]
        damper = [self._actuator(j, name, integrator=False) for j, name in zip(jids, joints)]
        for ids, what in ((servo, "servos"), (damper, "dampers")):
            if ids != list(range(ids[0], ids[0] + n)):
                raise ValueError(f"joints: their {what} must be consecutive actuators, in joint order")
        self._servo = slice(servo[0], servo[0] + n)
        self._damper = slice(damper[0], damper[0] + n)
        act0 = int(model.actuator_actadr[servo[0]])
        self._act = slice(act0, act0 + n)
        self._inv_kv = 1.0 / model.actuator_gainprm[self._damper, 0]
        rng = model.jnt_range[jids]
        self._q_min, self._q_max = rng[:, 0].copy(), rng[:, 1].copy()
        self.q_low = rng[:, 0] + limit_margin
        self.q_high = rng[:, 1] - limit_margin
        self.dq_max = speed_scale * VELOCITY_LIMITS[:n]
        self._inv_dq_max = 1.0 / self.dq_max

    def _set_gains(self, tick: float, position_gain: float, orientation_gain: float, integral_gain: float,
                   null_gain: float, posture_gain: float, posture_speed: float, sigma_0: float) -> None:
        """The controller period and gains, checked: the IK is stable for ``0 < gain * tick < 2``."""
        if not tick > 0:
            raise ValueError(f"tick: must be > 0 s, got {tick!r}")
        self.tick = float(tick)
        if not (0 < position_gain * tick < 2 and 0 < orientation_gain * tick < 2):
            raise ValueError(f"position_gain/orientation_gain: need 0 < gain * tick < 2 (a stable IK), got "
                             f"{position_gain!r}/{orientation_gain!r} at tick {tick!r} s")
        self.kp, self.ko = float(position_gain), float(orientation_gain)
        self.ki = float(integral_gain) * self.tick
        self.kn = float(null_gain)
        self.posture_gain = float(posture_gain)
        self.posture_speed = float(posture_speed)
        self.sigma_0 = float(sigma_0)

    def _init_state(self, max_integral: float) -> None:
        """The controller's state (references, integral term, posture motion) and its bounds."""
        n = self.n
        self.home = np.zeros(n)
        self.q_ref = np.zeros(n)
        self.q_int = np.zeros(n)
        self._i_max = float(max_integral) * np.ones(n)
        self._neg_i_max = -self._i_max
        self._z_max = 0.2 * self.dq_max  # the home pull never takes more than 20% of a joint's speed
        self._neg_z_max = -self._z_max
        self._posture_z = np.zeros(n)
        self._fd_eps = 1e-3
        self._limit_0 = math.radians(10.0)
        self._inv_tau_max = 1.0 / TORQUE_LIMITS[:n]
        self._inv_tick = 1.0 / self.tick

    def _allocate(self, damping: float) -> None:
        """Work arrays and persistent views into MuJoCo's arrays: the hot path allocates nothing."""
        model, data, n = self.model, self.data, self.n
        self._jac = np.zeros((6, model.nv))
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]
        self._J = self._jac[:, self._dof]
        self._ref_q = self.ref.qpos[self._q]
        self._meas_q = data.qpos[self._q]
        self._act_view = data.act[self._act]
        self._servo_view = data.ctrl[self._servo]
        self._damper_view = data.ctrl[self._damper]
        self._acc = np.zeros(model.nv)
        self._tau = np.zeros(model.nv)
        self._acc_arm = self._acc[self._dof]
        self._tau_arm = self._tau[self._dof]
        self._quat, self._rot, self._werr = np.zeros(4), np.zeros(3), np.zeros(3)
        self._v, self._y, self._t6 = np.zeros(6), np.zeros(6), np.zeros(6)
        self._A = np.zeros((6, 6))
        self._eye = float(damping) ** 2 * np.eye(6)
        self._z, self._dq, self._dq_prev = np.zeros(n), np.zeros(n), np.zeros(n)
        self._t7, self._cmd, self._q_end = np.zeros(n), np.zeros(n), np.zeros(n)

    def _actuator(self, joint_id: int, joint: str, integrator: bool) -> int:
        m = self.model
        dyn = self._mj.mjtDyn.mjDYN_INTEGRATOR if integrator else self._mj.mjtDyn.mjDYN_NONE
        ids = np.flatnonzero((m.actuator_trnid[:, 0] == joint_id) & (m.actuator_trntype == 0) & (m.actuator_dyntype == dyn))
        if len(ids) != 1:
            kind = "integrator position servo" if integrator else "velocity damper"
            raise ValueError(f"joints: {joint} needs exactly one {kind} actuator, found {len(ids)}")
        return int(ids[0])

    # -- state ------------------------------------------------------------------------
    def reset(self, q: np.ndarray, home: np.ndarray | None = None) -> None:
        """Put the arm at rest at joints ``q``, servo references on it; ``home`` (default
        ``q``) is the posture the null space pulls toward."""
        d = self.data
        d.qpos[self._q] = q
        d.qvel[self._dof] = 0.0
        self.q_ref[:] = q
        self.q_int[:] = 0.0
        self._dq_prev[:] = 0.0
        self._posture_z[:] = 0.0
        self.home[:] = q if home is None else home
        self._act_view[:] = q
        self._servo_view[:] = 0.0
        self._damper_view[:] = 0.0

    def set_joint_reference(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Drive the servos in joint space for one tick: reference ``q`` (rad) moving at
        ``dq`` (rad/s, default 0), bypassing the IK (joint-space transfers of a planner).
        The integral correction is kept and the controller's state follows, so a later
        :meth:`update` continues smoothly from ``q``."""
        n = self.n
        q = np.clip(np.asarray(q, dtype=np.float64).reshape(n), self.q_low, self.q_high)
        dq = np.zeros(n) if dq is None else np.asarray(dq, dtype=np.float64).reshape(n)
        self.q_ref[:] = q
        self._act_view[:] = np.clip(q + self.q_int, self.q_low, self.q_high)
        self._servo_view[:] = dq
        self._damper_view[:] = dq
        self._dq_prev[:] = dq
        self._posture_z[:] = 0.0

    @property
    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._q]

    @property
    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._dof]

    def tcp_position(self) -> np.ndarray:
        return self.data.site_xpos[self.site]

    def orientation_error(self, data=None) -> np.ndarray:
        """Rotation vector (rad, world axes) from the TCP's orientation to the desired one."""
        mj = self._mj
        d = self.data if data is None else data
        mj.mju_mat2Quat(self._quat, d.site_xmat[self.site])
        mj.mju_subQuat(self._rot, self.quat_des, self._quat)
        mj.mju_rotVecQuat(self._werr, self._rot, self._quat)
        return self._werr

    def orientation_error_deg(self) -> float:
        """Angle (deg) between the measured TCP orientation and the desired one."""
        w = self.orientation_error()
        return math.degrees(math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]))

    # -- posture (the 7th degree of freedom) ---------------------------------------------
    def plan_posture(self, force) -> float:
        """Choose how the null space moves the arm over the next ticks: down the gradient
        of a posture cost along the arm's self-motion direction (the elbow swivel, which
        leaves the TCP pose unchanged to first order). Returns the cost at ``q_ref``.

        The cost has three parts. The joint torque load ``sum_i (tau_i / tau_max_i)^4``
        with ``tau = J^T F`` for the external force ``F`` on the TCP (world, N; the F/T
        reading): holding a given pull, the torque on each joint depends on the posture,
        and with the elbow swung the right way the 40 N m wrist joints are spared. A
        singularity barrier ``(sigma_0 / sigma_min)^2`` on the smallest singular value of
        the Jacobian, so the arm swivels away from configurations where a small TCP step
        needs fast joint motion. And a joint-limit barrier ``sum_i (10 deg / margin_i)^2``
        (``margin_i``: distance of joint ``i`` to its nearer limit), so the swivel does
        not park a joint on its stop. The gradient is a central difference along the
        self-motion direction on the reference kinematics; called once per control step.
        """
        mj, m, r = self._mj, self.model, self.ref
        f = np.asarray(force, dtype=np.float64).reshape(3)
        q0 = self.q_ref.copy()
        costs = []
        n = None
        for step in (0.0, self._fd_eps, -self._fd_eps):
            self._ref_q[:] = q0 if n is None else q0 + step * n
            mj.mj_kinematics(m, r)
            mj.mj_comPos(m, r)
            mj.mj_jacSite(m, r, self._jacp, self._jacr, self.site)
            if n is None:
                # Self-motion direction: the right singular vector of the 6x7 Jacobian
                # with no singular value; sign fixed for a reproducible gradient.
                u, sv, vt = np.linalg.svd(self._J)
                n = vt[-1]
                if n[np.argmax(np.abs(n))] < 0:
                    n = -n
                u_min, v_min = u[:, -1], vt[5]
                sigma = float(sv[-1])
            else:
                # First-order change of the smallest singular value: u^T J v.
                sigma = float(u_min @ self._J @ v_min)
            tau = self._J[:3].T @ f
            load = float(np.sum((tau * self._inv_tau_max) ** 4))
            barrier = (self.sigma_0 / max(sigma, 1e-6)) ** 2
            qs = self._ref_q
            margin = np.maximum(np.minimum(qs - self._q_min, self._q_max - qs), 1e-3)
            limits = float(np.sum((self._limit_0 / margin) ** 2))
            costs.append(load + barrier + limits)
        self._ref_q[:] = q0
        grad = (costs[1] - costs[2]) / (2.0 * self._fd_eps)
        speed = max(-self.posture_speed, min(self.posture_speed, -self.posture_gain * grad))
        self._posture_z[:] = speed * n
        return costs[0]

    # -- one controller period -----------------------------------------------------------
    def update(self, x_ref, v_ref=(0.0, 0.0, 0.0)) -> None:
        """One tick toward the world point ``x_ref`` (feed-forward velocity ``v_ref``):
        solve for ``dq_ref`` on the reference kinematics and hand the servos their
        reference, its rate over the coming tick and the feed-forwards."""
        mj, m, r = self._mj, self.model, self.ref
        q_ref = self.q_ref
        self._ref_q[:] = q_ref
        mj.mj_kinematics(m, r)
        mj.mj_comPos(m, r)
        x = r.site_xpos[self.site]
        w = self.orientation_error(r)
        v = self._v
        kp, ko = self.kp, self.ko
        v[0] = v_ref[0] + kp * (x_ref[0] - x[0])
        v[1] = v_ref[1] + kp * (x_ref[1] - x[1])
        v[2] = v_ref[2] + kp * (x_ref[2] - x[2])
        v[3] = ko * w[0]
        v[4] = ko * w[1]
        v[5] = ko * w[2]
        mj.mj_jacSite(m, r, self._jacp, self._jacr, self.site)
        J, A, y, z, dq, t7 = self._J, self._A, self._y, self._z, self._dq, self._t7
        # dq = z + J^T (J J^T + lambda^2 I)^-1 (v - J z)
        mj.mju_sub(z, self.home, q_ref)
        mj.mju_scl(z, z, self.kn)
        np.minimum(z, self._z_max, out=z)
        np.maximum(z, self._neg_z_max, out=z)
        z += self._posture_z
        np.dot(J, z, out=self._t6)
        np.subtract(v, self._t6, out=self._t6)
        np.matmul(J, J.T, out=A)
        A += self._eye
        mj.mju_cholFactor(A, 0.0)
        mj.mju_cholSolve(y, A, self._t6)
        np.dot(J.T, y, out=dq)
        dq += z
        np.multiply(dq, self._inv_dq_max, out=t7)
        over = max(t7.max(), -t7.min())
        if over > 1.0:
            dq *= 1.0 / over
        # Reference at the end of the tick, inside the limits; the servo ramps to it.
        q_end = self._q_end
        mj.mju_addScl(q_end, q_ref, dq, self.tick)
        np.minimum(q_end, self.q_high, out=q_end)
        np.maximum(q_end, self.q_low, out=q_end)
        mj.mju_sub(dq, q_end, q_ref)
        mj.mju_scl(dq, dq, self._inv_tick)
        # Integral action on the servo error, bounded and kept inside the joint limits.
        q_int = self.q_int
        mj.mju_sub(t7, q_ref, self._meas_q)
        mj.mju_addToScl(q_int, t7, self.ki)
        np.minimum(q_int, self._i_max, out=q_int)
        np.maximum(q_int, self._neg_i_max, out=q_int)
        cmd = self._cmd
        mj.mju_add(cmd, q_ref, q_int)
        np.minimum(cmd, self.q_high, out=cmd)
        np.maximum(cmd, self.q_low, out=cmd)
        self._act_view[:] = cmd
        self._servo_view[:] = dq
        # Damper: velocity feed-forward plus the inertial feed-forward M ddq_ref
        # (M of the measured state at the last physics step).
        mj.mju_sub(self._acc_arm, dq, self._dq_prev)
        mj.mju_scl(self._acc_arm, self._acc_arm, self._inv_tick)
        self._dq_prev[:] = dq
        mj.mj_mulM(m, self.data, self._tau, self._acc)
        np.multiply(self._tau_arm, self._inv_kv, out=t7)
        t7 += dq
        self._damper_view[:] = t7
        q_ref[:] = q_end


def solve_ik(model, data, site: str, joints: tuple[str, ...], target: np.ndarray, orientation: np.ndarray,
             q0: np.ndarray, *, home: np.ndarray | None = None, iterations: int = 300, tol: float = 1e-5,
             margin: float = math.radians(2.0)) -> tuple[np.ndarray, bool]:
    """Kinematic IK (no dynamics): joints putting ``site`` at ``target`` with
    ``orientation``, by damped Gauss-Newton from ``q0``; ``(q, converged)``.

    Used at reset (to place the arm) and by the workspace study. Leaves ``data``'s
    kinematics at the solution.
    """
    import mujoco

    sid = model.site(site).id
    jids = [model.joint(j).id for j in joints]
    qadr = np.array([model.jnt_qposadr[j] for j in jids])
    dadr = np.array([model.jnt_dofadr[j] for j in jids])
    rng = model.jnt_range[jids]
    lo, hi = rng[:, 0] + margin, rng[:, 1] - margin
    quat_des = np.asarray(orientation, dtype=np.float64) / np.linalg.norm(orientation)
    q = np.clip(np.asarray(q0, dtype=np.float64).copy(), lo, hi)
    home = q.copy() if home is None else np.asarray(home, dtype=np.float64)
    jac = np.zeros((6, model.nv))
    quat, rot, werr = np.zeros(4), np.zeros(3), np.zeros(3)
    err = np.zeros(6)
    for _ in range(iterations):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err[:3] = target - data.site_xpos[sid]
        mujoco.mju_mat2Quat(quat, data.site_xmat[sid])
        mujoco.mju_subQuat(rot, quat_des, quat)
        mujoco.mju_rotVecQuat(werr, rot, quat)
        err[3:] = werr
        if np.linalg.norm(err[:3]) < tol and np.linalg.norm(err[3:]) < 10 * tol:
            return q, True
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], sid)
        J = jac[:, dadr]
        z = 0.01 * (home - q)
        dq = z + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err - J @ z)
        biggest = np.max(np.abs(dq))
        if biggest > 0.2:
            dq *= 0.2 / biggest
        q = np.clip(q + dq, lo, hi)
    return q, False
