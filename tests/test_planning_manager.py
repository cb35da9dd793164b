"""The planner manager's state machine, on a scripted executor (no simulator)."""

from __future__ import annotations

import pytest

from flexdisassembly.planning.manager import TRANSITIONS, Outcome, PlannerManager, State


class Scripted:
    """An executor that answers from scripts: ``{point: [outcome, ...]}`` per action;
    missing entries answer ``ok``. Records the calls."""

    def __init__(self, approach=None, grasp=None, extract=None):
        self.scripts = {"approach": approach or {}, "grasp": grasp or {}, "extract": extract or {}}
        self.calls: list[tuple[str, int]] = []
        self.t = 0.0

    def time(self) -> float:
        return self.t

    def _answer(self, action: str, point: int) -> Outcome:
        self.calls.append((action, point))
        self.t += 1.0
        queue = self.scripts[action].get(point, [])
        if queue:
            status, reason = queue.pop(0)
            return Outcome(status, reason)
        return Outcome("ok")

    def approach(self, point, attempt):
        return self._answer("approach", point)

    def grasp(self, point):
        return self._answer("grasp", point)

    def extract(self, point):
        return self._answer("extract", point)

    def release(self, point, success):
        self.calls.append(("release" if success else "release_failed", point))
        self.t += 1.0
        return Outcome("ok")


def states(manager, point):
    return [e.state for e in manager.events if e.point == point]


def test_every_point_goes_approach_grasp_extract_release_next():
    ex = Scripted()
    m = PlannerManager([0, 1, 2], ex)
    records = m.run()
    assert [r.status for r in records] == ["extracted"] * 3
    assert all(r.attempts == 1 and r.retries == 0 for r in records)
    assert m.state is State.DONE
    for p in (0, 1, 2):
        assert states(m, p)[-5:] == ["approach", "grasp", "extract", "release", "next"]
    assert ex.calls[:4] == [("approach", 0), ("grasp", 0), ("extract", 0), ("release", 0)]
    assert m.events[0].state == "start" and m.events[-1].next_state == "done"


def test_every_logged_transition_is_in_the_table():
    ex = Scripted(extract={1: [("fail", "force limit: 450 N > 400 N")] * 2}, grasp={2: [("fail", "seal 40 mm away")]},
                  approach={3: [("free", "already released")], 4: [("fail", "no collision-free transfer")]})
    m = PlannerManager([0, 1, 2, 3, 4, 5], ex)
    m.run()
    for e in m.events:
        assert TRANSITIONS[(State(e.state), e.outcome)].value == e.next_state
    # consecutive events chain
    for a, b in zip(m.events, m.events[1:]):
        assert a.next_state == b.state


def test_failed_extraction_is_regrasped_once_then_succeeds():
    ex = Scripted(extract={0: [("fail", "not extracted in 50 steps")]})
    m = PlannerManager([0, 1], ex, retries=1)
    r0, r1 = m.run()
    assert r0.status == "extracted" and r0.attempts == 2 and r0.retries == 1
    assert states(m, 0) == ["start", "approach", "grasp", "extract", "release_failed", "retry", "approach", "grasp",
                            "extract", "release", "next"]
    assert ("release_failed", 0) in ex.calls and ("release", 0) in ex.calls
    assert r1.status == "extracted" and r1.attempts == 1


def test_force_limit_twice_skips_the_point_and_reports_why():
    reason = "force limit: 512 N > 400 N at d = 0.120 m"
    ex = Scripted(extract={0: [("fail", reason), ("fail", reason)]})
    m = PlannerManager([0, 1], ex, retries=1)
    r0, r1 = m.run()
    assert r0.status == "skipped" and not r0.removed
    assert r0.attempts == 2
    assert r0.reason == reason
    assert states(m, 0)[-4:] == ["release_failed", "retry", "skip", "next"]
    assert r1.status == "extracted"  # the manager moves on
    assert [c for c in ex.calls if c[0] == "extract"] == [("extract", 0), ("extract", 0), ("extract", 1)]


def test_no_retries_skips_after_the_first_failure():
    ex = Scripted(extract={0: [("fail", "not extracted")]})
    r0, = PlannerManager([0], ex, retries=0).run()
    assert r0.status == "skipped" and r0.attempts == 1


def test_failed_grasp_is_retried_without_extracting():
    ex = Scripted(grasp={0: [("fail", "seal 40 mm from the gripper")]})
    m = PlannerManager([0], ex)
    r0, = m.run()
    assert r0.status == "extracted" and r0.attempts == 2
    assert states(m, 0)[1:6] == ["approach", "grasp", "retry", "approach", "grasp"]
    assert ex.calls.count(("extract", 0)) == 1


def test_point_already_free_is_not_extracted():
    ex = Scripted(approach={1: [("free", "its attachment had already let go")]})
    m = PlannerManager([0, 1, 2], ex)
    r = m.run()
    assert [x.status for x in r] == ["extracted", "already_free", "extracted"]
    assert r[1].removed and r[1].reason == "its attachment had already let go"
    assert ("grasp", 1) not in ex.calls and ("extract", 1) not in ex.calls


def test_unreachable_point_is_skipped_without_a_regrasp():
    ex = Scripted(approach={0: [("fail", "grasp point 0: no collision-free transfer found")]})
    m = PlannerManager([0, 1], ex)
    r0, r1 = m.run()
    assert r0.status == "skipped" and r0.attempts == 1 and "collision-free" in r0.reason
    assert r1.status == "extracted"


def test_on_point_done_sees_each_point_once_in_order():
    seen = []
    ex = Scripted(extract={1: [("fail", "x"), ("fail", "y")]})
    PlannerManager([2, 0, 1], ex, on_point_done=lambda rec: seen.append((rec.index, rec.status))).run()
    assert seen == [(2, "extracted"), (0, "extracted"), (1, "skipped")]


def test_empty_order_finishes_at_once():
    m = PlannerManager([], Scripted())
    assert m.run() == []
    assert m.state is State.DONE


@pytest.mark.parametrize("bad", ["maybe", ""])
def test_unknown_outcome_is_an_error(bad):
    ex = Scripted(extract={0: [(bad, "?")]})
    with pytest.raises(RuntimeError, match="no transition from extract"):
        PlannerManager([0], ex).run()
