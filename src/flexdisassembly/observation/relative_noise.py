"""Relative force-sensor noise: the one formula and the one range.

A force/torque sensor's error grows with the load, so the reading is ``F (1 + s n)``,
``n ~ N(0, 1)``, clipped at 0 (the env's own ``force_noise_std`` is absolute, in N).
Training (the JAX backend's ``force_noise_rel``, in ``jax.numpy``) and evaluation
(:class:`flexdisassembly.evaluation.noise.RelativeForceNoise`, in numpy) both call
:func:`sensed_force`, and both check their level with :func:`noise_range`.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def noise_range(value: Any, field: str = "force_noise_rel") -> tuple[float, float]:
    """A relative noise level as ``(lo, hi)``: a number ``s`` in [0, 1] is ``(s, s)``; ``[lo, hi]``
    with ``0 <= lo <= hi <= 1`` draws each episode's level uniformly in it."""
    def number(x: Any) -> bool:
        return not isinstance(x, bool) and isinstance(x, (int, float)) and 0 <= x <= 1
    if number(value):
        return float(value), float(value)
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(number(x) for x in value) and value[0] <= value[1]:
        return float(value[0]), float(value[1])
    raise ValueError(f"{field}: must be a number in [0, 1] or a range [lo, hi] with 0 <= lo <= hi <= 1, "
                     f"got {value!r}")


def sensed_force(force: Any, level: Any, normal: Any, xp: Any = np) -> Any:
    """The reading ``max(F (1 + level * normal), 0)`` (``xp``: numpy or jax.numpy)."""
    return xp.maximum(force * (1.0 + level * normal), 0.0)
