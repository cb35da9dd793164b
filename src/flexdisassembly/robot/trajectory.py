"""Minimum-jerk interpolation, the one time law of every move of the simulated arm.

``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` goes from 0 to 1 with zero velocity and
acceleration at both ends (Flash and Hogan 1985), so the joint servos are never asked for
a step in velocity or acceleration. Pure and batched: ``tau`` may be a Python float (the
arm's per-tick hot path, no numpy overhead), a numpy array or a JAX array.
"""

from __future__ import annotations

from typing import Any

from flexdisassembly._array import namespace


def min_jerk(tau: Any) -> tuple[Any, Any]:
    """Position ``s`` and rate ``ds/dtau`` of a minimum-jerk move at time fraction ``tau``.

    ``tau`` is clipped to ``[0, 1]``: before the start the move has not begun (0, 0),
    after the end it is done (1, 0). A move of ``dx`` over ``T`` seconds is at
    ``x0 + s dx`` with velocity ``dx * rate / T``. (The powers are written as the door
    cell's planner always computed them, so its runs reproduce bit for bit; numpy may
    evaluate ``t ** 3`` of an array with a vectorised ``pow`` that differs from the
    scalar one in the last bit.)
    """
    xp = namespace(tau)
    t = xp.clip(tau, 0.0, 1.0)
    s = t ** 3 * (10.0 + t * (-15.0 + 6.0 * t))
    rate = 30.0 * t * t * (1.0 - t) ** 2
    return s, rate


__all__ = ["min_jerk"]
