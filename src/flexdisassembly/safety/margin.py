"""The shield's margin: headroom for what its force bound cannot see.

:func:`~flexdisassembly.safety.bound.force_bound` is exact for the analytic force model
with a perfect sensor and a tool that goes exactly where it is told. A cell has none of
these; :class:`ShieldMargin` turns each gap into a term the shield plans with
(docs/deployment.md, "The shield's margin"):

* **sensor noise** (``noise_std`` sigma, N): a reading ``F~`` stands for a true force of
  at most ``F~ + z sigma``, ``z = 4`` (a reading falls that far below the force once in
  30,000; at ``z = 3``, once in 740, and 2 N noise took the shield 0.8 N over its limit in
  1,500 episodes); the shield uses that upper reading in the bound and in its stiffness
  estimate (``k_hat = min F_up / d``, which a low noisy reading would otherwise push below ``k``);
* **sensor dynamics** (``sensor_rel``): a moving tool's inertia makes the F/T sensor read
  a few per cent off the element's force; the upper reading is scaled by ``1 + sensor_rel``;
* **tracking error** (``tracking``, m): the arm may stand that far from its commanded
  point, where the force can be up to ``2 k_hat tracking`` higher (the model's force
  grows at most ``2 k`` per metre);
* **float32 observations**: 0.5 % of the limit (``base``), as before.

:data:`ANALYTIC` and :data:`ROBOT` are the margins of the two simulators (the robot's
terms measured, docs/robot.md "Tracking and sensing during episodes"); :func:`for_simulator`
picks one and adds the task's ``force_noise_std``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class ShieldMargin:
    """What the shield cannot see, in the terms it plans with.

    Args:
        base: headroom as a fraction of the limit (float32 observations), in [0, 0.5].
        noise_std: the force sensor's noise sigma (N), in [0, 1e4].
        noise_z: readings are trusted to ``noise_z`` sigma (4), in [0, 10].
        sensor_rel: the sensed force's relative error while moving, in [0, 0.5].
        tracking: how far (m) the tool may stand from its commanded point, in [0, 0.05].
    """

    base: float = 0.005
    noise_std: float = 0.0
    noise_z: float = 4.0
    sensor_rel: float = 0.0
    tracking: float = 0.0

    def __post_init__(self) -> None:
        for name, hi in (("base", 0.5), ("sensor_rel", 0.5), ("noise_std", 1e4), ("noise_z", 10.0), ("tracking", 0.05)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= hi:  # NaN fails too
                raise ValueError(f"shield margin {name}: must be a number in [0, {hi:g}], got {v!r}")

    def force_up(self, sensed: np.ndarray) -> np.ndarray:
        """The largest true force a reading ``sensed`` (N) may stand for."""
        return np.asarray(sensed, dtype=np.float64) * (1.0 + self.sensor_rel) + self.noise_z * self.noise_std

    def headroom(self, limit: float, k_hat: np.ndarray) -> np.ndarray:
        """Planned distance (N) under ``limit`` for stiffness estimates ``k_hat`` (N/m)."""
        return self.base * limit + 2.0 * np.asarray(k_hat, dtype=np.float64) * self.tracking

    def with_noise(self, noise_std: float) -> "ShieldMargin":
        return dataclasses.replace(self, noise_std=float(noise_std))


#: The analytic task: the tool is where it is told, the sensor exact unless noisy.
ANALYTIC = ShieldMargin()
#: The simulated iiwa 14: the F/T sensor reads up to 5.4 % off the model force while
#: moving (p95 over ideal, deg45, force_feedback steps) and the TCP ends a step up to
#: 2.1 mm from its target (max of the same; docs/robot.md); rounded up to 6 % and 2.5 mm.
ROBOT = ShieldMargin(sensor_rel=0.06, tracking=0.0025)

SIMULATORS = {"analytic": ANALYTIC, "mujoco": ROBOT}


def for_simulator(sim: str, config: Any = None) -> ShieldMargin:
    """The margin for ``sim`` (``analytic``, ``mujoco``), with the task's sensor noise."""
    if sim not in SIMULATORS:
        raise ValueError(f"shield margin: unknown simulator {sim!r}; allowed: {', '.join(SIMULATORS)}")
    noise = float(getattr(config, "force_noise_std", 0.0) or 0.0)
    return SIMULATORS[sim].with_noise(noise)
