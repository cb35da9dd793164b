"""One whole door, start to finish: global plan, then the planner manager drives the
simulated cell point by point with a local planner; the results.

:func:`disassemble` is what ``flexdis disassemble`` runs. Per grasp point it reports
whether the seal there came off (``extracted``: by the local planner; ``already_free``:
its attachment had let go before the robot got there, pulled loose by the previous
extraction; ``skipped``: failed after the regrasp, or unreachable), the peak and mean
force, the time and the retries; for the door the fraction of seal removed, the total
time and the peak force.

Force figures are what the robot measured: the norm of the tared F/T force. *Peak* is the
largest value over the controller ticks (20 ms) while the gripper held the seal, over all
attempts; *mean* is the mean over the control steps (0.2 s) of the readings the local
planner saw, all attempts together (the paper's mean force up to extraction, since an
attempt ends at extraction).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np

from flexdisassembly.planning.cell import CONTROL_DT, DoorCell
from flexdisassembly.planning.door_config import SEAL_MODELS, DoorConfig
from flexdisassembly.planning.door_files import load_door
from flexdisassembly.planning.global_planner import GlobalPlanner, PlanningError
from flexdisassembly.planning.local_planner import LocalPlanner, make_local_planner
from flexdisassembly.planning.manager import Outcome, PlannerManager, PointRecord
from flexdisassembly.task import TaskConfig
from flexdisassembly.task import success as spec_success


@dataclass
class PointResult:
    index: int
    kind: str
    k: float
    phi_deg: float
    station: int
    status: str
    success: bool
    attempts: int
    retries: int
    peak_force: float
    mean_force: float
    extraction_steps: int
    extraction_time_s: float
    time_s: float
    final_distance: float
    reason: str
    robot: str = "feasible"  # or "infeasible (torque J6)": the arm cannot hold this element (not a planner failure)


@dataclass
class DoorResult:
    door: str
    seal: str
    local_planner: str
    points: list[PointResult]
    fraction_removed: float
    points_removed: int
    attachments_total: int | None
    attachments_left: int | None
    total_time_s: float
    peak_force: float
    mean_force: float
    stations: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    points_infeasible: int = 0  # grasp points the arm cannot hold out to d_s (PointResult.robot)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "DoorResult":
        """Back from :meth:`to_dict` (extra keys, e.g. ``config``, are ignored)."""
        names = {f for f in cls.__dataclass_fields__}
        kwargs = {k: v for k, v in data.items() if k in names}
        point_names = set(PointResult.__dataclass_fields__)
        kwargs["points"] = [PointResult(**{k: v for k, v in p.items() if k in point_names}) for p in data["points"]]
        return cls(**kwargs)


class CellExecutor:
    """The manager's executor on a :class:`DoorCell` (see :class:`~flexdisassembly.planning.manager.Executor`)."""

    def __init__(self, cell: DoorCell, planner: GlobalPlanner, plan, local: LocalPlanner):
        self.cell = cell
        self.planner = planner
        self.plan = plan
        self.local = local
        self.config = cell.config

    def time(self) -> float:
        return self.cell.time

    def approach(self, point: int, attempt: int) -> Outcome:
        cell, pp = self.cell, self.plan.points[point]
        if cell.is_detached(point):
            return Outcome("free", "its attachment had already let go")
        station = self.plan.stations[pp.station]
        try:
            segs = self.planner.transfer(cell.joint_positions(), cell.base_pose(), station, pp)
        except PlanningError as exc:
            return Outcome("fail", str(exc))
        for s in segs:
            if s.kind == "joints":
                cell.move_joints(s.target, s.duration)
            elif s.kind == "base":
                cell.move_base(s.target, self.config.cell.base_speed)
        cell.set_orientation(pp.tool_quat)
        # descend onto the seal where it is now (within the grasp tolerance of the plan)
        seen = cell.seal_position(pp.point)
        target = seen if np.linalg.norm(seen - pp.point.position) <= self.config.cell.grasp_tolerance else pp.point.position
        dist = float(np.linalg.norm(target - cell.tcp()))
        cell.move_linear(target, 1.875 * dist / self.config.cell.cartesian_speed + 0.1)
        return Outcome("ok")

    def grasp(self, point: int) -> Outcome:
        ok, reason = self.cell.grasp(self.cell.points[point])
        return Outcome("ok" if ok else "fail", reason)

    def extract(self, point: int) -> Outcome:
        cell, local = self.cell, self.local
        pt = cell.points[point]
        limit = self.config.process.force_limit
        cell.tick_log.peak_force = 0.0
        local.reset()
        forces, steps, status, reason = [], 0, "fail", ""
        obs, info = cell.observe()
        for steps in range(1, self.config.process.horizon + 1):
            cell.local_step(local.act(obs, info), limit)  # the limit is checked at every tick
            obs, info = cell.observe()
            forces.append(float(obs[3]))
            if cell.tick_log.peak_force > limit:
                reason = f"force limit: {cell.tick_log.peak_force:.0f} N > {limit:.0f} N at d = {obs[4]:.3f} m"
                break
            if cell.seal is not None:
                if not cell.seal.attached[point]:
                    status, reason = "ok", f"attachment let go at d = {obs[4]:.3f} m"
                    break
            elif spec_success(info["distance"], info["along"], cell.task):
                status, reason = "ok", f"extracted at d = {obs[4]:.3f} m"
                break
        else:
            reason = f"not extracted in {self.config.process.horizon} steps (d = {obs[4]:.3f} m)"
        return Outcome(status, reason, {"steps": steps, "forces": forces, "peak": cell.tick_log.peak_force,
                                         "final_distance": float(obs[4]), "k": pt.element.k})

    def release(self, point: int, success: bool) -> Outcome:
        cell = self.cell
        cell.release()
        if success:
            cell.mark_removed(point)
        up = cell.tcp() + self.config.cell.retreat_height * cell.points[point].normal
        cell.move_linear(up, 1.875 * self.config.cell.retreat_height / self.config.cell.cartesian_speed + 0.1)
        return Outcome("ok")


