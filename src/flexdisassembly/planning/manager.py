"""The planner manager: an explicit state machine that hands control between the global
planner (moves between grasp points) and the local planner (extraction at a point).

States and transitions (``TRANSITIONS``; ``ok``/``fail`` is the outcome of the state's
action)::

    START --ok--> APPROACH(i)                      i = first point of the global plan
    APPROACH(i) --ok--> GRASP(i)                   transfer + descent done
                --free--> NEXT                     the seal there is already off (peeled
                                                   by the previous extraction)
                --fail--> SKIP(i)                  no reachable / collision-free move
    GRASP(i)    --ok--> EXTRACT(i)                 the gripper holds the seal
                --fail--> RETRY(i)                 seal not where expected
    EXTRACT(i)  --ok--> RELEASE(i)                 the local planner extracted the seal
                --fail--> RELEASE_FAILED(i)        horizon used up, or force limit hit
    RELEASE(i)  --ok--> NEXT
    RELEASE_FAILED(i) --ok--> RETRY(i)
    RETRY(i)    --ok--> APPROACH(i)                attempts left: regrasp
                --fail--> SKIP(i)                  no attempts left
    SKIP(i)     --ok--> NEXT                       reported as not removed
    NEXT        --ok--> APPROACH(i+1)
                --fail--> DONE                     no points left

The manager knows nothing about the simulator: it drives an *executor* (see
:class:`Executor`) and logs every transition as an :class:`Event`, so the state machine is
tested on its own with a scripted executor (``tests/test_planning_manager.py``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any, Protocol


class State(str, Enum):
    START = "start"
    APPROACH = "approach"
    GRASP = "grasp"
    EXTRACT = "extract"
    RELEASE = "release"
    RELEASE_FAILED = "release_failed"
    RETRY = "retry"
    SKIP = "skip"
    NEXT = "next"
    DONE = "done"


#: (state, outcome) -> next state.
TRANSITIONS: dict[tuple[State, str], State] = {
    (State.START, "ok"): State.APPROACH,
    (State.START, "fail"): State.DONE,
    (State.APPROACH, "ok"): State.GRASP,
    (State.APPROACH, "free"): State.NEXT,
    (State.APPROACH, "fail"): State.SKIP,
    (State.GRASP, "ok"): State.EXTRACT,
    (State.GRASP, "fail"): State.RETRY,
    (State.EXTRACT, "ok"): State.RELEASE,
    (State.EXTRACT, "fail"): State.RELEASE_FAILED,
    (State.RELEASE, "ok"): State.NEXT,
    (State.RELEASE_FAILED, "ok"): State.RETRY,
    (State.RETRY, "ok"): State.APPROACH,
    (State.RETRY, "fail"): State.SKIP,
    (State.SKIP, "ok"): State.NEXT,
    (State.NEXT, "ok"): State.APPROACH,
    (State.NEXT, "fail"): State.DONE,
}


@dataclass
class Outcome:
    """Result of one state's action: ``status`` ``ok``/``fail``/``free`` and why."""

    status: str = "ok"
    reason: str = ""
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Event:
    """One line of the event log."""

    time: float
    point: int | None
    state: str
    outcome: str
    next_state: str
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class Executor(Protocol):
    """What the manager drives (the door run implements it on the simulated cell)."""

    def time(self) -> float: ...

    def approach(self, point: int, attempt: int) -> Outcome: ...

    def grasp(self, point: int) -> Outcome: ...

    def extract(self, point: int) -> Outcome: ...

    def release(self, point: int, success: bool) -> Outcome: ...


@dataclass
class PointRecord:
    """What happened at one grasp point (filled by the manager)."""

    index: int
    status: str = "pending"  # extracted | already_free | skipped
    attempts: int = 0
    reason: str = ""
    extractions: list = field(default_factory=list)
    t_start: float = float("nan")
    t_end: float = float("nan")

    @property
    def removed(self) -> bool:
        return self.status in ("extracted", "already_free")

    @property
    def retries(self) -> int:
        return max(0, self.attempts - 1)


