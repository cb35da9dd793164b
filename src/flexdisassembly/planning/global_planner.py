"""The global planner: the order of the grasp points, where the robot stands for each,
the arm's pose at each, and collision-free joint-space moves between them.

* **Order.** Along the seal from its free end. A peel can only continue where the seal
  before it is already loose (pulling a point in the middle of attached seal drags both
  neighbours), so the order is fixed by the seal, not by travel distance.
* **Stations.** The mobile base is parked facing the seal, ``cell.standoff`` from it.
  Consecutive points share a station as long as, from the base pose serving them all,
  every one of them passes the reach check: IK at fixed tool orientation (inside the joint
  limits, 2 deg margin) for the grasp pose, the approach pose above it, and its extraction
  envelope (``d`` = 0.1, 0.2, ``d_s``, ``d_s`` + 0.1 m along the preferred direction and
  30 deg to either side of it, in the point's local frame), all without the arm touching
  the door or the table. Greedy: a station grows along the seal until the next point fails.
* **Poses.** IK for the grasp pose (the TCP on the seal, tool axis down, fingers across
  the seal) and the approach pose (``approach_height`` above it).
* **Transfers.** From wherever the arm is after the retreat to the next approach pose:
  a straight line in joint space, sampled every 2 deg of the largest joint and checked for
  collisions with MuJoCo (the arm's geoms against the door and the table, in a
  collision-only copy of the scene); if it collides, via poses lifted above both ends; a
  base move (arm held) when the station changes, also checked. The descent onto the seal
  and the extraction are checked without the fingertips (they straddle the seal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexdisassembly.planning.door_config import DoorConfig
from flexdisassembly.planning.grasp import GraspPoint, grasp_points, seal_height
from flexdisassembly.planning.scene import ROBOT_PREFIX, base_pose_quat, compile_scene
from flexdisassembly.robot.capacity import CapacityProbe
from flexdisassembly.robot.controller import solve_ik
from flexdisassembly.robot.feasibility import limit_name, shipped_map
from flexdisassembly.robot.kinematics import VELOCITY_LIMITS
from flexdisassembly.robot.model import JOINT_NAMES

#: IK seeds relative to a base facing the point (deg; joint 1 is turned toward the point).
_SEEDS_DEG = ((0, 40, 0, -80, 0, 60, 0), (0, 60, 0, -60, 0, 60, 0), (0, 20, 0, -100, 0, 60, 0),
              (0, -40, 0, 80, 0, -60, 0))
#: Envelope of the reach check: distances (m, d_s + 0.1 last) and angles from p (deg).
ENVELOPE_ANGLES = (-30.0, 0.0, 30.0)


class PlanningError(RuntimeError):
    """No plan: a point cannot be reached, or no collision-free move was found."""


@dataclass
class Station:
    """A parking pose of the mobile base and the points served from it."""

    index: int
    position: np.ndarray
    yaw: float
    points: list[int] = field(default_factory=list)


@dataclass
class PointPlan:
    """The global plan of one grasp point."""

    point: GraspPoint
    station: int
    q_grasp: np.ndarray
    q_approach: np.ndarray
    approach: np.ndarray
    tool_quat: np.ndarray


@dataclass
class Segment:
    """One move of a transfer: ``kind`` ``"joints"`` (target joint angles), ``"base"``
    (waypoints of the base) or ``"linear"`` (a Cartesian TCP target), with its duration."""

    kind: str
    target: object
    duration: float


@dataclass
class GlobalPlan:
    order: list[int]
    stations: list[Station]
    points: dict[int, PointPlan]


class GlobalPlanner:
    """Plans a door (see the module docstring); kinematics and collisions on its own
    collision-only copy of the cell."""

    def __init__(self, config: DoorConfig):
        import mujoco  # lazy: MuJoCo is the optional `mujoco` extra

        self._mj = mujoco
        self.config = config
        self.points = grasp_points(config)
        self.model = compile_scene(config, "none", collision=True)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.joints = tuple(ROBOT_PREFIX + j for j in JOINT_NAMES)
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in self.joints])
        self._base = int(m.body("base").mocapid[0])
        self.site = ROBOT_PREFIX + "tcp"
        tool = m.body(ROBOT_PREFIX + "tool").id
        self._fingers = [g for g in range(m.ngeom) if m.geom_bodyid[g] == tool and m.geom_pos[g][2] > 0.12]
        self._finger_type = m.geom_contype[self._fingers].copy()
        self.z_seal = seal_height(config.door, config.seal)
        rng = m.jnt_range[[m.joint(j).id for j in self.joints]]
        self.q_low, self.q_high = rng[:, 0], rng[:, 1]

    # -- kinematics ---------------------------------------------------------------------
    def _set_base(self, pos, yaw) -> None:
        self.data.mocap_pos[self._base] = pos
        self.data.mocap_quat[self._base] = base_pose_quat(yaw)

    def ik(self, target: np.ndarray, quat: np.ndarray, seeds: list[np.ndarray], home=None, base=None) -> np.ndarray | None:
        """Joints putting the TCP at ``target`` with orientation ``quat`` (from the first
        seed that converges), with the base at ``base`` = ``(pos, yaw)`` (default: where
        it was last put); None if none converges inside the joint limits."""
        if base is not None:
            self._set_base(*base)
        for s in seeds:
            q, ok = solve_ik(self.model, self.data, self.site, self.joints, np.asarray(target, dtype=np.float64), quat,
                             s, home=s if home is None else home, iterations=150, tol=1e-4)
            if ok:
                return q
        return None

    def collides(self, q: np.ndarray, base=None, fingers: bool = True) -> bool:
        """Whether the arm at joints ``q`` (base pose ``(pos, yaw)`` if given) touches the
        door or the table; ``fingers=False`` leaves the fingertips out."""
        mj, m, d = self._mj, self.model, self.data
        if base is not None:
            self._set_base(*base)
        if not fingers:
            m.geom_contype[self._fingers] = 0
        d.qpos[self._qadr] = q
        mj.mj_kinematics(m, d)
        mj.mj_collision(m, d)
        hit = d.ncon > 0
        if not fingers:
            m.geom_contype[self._fingers] = self._finger_type
        return bool(hit)

    def _seeds(self, base_pos, base_yaw, target) -> list[np.ndarray]:
        rel = np.asarray(target)[:2] - np.asarray(base_pos)[:2]
        bearing = math.atan2(rel[1], rel[0]) - base_yaw
        bearing = math.atan2(math.sin(bearing), math.cos(bearing))  # joint 1 seed inside its range
        out = []
        for s in _SEEDS_DEG:
            q = np.radians(np.array(s, dtype=np.float64))
            q[0] = bearing
            out.append(q)
        return out

    def envelope(self, point: GraspPoint) -> list[np.ndarray]:
        """World targets of the reach check for a point (after the grasp and approach)."""
        ds = 1.0 / 3.0
        out = []
        for dist in (0.1, 0.2, ds, ds + 0.1):
            for ang in ENVELOPE_ANGLES:
                a = math.radians(point.element.phi_deg + ang)
                out.append(point.position + dist * point.to_world([math.cos(a), math.sin(a), 0.0]))
        return out

    def reach(self, point: GraspPoint, base_pos, base_yaw, seed: np.ndarray | None = None) -> PointPlan | None:
        """The point's plan from a base pose, or None if it fails the reach check.

        IK branches are tried in turn (``seed`` first: the previous point's grasp joints,
        so consecutive points keep the same arm configuration and the transfers stay
        short); the first whose grasp, approach and whole envelope pass wins."""
        self._set_base(base_pos, base_yaw)
        quat = point.tool_quat()
        seeds = ([np.asarray(seed, dtype=np.float64)] if seed is not None else []) + self._seeds(base_pos, base_yaw,
                                                                                                   point.position)
        approach = point.position + self.config.cell.approach_height * point.normal
        for s in seeds:
            q_g = self.ik(point.position, quat, [s])
            if q_g is None or self.collides(q_g, fingers=False):
                continue
            q_a = self.ik(approach, quat, [q_g], home=q_g)
            if q_a is None or self.collides(q_a):
                continue
            q = q_g
            for x in self.envelope(point):
                q = self.ik(x, quat, [q, q_g], home=q_g)
                if q is None or self.collides(q, fingers=False):
                    break
            else:
                return PointPlan(point, -1, q_g, q_a, approach, quat)
        return None

    def robot_feasibility(self, pp: PointPlan, base) -> str:
        """``feasible``, or ``infeasible (torque J6)`` when the arm, from the base pose
        ``(pos, yaw)``, cannot hold the point's element out to ``d_s`` along its ideal line
        (static joint torques within the robot map's margin; ``robot/feasibility.py``):
        such a point is the robot's failure, not the local planner's."""
        self._set_base(*base)
        fmap = shipped_map()
        probe = CapacityProbe(self.model, pp.q_grasp, pp.point.position, pp.tool_quat, data=self.data,
                              prefix=ROBOT_PREFIX)
        dist = fmap.distance[fmap.distance <= fmap.extraction_distance + 1e-9]
        line = probe.along(pp.point.preferred_direction(), dist)
        k = fmap.margin * line.capacity / dist
        i = int(np.argmin(k))
        return "feasible" if pp.point.element.k <= k[i] else f"infeasible ({limit_name(line.limit[i])})"

    # -- stations and the plan -----------------------------------------------------------
    def station_pose(self, idx: list[int]) -> tuple[np.ndarray, float]:
        """Base pose serving points ``idx``: facing their mean inward direction,
        ``standoff`` behind their centroid, ``base_height`` above the seal plane."""
        pts = [self.points[i] for i in idx]
        c = np.mean([p.position for p in pts], axis=0)
        w = np.mean([p.inward for p in pts], axis=0)
        w[2] = 0.0
        w /= np.linalg.norm(w)
        pos = np.array([c[0] - self.config.cell.standoff * w[0], c[1] - self.config.cell.standoff * w[1],
                        self.z_seal + self.config.cell.base_height])
        return pos, math.atan2(w[1], w[0])

    def plan(self, progress=None) -> GlobalPlan:
        """Order, stations and per-point poses; raises :class:`PlanningError` if a point
        cannot be reached even from a station of its own."""
        order = list(range(len(self.points)))
        stations: list[Station] = []
        plans: dict[int, PointPlan] = {}
        group: list[int] = []
        group_plans: dict[int, PointPlan] = {}
        for i in order:
            trial = group + [i]
            pos, yaw = self.station_pose(trial)
            trial_plans = {}
            prev = None
            for j in trial:
                pp = self.reach(self.points[j], pos, yaw, seed=prev)
                if pp is None:
                    break
                trial_plans[j] = pp
                prev = pp.q_grasp
            if len(trial_plans) == len(trial):
                group, group_plans = trial, trial_plans
                continue
            if not group:
                raise PlanningError(f"grasp point {i}: not reachable even from a station of its own "
                                    f"(cell.standoff {self.config.cell.standoff} m, base_height "
                                    f"{self.config.cell.base_height} m)")
            stations.append(self._close(len(stations), group, group_plans, plans))
            pos, yaw = self.station_pose([i])
            pp = self.reach(self.points[i], pos, yaw, seed=group_plans[group[-1]].q_grasp)
            if pp is None:
                raise PlanningError(f"grasp point {i}: not reachable even from a station of its own")
            group, group_plans = [i], {i: pp}
            if progress:
                progress(i)
        stations.append(self._close(len(stations), group, group_plans, plans))
        return GlobalPlan(order, stations, plans)

    def _close(self, index, group, group_plans, plans) -> Station:
        pos, yaw = self.station_pose(group)
        st = Station(index, pos, yaw, list(group))
        for j in group:
            group_plans[j].station = index
            plans[j] = group_plans[j]
        return st

    # -- transfers ---------------------------------------------------------------------
    def joint_duration(self, q0, q1) -> float:
        """Minimum-jerk time for a joint move within ``joint_speed_scale`` of the limits."""
        dq = np.abs(np.asarray(q1) - np.asarray(q0))
        peak = 1.875 * float(np.max(dq / (self.config.cell.joint_speed_scale * VELOCITY_LIMITS)))
        return max(0.3, peak)

    def path_free(self, q0, q1, base) -> bool:
        n = max(2, int(math.ceil(np.max(np.abs(np.asarray(q1) - np.asarray(q0))) / math.radians(2.0))) + 1)
        self._set_base(*base)
        return not any(self.collides(q0 + (q1 - q0) * s) for s in np.linspace(0.0, 1.0, n))

    def transfer(self, q_from: np.ndarray, base_from: tuple[np.ndarray, float], station_to: Station,
                 to: PointPlan) -> list[Segment]:
        """Moves from joints ``q_from`` (base at ``base_from``) to the approach pose of
        ``to``; raises :class:`PlanningError` if none is found collision free."""
        segs: list[Segment] = []
        q = np.asarray(q_from, dtype=np.float64)
        base_to = (station_to.position, station_to.yaw)
        moving = (np.linalg.norm(base_from[0] - station_to.position) > 1e-6
                  or abs(base_from[1] - station_to.yaw) > 1e-6)
        if moving:
            # base move with the arm held where it is; lift the arm first if it would hit
            q_hold = q
            if not self._base_path_free(q_hold, base_from, base_to):
                q_hold = self.lifted(q, base_from, 0.25)
                if q_hold is None or not self._base_path_free(q_hold, base_from, base_to):
                    raise PlanningError(f"grasp point {to.point.index}: no collision-free base move to station "
                                        f"{station_to.index}")
                segs.append(Segment("joints", q_hold, self.joint_duration(q, q_hold)))
            dist = float(np.linalg.norm(base_to[0] - base_from[0]))
            segs.append(Segment("base", [base_to], dist / self.config.cell.base_speed))
            q = q_hold
        if self.path_free(q, to.q_approach, base_to):
            segs.append(Segment("joints", to.q_approach, self.joint_duration(q, to.q_approach)))
            return segs
        up_a = self.lifted(q, base_to, 0.25)
        up_b = self.lifted(to.q_approach, base_to, 0.25)
        if up_a is not None and up_b is not None:
            legs = [(q, up_a), (up_a, up_b), (up_b, to.q_approach)]
            if all(self.path_free(a, b, base_to) for a, b in legs):
                segs += [Segment("joints", b, self.joint_duration(a, b)) for a, b in legs]
                return segs
        raise PlanningError(f"grasp point {to.point.index}: no collision-free transfer found")

    def _base_path_free(self, q, base_from, base_to) -> bool:
        p0, y0 = base_from
        p1, y1 = base_to
        dy = math.atan2(math.sin(y1 - y0), math.cos(y1 - y0))
        n = max(2, int(math.ceil(np.linalg.norm(p1 - p0) / 0.05)) + 1)
        return not any(self.collides(q, (p0 + (p1 - p0) * s, y0 + s * dy)) for s in np.linspace(0.0, 1.0, n))

    def lifted(self, q, base, height) -> np.ndarray | None:
        """The joints putting the TCP ``height`` higher than at ``q`` (same orientation)."""
        import mujoco

        m, d = self.model, self.data
        self._set_base(*base)
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(m, d)
        sid = m.site(self.site).id
        x = d.site_xpos[sid].copy()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[sid])
        x[2] += height
        return self.ik(x, quat, [q], home=q)


__all__ = ["GlobalPlan", "GlobalPlanner", "PlanningError", "PointPlan", "Segment", "Station"]
