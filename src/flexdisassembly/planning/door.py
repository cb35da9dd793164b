"""The refrigerator door: its configuration, its grasp points and the MJCF scene built from it.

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
frame, as in SPEC.md: ``phi > 0`` leans the pull forward over the seal still attached,
``phi < 0`` back over the part already peeled. Corners get their own ``k`` and ``phi``
(the seal's mitred corner is stiffer and leans differently); the tangent of a corner is
the bisector of its two edges.

World frame: z up, the door centred on the z axis, its width along x and its length along
y; the seal runs counter-clockwise seen from above, starting at the corner
``(-x, -y)`` where its free end is.

The door is split by concept; this module gathers their public names so that
``from flexdisassembly.planning.door import X`` keeps working:

* :mod:`~flexdisassembly.planning.door_config`: the settings (dataclasses, validation);
* :mod:`~flexdisassembly.planning.door_files`: shipped configs and YAML files;
* :mod:`~flexdisassembly.planning.grasp`: the seal's path, grasp points and their frames;
* :mod:`~flexdisassembly.planning.scene`: the MJCF scene of the cell.
"""

from __future__ import annotations

from flexdisassembly.planning.door_config import (
    POINT_KINDS,
    SEAL_MODELS,
    CellConfig,
    DoorConfig,
    DoorConfigError,
    DoorGeometry,
    Element,
    PointOverride,
    ProcessConfig,
    SealConfig,
)
from flexdisassembly.planning.door_files import DEFAULT_DOOR, door_config_dir, load_door
from flexdisassembly.planning.grasp import NORMAL, GraspPoint, grasp_points, local_frame, seal_height, seal_path_corners, seal_vertices
from flexdisassembly.planning.scene import ROBOT_PREFIX, TIMESTEP, base_pose_quat, build_spec, compile_scene, door_mjcf

__all__ = [
    "DEFAULT_DOOR",
    "NORMAL",
    "ROBOT_PREFIX",
    "TIMESTEP",
    "base_pose_quat",
    "local_frame",
    "CellConfig",
    "DoorConfig",
    "DoorConfigError",
    "DoorGeometry",
    "Element",
    "GraspPoint",
    "POINT_KINDS",
    "PointOverride",
    "ProcessConfig",
    "SEAL_MODELS",
    "SealConfig",
    "build_spec",
    "door_config_dir",
    "compile_scene",
    "door_mjcf",
    "grasp_points",
    "load_door",
    "seal_height",
    "seal_path_corners",
    "seal_vertices",
]