class PlannerManager:
    """Runs the state machine over ``order`` (grasp point indices) with ``executor``.

    Args:
        order: the global plan's point order.
        executor: see :class:`Executor`.
        retries: regrasps allowed after a failed attempt at a point (default 1: try twice,
            then skip and report).
        on_point_done: called with the :class:`PointRecord` when a point is finished.
    """

    def __init__(self, order: list[int], executor: Executor, *, retries: int = 1, on_point_done=None):
        self.order = list(order)
        self.executor = executor
        self.retries = int(retries)
        self.on_point_done = on_point_done
        self.events: list[Event] = []
        self.records: dict[int, PointRecord] = {i: PointRecord(i) for i in self.order}
        self.state = State.START

    def _log(self, point, state, outcome: Outcome, nxt) -> None:
        self.events.append(Event(float(self.executor.time()), point, state.value, outcome.status, nxt.value,
                                 outcome.reason))

    def _finish(self, rec: PointRecord, status: str, reason: str = "") -> None:
        rec.status = status
        rec.reason = reason
        rec.t_end = float(self.executor.time())
        if self.on_point_done:
            self.on_point_done(rec)

    def run(self) -> list[PointRecord]:
        """Run to DONE; returns the point records in plan order."""
        k = -1  # position in the order
        point = None
        ex = self.executor
        state = State.START
        while state is not State.DONE:
            rec = self.records.get(point) if point is not None else None
            if state is State.START:
                out = Outcome("ok" if self.order else "fail", "" if self.order else "no grasp points")
                if self.order:
                    k, point = 0, self.order[0]
            elif state is State.APPROACH:
                rec = self.records[point]
                if rec.attempts == 0:
                    rec.t_start = float(ex.time())
                rec.attempts += 1
                out = ex.approach(point, rec.attempts)
            elif state is State.GRASP:
                out = ex.grasp(point)
            elif state is State.EXTRACT:
                out = ex.extract(point)
                rec.extractions.append(out)
            elif state in (State.RELEASE, State.RELEASE_FAILED):
                out = ex.release(point, state is State.RELEASE)
                out = Outcome("ok", out.reason, out.data)
            elif state is State.RETRY:
                out = Outcome("ok" if rec.attempts <= self.retries else "fail",
                              f"attempt {rec.attempts + 1}" if rec.attempts <= self.retries else
                              f"{rec.attempts} attempts failed")
            elif state is State.SKIP:
                actions = (State.APPROACH.value, State.GRASP.value, State.EXTRACT.value)
                last = next((e.reason for e in reversed(self.events)
                             if e.point == point and e.outcome == "fail" and e.state in actions), "")
                self._finish(rec, "skipped", last)
                out = Outcome("ok", last)
            elif state is State.NEXT:
                if rec is not None and rec.status == "pending":
                    prev = self.events[-1] if self.events else None
                    if prev is not None and prev.state == State.APPROACH.value and prev.outcome == "free":
                        self._finish(rec, "already_free", prev.reason)
                    else:
                        self._finish(rec, "extracted")
                k += 1
                if k < len(self.order):
                    point = self.order[k]
                    out = Outcome("ok")
                else:
                    point = None
                    out = Outcome("fail", "all points done")
            else:  # pragma: no cover - every state is handled above
                raise RuntimeError(f"manager: no action for state {state}")
            key = (state, out.status)
            if key not in TRANSITIONS:
                raise RuntimeError(f"manager: no transition from {state.value} on {out.status!r}")
            nxt = TRANSITIONS[key]
            self._log(point if state is not State.NEXT else (self.order[k - 1] if k > 0 else None), state, out, nxt)
            state = nxt
            self.state = state
        return [self.records[i] for i in self.order]


__all__ = ["Event", "Executor", "Outcome", "PlannerManager", "PointRecord", "State", "TRANSITIONS"]
