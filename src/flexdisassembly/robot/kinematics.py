"""Reference forward kinematics of the LBR iiwa 14 R820 from its Denavit-Hartenberg table.

This is deliberately independent of the MJCF model (which places each link with the
frame offsets of Drake's description): the test of the model compares the two at
random joint configurations, so a wrong offset, axis or sign in the MJCF shows up.

Standard DH parameters (a_i = 0 for every joint), lengths from docs/task.md:

====  ========  =========
 i     d_i (m)   alpha_i
====  ========  =========
 1     0.36      -90 deg
 2     0         +90 deg
 3     0.42      +90 deg
 4     0         -90 deg
 5     0.40      -90 deg
 6     0         +90 deg
 7     0.126       0
====  ========  =========

Joint angles are KUKA's (zero: the arm straight up). The last frame is the flange:
its origin 0.126 m beyond joint 6 on the tool axis, its z axis the tool axis.
"""

from __future__ import annotations

import numpy as np

DH_D = (0.36, 0.0, 0.42, 0.0, 0.40, 0.0, 0.126)
DH_ALPHA = tuple(np.radians((-90.0, 90.0, 90.0, -90.0, -90.0, 90.0, 0.0)))

#: Joint position limits (rad), docs/task.md: +-170, +-120, +-170, +-120, +-170, +-120, +-175 deg.
JOINT_LIMITS = np.radians(np.array([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0]))
#: Joint speed limits (rad/s), KUKA LBR iiwa brochure: 85, 85, 100, 75, 130, 135, 135 deg/s.
VELOCITY_LIMITS = np.radians(np.array([85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0]))
#: Joint torque limits (N m), same brochure.
TORQUE_LIMITS = np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0])


def dh_transform(theta: float, d: float, alpha: float, a: float = 0.0) -> np.ndarray:
    """Homogeneous transform of one standard DH link: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def flange_pose(q: np.ndarray, tool_offset: float = 0.0) -> np.ndarray:
    """4x4 pose of the flange (or of a point ``tool_offset`` m further along the tool
    axis) in the robot base frame, for joint angles ``q`` (7, rad)."""
    q = np.asarray(q, dtype=np.float64).reshape(7)
    pose = np.eye(4)
    for theta, d, alpha in zip(q, DH_D, DH_ALPHA):
        pose = pose @ dh_transform(theta, d, alpha)
    if tool_offset:
        pose = pose @ dh_transform(0.0, tool_offset, 0.0)
    return pose
