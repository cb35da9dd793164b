"""Offscreen frames of the robot cell, with the task drawn in: the element from G to the
gripper, the preferred extraction direction and the extraction point at ``d_s``.

Needs an OpenGL backend without a display: ``MUJOCO_GL=egl`` (GPU or Mesa's EGL) or
``MUJOCO_GL=osmesa`` (Mesa software rendering, Debian package ``libosmesa6``);
:func:`gl_backend_available` tells whether one works here.
"""

from __future__ import annotations

import os

import numpy as np

#: Element (yellow), preferred direction (green), extraction point (green, translucent).
ELEMENT_RGBA = np.array([0.95, 0.8, 0.1, 1.0], dtype=np.float32)
DIRECTION_RGBA = np.array([0.1, 0.75, 0.25, 1.0], dtype=np.float32)
POINT_RGBA = np.array([0.1, 0.75, 0.25, 0.5], dtype=np.float32)


def _add_connector(scene, kind, width: float, a: np.ndarray, b: np.ndarray, rgba: np.ndarray) -> None:
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.zeros(9), rgba)
    mujoco.mjv_connector(g, kind, width, np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    scene.ngeom += 1


def _add_sphere(scene, radius: float, pos: np.ndarray, rgba: np.ndarray) -> None:
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0, 0]), np.asarray(pos, dtype=np.float64),
                        np.eye(3).ravel(), rgba)
    scene.ngeom += 1


def draw_task(scene, grasp_point, p, extraction_distance: float, tcp) -> None:
    """Add the task to a scene about to be drawn: the preferred direction from G to the
    extraction point at ``extraction_distance``, and the element from G to the TCP."""
    import mujoco

    g = np.asarray(grasp_point, dtype=np.float64)
    end = g + extraction_distance * np.asarray(p, dtype=np.float64)
    _add_connector(scene, mujoco.mjtGeom.mjGEOM_ARROW, 0.008, g, end, DIRECTION_RGBA)
    _add_sphere(scene, 0.02, end, POINT_RGBA)
    tcp = np.asarray(tcp, dtype=np.float64)
    if np.linalg.norm(tcp - g) > 1e-4:
        _add_connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.006, g, tcp, ELEMENT_RGBA)


def render_frame(renderer, data, grasp_point, p, extraction_distance: float, tcp, camera: str = "overview") -> np.ndarray:
    """One RGB frame ``(height, width, 3)`` uint8 of ``data`` seen from ``camera``, the
    task drawn in (:func:`draw_task`)."""
    renderer.update_scene(data, camera=camera)
    draw_task(renderer.scene, grasp_point, p, extraction_distance, tcp)
    return renderer.render()


def gl_backend_available() -> tuple[bool, str]:
    """``(True, backend)`` if MuJoCo can render offscreen here, else ``(False, reason)``.

    Tries a tiny model in the backend of ``MUJOCO_GL`` (default ``egl``). MuJoCo picks
    the backend when it is first imported, so set ``MUJOCO_GL`` before that.
    """
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
        with mujoco.Renderer(model, height=16, width=16) as r:
            r.update_scene(mujoco.MjData(model))
            img = r.render()
        if img.shape != (16, 16, 3):
            return False, f"MUJOCO_GL={backend or '(unset)'}: renderer returned shape {img.shape}"
        return True, backend or "default"
    except Exception as exc:  # any GL failure means: no rendering here
        return False, f"MUJOCO_GL={backend or '(unset)'}: {type(exc).__name__}: {exc}"
