"""The element's wrench on the tool body: the task's pull applied at the TCP.

MuJoCo takes an external force on a body as a wrench at the body's centre of mass
(``xfrc_applied``), so the pull at the TCP (:func:`~flexdisassembly.physics.force.pull_components`,
the shared force model) comes with the moment ``r x f`` of its lever ``r = TCP - CoM``.
Pure and batched like the force model: Python floats take the scalar hot path.
"""

from __future__ import annotations

from typing import Any

from flexdisassembly.physics.force import pull_components


def element_wrench(e: tuple[Any, Any, Any], lever: tuple[Any, Any, Any], p: tuple[Any, Any, Any], k: Any,
                   a: Any) -> tuple[Any, tuple[Any, Any, Any, Any, Any, Any]]:
    """``(F_ee, (fx, fy, fz, mx, my, mz))`` on the tool body.

    Args:
        e: TCP minus the grasp point G, components (m).
        lever: TCP minus the tool body's centre of mass, components (m).
        p: unit preferred extraction direction, components.
        k, a: the element's elastic constant (N/m) and constraint constant (N).
    """
    total, fx, fy, fz = pull_components(e[0], e[1], e[2], p[0], p[1], p[2], k, a)
    rx, ry, rz = lever
    return total, (fx, fy, fz, ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx)


__all__ = ["element_wrench"]
