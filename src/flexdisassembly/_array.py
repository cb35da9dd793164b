"""Pick the array module that matches the inputs: Python scalars, numpy or jax.numpy.

Physics and reward formulas are written once against this small interface so the
single environment (Python floats, its hot path), the vector environment (numpy
arrays) and the JAX environment (traced ``jax.numpy``) evaluate the *same* code.
Nothing here imports JAX unless a JAX array (or tracer) is actually passed in.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy as np


class ScalarMath:
    """The subset of the numpy API the formulas use, on Python floats.

    A batch of one element as plain floats costs a fraction of the per-call overhead
    of one-element numpy arrays, which is what makes the single env fast.
    """

    sqrt = staticmethod(math.sqrt)
    arctan2 = staticmethod(math.atan2)
    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)
    maximum = staticmethod(max)
    minimum = staticmethod(min)
    abs = staticmethod(abs)
    isfinite = staticmethod(math.isfinite)

    @staticmethod
    def where(cond: bool, a: float, b: float) -> float:
        return a if cond else b

    @staticmethod
    def clip(x: float, lo: float, hi: float) -> float:
        return lo if x < lo else hi if x > hi else x

    @staticmethod
    def asarray(x: float) -> float:
        return x


SCALAR = ScalarMath()


def _is_jax(x: Any) -> bool:
    module = type(x).__module__
    return module.startswith("jax") or module.startswith("jaxlib")


def namespace(*arrays: Any) -> ModuleType | ScalarMath:
    """``jax.numpy`` if any argument is a JAX array or tracer; :data:`SCALAR` if every
    argument is a Python number; else ``numpy``."""
    scalar = True
    for a in arrays:
        if _is_jax(a):
            import jax.numpy as jnp

            return jnp
        if type(a) not in (int, float, bool):
            scalar = False
    return SCALAR if scalar else np
