"""The controller's sensor watchdog: is the latest F/T and pose data fit to act on?"""

from __future__ import annotations

import math


class SensorWatchdog:
    """Tracks the arrival time of the last valid wrench and pose and refuses NaN/inf.

    ``check(now)`` returns ``None`` when both are fresher than ``timeout_s``, else the
    reason to hold position (a sentence for the status topic and the log).
    """

    def __init__(self, timeout_s: float):
        if not timeout_s > 0:
            raise ValueError(f"watchdog_timeout: must be > 0 s, got {timeout_s!r}")
        self.timeout_s = float(timeout_s)
        self.last = {"wrench": None, "pose": None}
        self.refused = {"wrench": 0, "pose": 0}
        self.faults: dict[str, str | None] = {"wrench": None, "pose": None}

    @property
    def fault(self) -> str | None:
        return self.faults["wrench"] or self.faults["pose"]

    def receive(self, kind: str, values: tuple[float, ...], now: float) -> bool:
        """Record a message; False (and a fault) if it carries NaN or inf."""
        if not all(math.isfinite(v) for v in values):
            self.refused[kind] += 1
            self.faults[kind] = f"refused a {kind} message with non-finite values {values}"
            return False
        self.last[kind] = now
        self.faults[kind] = None
        return True

    def check(self, now: float) -> str | None:
        if self.fault is not None:
            return self.fault
        for kind, t in self.last.items():
            if t is None:
                return f"no {kind} message yet"
            if now - t > self.timeout_s:
                return f"no {kind} message for {now - t:.3f} s (watchdog {self.timeout_s:g} s)"
        return None
