"""What the controller and a cell (real or simulated) agree on: names, QoS, frames, rates and
the message <-> observation conversions (docs/deployment.md, "Topics").

Frames: poses are in ``frame_id`` (default ``world``, the robot base frame); the grasp
point G is a parameter in that frame; the policy works on ``e = tool position - G``, the
tool orientation is fixed (as in the task). The wrench is the force the element exerts
on the tool, in the same frame; only its magnitude enters the observation.
"""

from __future__ import annotations

import math

import numpy as np

# Names are relative: a node's namespace (``--ros-args -r __ns:=/cell1``) prefixes them, and
# each can be remapped (``-r ft_sensor:=/ati/wrench``); ``~/`` is the node's own name.
WRENCH_TOPIC = "ft_sensor"  # geometry_msgs/WrenchStamped, cell -> controller (sensor-data QoS)
POSE_TOPIC = "tool_pose"  # geometry_msgs/PoseStamped, cell -> controller (sensor-data QoS)
TARGET_TOPIC = "target_pose"  # geometry_msgs/PoseStamped, controller -> cell (reliable)
STATUS_TOPIC = "diagnostics"  # diagnostic_msgs/DiagnosticArray, controller -> anyone (reliable)
CONTROLLER_NODE = "flexdis_controller"
SIM_NODE = "flexdis_sim"
START_SERVICE = "~/start"  # std_srvs/Trigger (on the controller)
STOP_SERVICE = "~/stop"  # std_srvs/Trigger
SIM_RESET_SERVICE = "~/reset"  # std_srvs/Trigger (on the sim): next element, tool to G (+ offset)
SIM_REPORT_SERVICE = "~/report"  # std_srvs/Trigger: the last episode's trace (JSON)


def node_service(node: str, service: str, namespace: str = "") -> str:
    """The full name of ``service`` (``~/x``) of node ``node`` in ``namespace``: what a client elsewhere calls."""
    return f"{namespace.rstrip('/')}/{node}/{service.removeprefix('~/')}"


FRAME_ID = "world"
GRASP_POINT = (0.6, 0.0, 0.5)  # m, in FRAME_ID: in front of the iiwa's base
CONTROL_RATE_HZ = 20.0
SENSOR_RATE_HZ = 100.0
WATCHDOG_S = 0.25
SEED_MAX = 2**32 - 1 - 1_000_000  # the sim's episode i uses seed + i; numpy seeds are < 2**32
ORIENTATION = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w: the task keeps the tool orientation fixed; identity here


def observation(position: np.ndarray, force: np.ndarray, grasp_point: np.ndarray) -> np.ndarray:
    """``[ex, ey, ez, F, d]`` (float32) from the tool position and the force vector."""
    e = np.asarray(position, np.float64) - np.asarray(grasp_point, np.float64)
    f = float(np.linalg.norm(np.asarray(force, np.float64)))
    return np.array([e[0], e[1], e[2], f, np.linalg.norm(e)], np.float32)


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def set_stamp(msg, stamp_ns: int) -> None:
    msg.header.stamp.sec = int(stamp_ns // 1_000_000_000)
    msg.header.stamp.nanosec = int(stamp_ns % 1_000_000_000)


def stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def pose_msg(position: np.ndarray, frame_id: str, stamp: int):
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = frame_id
    set_stamp(msg, stamp)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = ORIENTATION
    return msg


def wrench_msg(force: np.ndarray, frame_id: str, stamp: int):
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    set_stamp(msg, stamp)
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in force)
    return msg


def sensor_qos():
    """F/T and pose: the sensor-data profile (best effort, keep last 5, volatile), what
    F/T and robot drivers publish with; a reliable publisher matches it too."""
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


def reliable_qos(depth: int = 10):
    """Targets, status: reliable, keep the last ``depth``, volatile (a lost target or
    state change must not go unnoticed)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
