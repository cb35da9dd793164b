"""The seal's path on the door and its grasp points, each with its local frame.

Cell design (why the door lies flat). A fridge door is 0.6 m x 1.5 m; with its tool at a
fixed orientation the iiwa 14 reaches a shell only about 0.4 m thick (docs/robot.md), so
no single base pose covers the seal of a whole door. As in recycling cells, the door lies
flat on a table, inner side (gasket) up, and the robot stands on a mobile base (an AMR or
a linear axis; modelled as a kinematic base that positions but does not comply) which the
global planner parks at a few *stations* around the door. The tool points down at the
seal (along minus the door normal) and pulls away from the door, so the seal trails from
the fingertips instead of running through the gripper; its yaw follows the seal so the
fingers close across it.

Each grasp point has its own local frame, the frame the local planner works in:
``x`` = the door normal (up, away from the door surface), ``y`` = the seal tangent in the
direction the peel advances, ``z = x cross y`` (in the door plane, toward the door's
interior). The element's preferred direction is ``p = (cos phi, sin phi, 0)`` in that
frame, as in docs/task.md: ``phi > 0`` leans the pull forward over the seal still attached,
``phi < 0`` back over the part already peeled. Corners get their own ``k`` and ``phi``
(the seal's mitred corner is stiffer and leans differently); the tangent of a corner is
the bisector of its two edges.

World frame: z up, the door centred on the z axis, its width along x and its length along
y; the seal runs counter-clockwise seen from above, starting at the corner
``(-x, -y)`` where its free end is.

The door's other modules: :mod:`~flexdisassembly.planning.door_config` (the settings),
:mod:`~flexdisassembly.planning.door_files` (shipped configs, YAML files) and
:mod:`~flexdisassembly.planning.scene` (the MJCF scene of the cell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexdisassembly.planning.door_config import DoorConfig, DoorGeometry, Element, SealConfig

NORMAL = np.array([0.0, 0.0, 1.0])


def seal_height(door: DoorGeometry, seal: SealConfig) -> float:
    """z of the seal's centreline: on the door's top face (1 mm clear of it)."""
    return door.table_height + door.thickness + seal.radius + 0.001


def seal_path_corners(door: DoorGeometry) -> np.ndarray:
    """The seal's four corners (x, y), counter-clockwise from the free end's corner."""
    return door.seal_corners()


@dataclass(frozen=True)
class GraspPoint:
    """One grasp point of the seal.

    Attributes:
        index: position in the seal's order (0 at the free end).
        kind: ``"straight"`` or ``"corner"``.
        edge: the door edge it lies on (a corner belongs to the edge it starts).
        position: world position of the seal's centreline there (m).
        frame: 3x3 rotation, columns = the local x (door normal), y (seal tangent),
            z (in-plane, toward the door interior) in world axes.
        element: the configured (effective) element parameters.
        span: length of seal from this point to the next (m).
    """

    index: int
    kind: str
    edge: int
    position: np.ndarray
    frame: np.ndarray
    element: Element
    span: float

    @property
    def normal(self) -> np.ndarray:
        return self.frame[:, 0]

    @property
    def tangent(self) -> np.ndarray:
        return self.frame[:, 1]

    @property
    def inward(self) -> np.ndarray:
        return self.frame[:, 2]

    def preferred_direction(self) -> np.ndarray:
        """The element's preferred direction in world axes."""
        phi = math.radians(self.element.phi_deg)
        return math.cos(phi) * self.normal + math.sin(phi) * self.tangent

    def to_local(self, v: np.ndarray) -> np.ndarray:
        return self.frame.T @ np.asarray(v, dtype=np.float64)

    def to_world(self, v: np.ndarray) -> np.ndarray:
        return self.frame @ np.asarray(v, dtype=np.float64)

    def tool_quat(self) -> np.ndarray:
        """Tool orientation (w, x, y, z) at this point: tool axis down at the seal, fingers
        opening across it (tool x = minus the in-plane normal, tool y = minus the tangent:
        of the two yaws a parallel gripper can take, the one that leaves the iiwa's joint 7
        near mid-range over the extraction envelope, about 45 deg, instead of -135 deg)."""
        import mujoco  # lazy: MuJoCo is the optional `mujoco` extra; configs and points work without it

        R = np.column_stack([-self.inward, -self.tangent, -self.normal])
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        return q


def local_frame(tangent: np.ndarray) -> np.ndarray:
    t = np.array([tangent[0], tangent[1], 0.0])
    t /= np.linalg.norm(t)
    return np.column_stack([NORMAL, t, np.cross(NORMAL, t)])


def grasp_points(config: DoorConfig) -> list[GraspPoint]:
    """The grasp points in the seal's order, from its free end, counter-clockwise."""
    door, seal = config.door, config.seal
    corners = seal_path_corners(door)
    spans = door.edge_spans(seal.spacing)
    z = seal_height(door, seal)
    dirs = [(corners[(j + 1) % 4] - corners[j]) / np.linalg.norm(corners[(j + 1) % 4] - corners[j]) for j in range(4)]
    overrides = {p.index: p for p in seal.points}
    out: list[GraspPoint] = []
    for j in range(4):
        length = float(np.linalg.norm(corners[(j + 1) % 4] - corners[j]))
        for m in range(spans[j]):
            xy = corners[j] + dirs[j] * length * m / spans[j]
            kind = "corner" if m == 0 else "straight"
            tangent = dirs[j] + dirs[j - 1] if kind == "corner" else dirs[j]
            base = seal.corner if kind == "corner" else seal.straight
            o = overrides.get(len(out))
            element = Element(base.k if o is None or o.k is None else float(o.k),
                              base.phi_deg if o is None or o.phi_deg is None else float(o.phi_deg))
            out.append(GraspPoint(index=len(out), kind=kind, edge=j, position=np.array([xy[0], xy[1], z]),
                                  frame=local_frame(tangent), element=element, span=length / spans[j]))
    return out


def seal_vertices(config: DoorConfig) -> tuple[np.ndarray, list[int]]:
    """Vertices of the seal's polyline (world, m) and the vertex index of each grasp point.

    ``segments_per_span`` elements per span; the seal ends 1 cm short of its free end
    (the two ends of the gasket meet there).
    """
    pts = grasp_points(config)
    s = config.seal.segments_per_span
    verts, at = [], []
    for i, p in enumerate(pts):
        nxt = pts[(i + 1) % len(pts)].position
        at.append(len(verts))
        for m in range(s):
            verts.append(p.position + (nxt - p.position) * m / s)
    end = pts[0].position - (pts[0].position - pts[-1].position) / np.linalg.norm(pts[0].position - pts[-1].position) * 0.01
    verts.append(end)
    return np.array(verts), at
