"""The paper's interaction-force model (section 4.1.1), as pure batched functions.

Every function takes arrays whose last axis is Cartesian (``(..., 3)``) and works the
same on numpy and ``jax.numpy`` inputs (the namespace is picked from the inputs), so
the numpy environments, the JAX environment and the MuJoCo robot all call this code.

Model (docs/task.md, "Force model"):

* ``e`` is the end-effector position relative to the grasp point G, ``d = |e|``.
* ``p`` is the unit preferred extraction direction, ``theta`` the unsigned angle
  between ``e`` and ``p`` in [0, 180] degrees.
* elastic force ``F_elastic = k d``;
* gripper reaction ``F_gripper = a + k d`` when ``theta > 90`` deg (pulling into the
  constrained zone), else ``sin(theta) k d``;
* sensed force ``F_ee = F_elastic + F_gripper`` and ``F_ee = 0`` at ``d = 0``.

``sin(theta) d`` is computed as ``|e x p|`` and ``cos(theta) d`` as ``e . p`` so the
formulas stay accurate in float32 near the ideal line (no ``arccos``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from flexdisassembly._array import namespace

#: Default constraint constant ``a`` (N). The paper gives no value; this project fixes 5 N (docs/task.md).
DEFAULT_CONSTRAINT_FORCE = 5.0


class ForceState(NamedTuple):
    """Geometry and forces at a batch of end-effector positions (all shape ``(...)``)."""

    distance: Any
    """``d = |e|`` (m)."""
    along: Any
    """``e . p = d cos(theta)`` (m); negative in the constrained zone."""
    across: Any
    """``|e x p| = d sin(theta)`` (m)."""
    theta: Any
    """Unsigned angle between ``e`` and ``p`` (rad), 0 at ``d = 0``."""
    elastic: Any
    """``F_elastic = k d`` (N)."""
    gripper: Any
    """Gripper reaction (N)."""
    total: Any
    """``F_ee = F_elastic + F_gripper`` (N), 0 at ``d = 0``."""


def preferred_direction(phi_rad: Any, elevation_rad: Any = 0.0) -> Any:
    """Unit extraction direction ``p`` for an azimuth ``phi`` (and optional elevation).

    ``phi = 0`` is the door normal (+x); ``phi`` turns in the horizontal plane. The
    paper only uses horizontal directions (``elevation = 0``).
    """
    xp = namespace(phi_rad, elevation_rad)
    phi = xp.asarray(phi_rad)
    el = xp.asarray(elevation_rad)
    cos_el = xp.cos(el)
    return xp.stack(
        xp.broadcast_arrays(cos_el * xp.cos(phi), cos_el * xp.sin(phi), xp.sin(el) + 0.0 * phi),
        axis=-1,
    )


def force_components(ex: Any, ey: Any, ez: Any, px: Any, py: Any, pz: Any, k: Any, a: Any) -> ForceState:
    """The force model on separate Cartesian components (the one implementation).

    Accepts Python floats, numpy arrays or JAX arrays of a common broadcast shape;
    :func:`force_state` is the ``(..., 3)`` array front end.
    """
    xp = namespace(ex, ey, ez, px, py, pz, k, a)
    d = xp.sqrt(ex * ex + ey * ey + ez * ez)
    along = ex * px + ey * py + ez * pz
    cx = ey * pz - ez * py
    cy = ez * px - ex * pz
    cz = ex * py - ey * px
    across = xp.sqrt(cx * cx + cy * cy + cz * cz)
    theta = xp.arctan2(across, along)
    elastic = k * d
    moved = d > 0.0
    gripper = xp.where(moved, xp.where(along < 0.0, a + elastic, k * across), 0.0 * elastic)
    total = elastic + gripper
    return ForceState(d, along, across, theta, elastic, gripper, total)


def force_state(e: Any, p: Any, k: Any, a: Any = DEFAULT_CONSTRAINT_FORCE) -> ForceState:
    """Evaluate the force model at positions ``e`` for elements ``(p, k, a)``.

    Args:
        e: end-effector positions relative to G, shape ``(..., 3)`` (m).
        p: unit preferred directions, broadcastable to ``e`` (``(..., 3)``).
        k: elastic constants (N/m), broadcastable to ``e[..., 0]``.
        a: constraint constant (N), broadcastable likewise.
    """
    return force_components(e[..., 0], e[..., 1], e[..., 2], p[..., 0], p[..., 1], p[..., 2], k, a)


def interaction_force(e: Any, p: Any, k: Any, a: Any = DEFAULT_CONSTRAINT_FORCE) -> Any:
    """Force magnitude ``F_ee`` (N) at positions ``e``; see :func:`force_state`."""
    return force_state(e, p, k, a).total


def pull_components(ex: Any, ey: Any, ez: Any, px: Any, py: Any, pz: Any, k: Any, a: Any) -> tuple[Any, Any, Any, Any]:
    """``(F_ee, fx, fy, fz)``: the force the element exerts on the gripper, ``F_ee``
    pulling back toward G, on separate components (zero at ``d = 0``).

    The component front end of :func:`force_on_gripper`; on Python floats it takes
    the scalar path, which is what the simulated arm calls every controller tick.
    """
    st = force_components(ex, ey, ez, px, py, pz, k, a)
    xp = namespace(st.distance)
    moved = st.distance > 0.0
    scale = -st.total / xp.where(moved, st.distance, 1.0)
    return st.total, xp.where(moved, scale * ex, 0.0), xp.where(moved, scale * ey, 0.0), xp.where(moved, scale * ez, 0.0)


def force_on_gripper(e: Any, p: Any, k: Any, a: Any = DEFAULT_CONSTRAINT_FORCE) -> Any:
    """Force vector (N) the element exerts on the gripper: ``F_ee`` pulling back to G.

    Shape ``(..., 3)``; zero at ``d = 0``. Used by simulators that apply the model as
    an external force (the MuJoCo robot, through :func:`pull_components`).
    """
    xp = namespace(e, p, k, a)
    _, fx, fy, fz = pull_components(e[..., 0], e[..., 1], e[..., 2], p[..., 0], p[..., 1], p[..., 2], k, a)
    return xp.stack(xp.broadcast_arrays(fx, fy, fz), axis=-1)


def sensed_force(true_force: Any, noise_std: float, standard_normal: Any) -> Any:
    """Force-sensor reading: ``max(F_ee + sigma * n, 0)`` for pre-drawn normals ``n``.

    The reading is a vector norm, so it is clipped at zero. Noise is drawn by the
    caller (the environments draw it from their seeded generators) to keep this pure.
    """
    xp = namespace(true_force, standard_normal)
    return xp.maximum(true_force + noise_std * standard_normal, 0.0)


def ideal_path_force(distance: Any, k: Any) -> Any:
    """``F_ee`` along the preferred direction: ``k d`` (the lowest-force path)."""
    return k * distance


def off_axis_force(distance: Any, k: Any, theta_rad: Any, a: Any = DEFAULT_CONSTRAINT_FORCE) -> Any:
    """``F_ee`` on a straight path at a fixed angle ``theta`` from ``p`` (closed form)."""
    xp = namespace(distance, k, theta_rad)
    theta = xp.asarray(theta_rad)
    front = k * distance * (1.0 + xp.sin(theta))
    back = a + 2.0 * k * distance
    return xp.where(distance > 0.0, xp.where(theta > np.pi / 2, back, front), 0.0 * distance)
