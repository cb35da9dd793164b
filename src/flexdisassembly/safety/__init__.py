"""Safety: a force shield around any policy (:class:`ForceShield`).

The shield sees only what a real cell sees, the sensed force and its own commanded
moves, and bounds the force the next move can cause (:mod:`flexdisassembly.safety.bound`).
"""

from flexdisassembly.safety.bound import force_bound
from flexdisassembly.safety.shield import ForceShield, shielded

__all__ = ["ForceShield", "force_bound", "shielded"]
