"""How hard the iiwa 14 can pull along a straight line from G: its static holding capacity.

The element pulls the TCP back toward G with ``F = k d`` on the ideal line (docs/task.md force
model at ``theta = 0``). Gravity is compensated (``gravcomp``), so what the joints must
hold at rest is ``tau = J^T F``; joint ``i`` saturates once ``|tau_i|`` reaches its limit.
The largest pull the arm can hold at a point is therefore
``F_max = 1 / max_i (|J_i^T u| / tau_max_i)`` (``u`` the unit pull), and the joint that
reaches its limit first is the one that binds. This module computes ``F_max`` along the
line for two postures:

* ``controller``: the posture the Cartesian controller holds, followed by IK continuation
  from the home posture with the null space pulled toward home (what the run-time
  controller converges to within a pull, checked by episodes in
  ``studies/robot_feasibility.py``);
* ``best``: the best elbow swivel at each point (the self-motion manifold traced both
  ways), the arm's physical bound that a better posture planner could reach.

Where the IK finds no pose (reach or joint limits at the fixed tool orientation) the
capacity is 0 and the reason is recorded. MuJoCo is imported by the functions that use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexdisassembly.robot.controller import solve_ik
from flexdisassembly.robot.kinematics import TORQUE_LIMITS
from flexdisassembly.robot.model import JOINT_NAMES, ROBOT_PREFIX

#: Binding-limit codes in the map: 1..7 a joint's torque, these two the pose itself.
REACH, JOINT_LIMIT = 0, -1

_MARGIN = math.radians(2.0)  # the controller keeps q_ref this far inside the limits


@dataclass
class Line:
    """Holding capacity along one straight line from G (arrays over ``distance``)."""

    capacity: np.ndarray
    """Largest holdable pull (N), 0 where the pose is unreachable."""
    limit: np.ndarray
    """What binds: joint 1..7 (its torque), :data:`REACH` or :data:`JOINT_LIMIT`."""


class CapacityProbe:
    """Static capacity of one arm in a compiled scene (MuJoCo's kinematics and Jacobian).

    Args:
        model: the compiled scene holding the arm (the extraction cell, or a door cell).
        home: home joint posture (rad), TCP at G.
        grasp_point: G in world axes (m).
        orientation: fixed tool orientation (w, x, y, z).
        data: the scene's ``MjData`` to work in (a door planner's, its base placed); default a new one.
        prefix: the name prefix the arm was attached with.
    """

    def __init__(self, model, home, grasp_point, orientation, *, data=None, prefix: str = ROBOT_PREFIX):
        import mujoco  # lazy: MuJoCo is the optional robot extra

        self._mj = mujoco
        self.model = model
        self.data = mujoco.MjData(model) if data is None else data
        self.home = np.asarray(home, dtype=np.float64)
        self.G = np.asarray(grasp_point, dtype=np.float64)
        self.quat = np.asarray(orientation, dtype=np.float64)
        self.joints = tuple(prefix + j for j in JOINT_NAMES)
        self.site = prefix + "tcp"
        self._sid = model.site(self.site).id
        jids = [model.joint(j).id for j in self.joints]
        self._dof = np.array([model.jnt_dofadr[j] for j in jids])
        self._qadr = np.array([model.jnt_qposadr[j] for j in jids])
        rng = model.jnt_range[jids]
        self._lo, self._hi = rng[:, 0] + _MARGIN, rng[:, 1] - _MARGIN
        self._jac = np.zeros((6, model.nv))

    def _jacobian(self, q: np.ndarray) -> np.ndarray:
        mj, m, d = self._mj, self.model, self.data
        d.qpos[self._qadr] = q
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_jacSite(m, d, self._jac[:3], self._jac[3:], self._sid)
        return self._jac[:, self._dof].copy()

    def load(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Joint torque over its limit per newton of pull along ``u`` at posture ``q``."""
        return np.abs(self._jacobian(q)[:3].T @ u) / TORQUE_LIMITS

    def _solve(self, x: np.ndarray, q0: np.ndarray, home: np.ndarray, iterations: int = 200):
        return solve_ik(self.model, self.data, self.site, self.joints, x, self.quat, q0, home=home,
                        iterations=iterations, tol=1e-5)

    def _best_swivel(self, q: np.ndarray, x: np.ndarray, u: np.ndarray, steps: int = 60,
                     step: float = 0.05) -> np.ndarray:
        """Lowest-load posture on the self-motion manifold through ``q`` (TCP pose kept),
        traced both ways in steps of ``step`` rad until a joint limit or ``steps``."""
        best_q, best = q, float(np.max(self.load(q, u)))
        for sign in (1.0, -1.0):
            qq, prev = q.copy(), None
            for _ in range(steps):
                n = np.linalg.svd(self._jacobian(qq))[2][-1]
                if prev is None:
                    n = n * sign * math.copysign(1.0, n[np.argmax(np.abs(n))])
                elif n @ prev < 0:
                    n = -n
                prev = n
                trial = qq + step * n
                if np.any(trial < self._lo) or np.any(trial > self._hi):
                    break
                qq, ok = self._solve(x, trial, trial, iterations=30)
                if not ok:
                    break
                r = float(np.max(self.load(qq, u)))
                if r < best:
                    best_q, best = qq.copy(), r
        return best_q

    def line(self, phi_deg: float, distances, posture: str = "controller") -> Line:
        """Capacity at ``distances`` (m, increasing) along the horizontal line at ``phi_deg``."""
        phi = math.radians(float(phi_deg))
        return self.along(np.array([math.cos(phi), math.sin(phi), 0.0]), distances, posture)

    def along(self, p, distances, posture: str = "controller") -> Line:
        """Capacity at ``distances`` (m, increasing) along the unit direction ``p`` from G."""
        if posture not in ("controller", "best"):
            raise ValueError(f"posture: must be 'controller' or 'best', got {posture!r}")
        p = np.asarray(p, dtype=np.float64)
        dist = np.asarray(distances, dtype=np.float64)
        cap, limit = np.zeros(dist.shape), np.full(dist.shape, REACH, dtype=np.int64)
        q = self.home.copy()
        for i, dd in enumerate(dist):
            x = self.G + dd * p
            q, ok = self._solve(x, q, self.home)
            if not ok:
                at_stop = np.any(q <= self._lo + 1e-9) or np.any(q >= self._hi - 1e-9)
                limit[i:] = JOINT_LIMIT if at_stop else REACH
                break
            qb = self._best_swivel(q, x, p) if posture == "best" else q
            ratio = self.load(qb, p)
            cap[i] = 1.0 / max(float(np.max(ratio)), 1e-12)
            limit[i] = int(np.argmax(ratio)) + 1
        return Line(cap, limit)