def disassemble(config: DoorConfig | str | None, local_planner: str | LocalPlanner, seal: str = "analytic", *,
                render: dict | None = None, on_point_done: Callable[[PointRecord], None] | None = None,
                on_plan: Callable[[Any], None] | None = None) -> tuple[DoorResult, DoorCell]:
    """Remove the seal of a door; returns the results and the cell (frames in
    ``cell.frames`` if ``render`` was given, see :class:`DoorCell`)."""
    config = load_door(config)
    if seal not in SEAL_MODELS:
        raise ValueError(f"--seal: unknown seal model {seal!r}; allowed: {', '.join(SEAL_MODELS)}")
    local = local_planner if isinstance(local_planner, LocalPlanner) else make_local_planner(
        local_planner, TaskConfig(horizon=config.process.horizon))
    planner = GlobalPlanner(config)
    plan = planner.plan()
    if on_plan:
        on_plan(plan)
    cell = DoorCell(config, seal, render=render)
    first = plan.points[plan.order[0]]
    st = plan.stations[first.station]
    q0 = planner.lifted(first.q_approach, (st.position, st.yaw), 0.15)
    cell.reset(first.q_approach if q0 is None else q0, st.position, st.yaw, first.tool_quat)
    cell.hold(0.2)
    t0 = cell.time
    executor = CellExecutor(cell, planner, plan, local)
    manager = PlannerManager(plan.order, executor, retries=config.process.retries, on_point_done=on_point_done)
    records = manager.run()
    total = cell.time - t0
    points = []
    robot = {i: planner.robot_feasibility(pp, (plan.stations[pp.station].position, plan.stations[pp.station].yaw))
             for i, pp in plan.points.items()}
    for rec in records:
        p = cell.points[rec.index]
        ex = [o for o in rec.extractions]
        forces = [f for o in ex for f in o.data.get("forces", [])]
        steps = sum(o.data.get("steps", 0) for o in ex)
        points.append(PointResult(
            index=rec.index, kind=p.kind, k=p.element.k, phi_deg=p.element.phi_deg,
            station=plan.points[rec.index].station, status=rec.status, success=rec.removed,
            attempts=rec.attempts, retries=rec.retries,
            peak_force=max([o.data.get("peak", 0.0) for o in ex], default=0.0),
            mean_force=float(np.mean(forces)) if forces else 0.0,
            extraction_steps=steps, extraction_time_s=steps * CONTROL_DT,
            time_s=float(rec.t_end - rec.t_start) if math.isfinite(rec.t_start) else 0.0,
            final_distance=ex[-1].data.get("final_distance", float("nan")) if ex else float("nan"),
            reason=rec.reason, robot=robot[rec.index]))
    n = len(points)
    if cell.seal is not None:
        left = cell.seal.attached_count
        fraction = 1.0 - left / n
        att_total = n
    else:
        left, att_total = None, None
        fraction = sum(p.success for p in points) / n
    all_forces = [f for rec in records for o in rec.extractions for f in o.data.get("forces", [])]
    result = DoorResult(
        door=config.name, seal=seal, local_planner=local.name, points=points, fraction_removed=float(fraction),
        points_removed=int(sum(p.success for p in points)), attachments_total=att_total, attachments_left=left,
        total_time_s=float(total), peak_force=max((p.peak_force for p in points), default=0.0),
        mean_force=float(np.mean(all_forces)) if all_forces else 0.0,
        stations=[{"index": s.index, "position": s.position.round(4).tolist(), "yaw_deg": round(math.degrees(s.yaw), 2),
                   "points": s.points} for s in plan.stations],
        events=[e.to_dict() for e in manager.events], points_infeasible=sum(p.robot != "feasible" for p in points))
    return result, cell


__all__ = ["CellExecutor", "DoorResult", "PointResult", "disassemble"]
