"""Safety: a force shield around any policy (:class:`ForceShield`).

The shield sees only what a real cell sees, the sensed force and its own commanded
moves, and bounds the force the next move can cause (:mod:`flexdisassembly.safety.bound`),
with a margin for what it cannot see (:mod:`flexdisassembly.safety.margin`).
"""

from flexdisassembly.safety.bound import force_bound
from flexdisassembly.safety.margin import ShieldMargin, for_simulator
from flexdisassembly.safety.shield import ForceShield, shielded

__all__ = ["ForceShield", "ShieldMargin", "for_simulator", "force_bound", "shielded"]
