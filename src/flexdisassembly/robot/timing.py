"""The simulated arm's clock: physics step, controller tick, control step, move time.

One :class:`RobotTiming` is shared by every user of :class:`~flexdisassembly.robot.runtime.SimulatedArm`
(the extraction env's ``RobotConfig`` builds one from its fields, the door cell uses the
default on its 2 ms scene), so the extraction task and the door run on the same clock:
a physics step of 2 ms, a controller tick of 10 physics steps (20 ms), a control step
of 0.2 s whose minimum-jerk move takes 0.15 s and leaves 0.05 s to settle.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Physics step (s), the servos' rate.
DEFAULT_PHYSICS_DT = 0.002


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class RobotTiming:
    """When the arm's loops run (every field in seconds except ``ik_every``).

    Args:
        control_dt: one control step (one RL step, one local-planner step): the arm
            moves to the new target and settles. A multiple of ``tick``.
        move_time: the step's target is reached along a minimum-jerk path in this time;
            the rest of ``control_dt`` is for settling. In ``(0, control_dt]``.
        physics_dt: MuJoCo time step; the joint servos act at this rate. In ``(0, 0.005]``.
        ik_every: physics steps per controller tick (the differential IK, the integral
            action and the element's force are refreshed every tick). An integer >= 1.
        settle_time: after taring the F/T sensor at the start of an extraction, the arm
            holds the start pose this long under the element's pull. In ``[0, 5]``.
    """

    control_dt: float = 0.2
    move_time: float = 0.15
    physics_dt: float = DEFAULT_PHYSICS_DT
    ik_every: int = 10
    settle_time: float = 0.1

    def __post_init__(self) -> None:
        if not (_is_number(self.physics_dt) and 0 < self.physics_dt <= 0.005):
            raise ValueError(f"physics_dt: must be in (0, 0.005] s, got {self.physics_dt!r}")
        if isinstance(self.ik_every, bool) or not isinstance(self.ik_every, int) or self.ik_every < 1:
            raise ValueError(f"ik_every: must be an integer >= 1 (physics steps), got {self.ik_every!r}")
        tick = self.physics_dt * self.ik_every
        if not (_is_number(self.control_dt) and self.control_dt >= tick):
            raise ValueError(f"control_dt: must be >= physics_dt * ik_every = {tick:g} s, got {self.control_dt!r}")
        ticks = self.control_dt / tick
        if abs(ticks - round(ticks)) > 1e-6:
            raise ValueError(f"control_dt: must be a multiple of physics_dt * ik_every = {tick:g} s, got {self.control_dt!r}")
        if not (_is_number(self.move_time) and 0 < self.move_time <= self.control_dt):
            raise ValueError(f"move_time: must be in (0, control_dt={self.control_dt:g}] s, got {self.move_time!r}")
        if not (_is_number(self.settle_time) and 0 <= self.settle_time <= 5):
            raise ValueError(f"settle_time: must be in [0, 5] s, got {self.settle_time!r}")

    @property
    def tick(self) -> float:
        """Controller period (s): ``physics_dt * ik_every``."""
        return self.physics_dt * self.ik_every

    @property
    def ticks_per_step(self) -> int:
        """Controller ticks in one control step."""
        return int(round(self.control_dt / self.tick))

    def ticks(self, duration: float) -> int:
        """Whole controller ticks in ``duration`` seconds (rounded)."""
        return int(round(duration / self.tick))


__all__ = ["DEFAULT_PHYSICS_DT", "RobotTiming"]
