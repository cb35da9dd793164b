"""Fault-injection probes of the ROS 2 controller, run inside a loopback-only network
namespace by tests/test_ros2.py; prints one JSON line with what it measured.

    python tests/ros2_probe.py killed-sim   # kill the sim mid-extraction: when does the controller hold?
    python tests/ros2_probe.py nan-wrench   # a NaN wrench: refused, position held, then resumed
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String
from std_srvs.srv import Trigger

from flexdisassembly.ros2 import interface as I
from flexdisassembly.ros2.netns import stop_processes

WATCHDOG = 0.25
BASE = [sys.executable, "-m", "flexdisassembly.cli.main", "ros2"]


def spin_until(node, cond, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        if cond():
            return True
    return False


def call(node, client, timeout=10.0):
    fut = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    return fut.result()


def main(mode: str) -> int:
    procs = []
    if mode == "killed-sim":
        procs.append(subprocess.Popen(BASE + ["sim", "--scenario", "k=600,phi=90"]))
    procs.append(subprocess.Popen(BASE + ["controller", "--policy", "force_feedback", "--rate", "20",
                                          "--watchdog", str(WATCHDOG)] + (["--no-ack"] if mode == "nan-wrench" else [])))
    rclpy.init()
    node = rclpy.create_node("flexdis_probe")
    statuses, targets = [], []
    node.create_subscription(String, I.STATUS_TOPIC, lambda m: statuses.append((time.monotonic(), json.loads(m.data))),
                             I.qos(50))
    node.create_subscription(PoseStamped, I.TARGET_TOPIC, lambda m: targets.append(
        (time.monotonic(), np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]))), I.qos(50))
    start = node.create_client(Trigger, I.START_SERVICE)
    out = {"mode": mode}
    try:
        assert start.wait_for_service(timeout_sec=60), "controller start service missing"
        if mode == "killed-sim":
            reset = node.create_client(Trigger, I.SIM_RESET_SERVICE)
            assert reset.wait_for_service(timeout_sec=60), "sim reset service missing"
            call(node, reset)
            assert spin_until(node, lambda: call(node, start).success, 30), "controller did not start"
            assert spin_until(node, lambda: len(targets) >= 5, 20), "no targets"
            procs[0].send_signal(signal.SIGKILL)
            procs[0].wait()
            killed = time.monotonic()
            n_before = len(targets)
            held = spin_until(node, lambda: any(t > killed and s["state"] == "hold" for t, s in statuses), 10)
            hold = [(t, s) for t, s in statuses if t > killed and s["state"] == "hold"]
            out.update(held=held, delay_s=hold[0][0] - killed if hold else None, reason=hold[0][1]["reason"] if hold else None,
                       watchdog_s=WATCHDOG, targets_after_kill=len(targets) - n_before)
        else:
            pose_pub = node.create_publisher(PoseStamped, I.POSE_TOPIC, I.qos())
            wrench_pub = node.create_publisher(type(I.wrench_msg(np.zeros(3), "w", 0)), I.WRENCH_TOPIC, I.qos())
            position = np.array(I.GRASP_POINT) + [0.002, 0.001, 0.0]
            force = np.array([-3.0, -1.5, 0.0])

            def publish(f):
                pose_pub.publish(I.pose_msg(position, I.FRAME_ID, 0))
                wrench_pub.publish(I.wrench_msg(f, I.FRAME_ID, 0))

            def publish_until(f, cond, timeout):
                end = time.monotonic() + timeout
                while time.monotonic() < end:
                    publish(f)
                    if spin_until(node, cond, 0.01):
                        return True
                return False

            publish_until(force, lambda: call(node, start).success, 30)
            assert publish_until(force, lambda: len(targets) >= 3, 10), "no targets"
            moving = targets[-1][1]
            sent = time.monotonic()
            publish(np.array([float("nan"), 0.0, 0.0]))
            hold = spin_until(node, lambda: any(t > sent and s["state"] == "hold" for t, s in statuses)
                              and any(t > sent for t, _ in targets), 5)
            st = [s for t, s in statuses if t > sent and s["state"] == "hold"]
            after = [p for t, p in targets if t > sent]
            spin_until(node, lambda: False, 0.5)  # no more messages: stays held (and goes stale)
            resumed_from = len(targets)
            publish_until(force, lambda: False, 1.0)  # valid data again
            out.update(held=hold, reason=st[0]["reason"] if st else None, refused=st[0]["refused"] if st else None,
                       moved_before=bool(np.abs(moving - position).max() > 1e-4),
                       held_target_error_m=float(np.abs(after[0] - position).max()) if after else None,
                       resumed=len(targets) > resumed_from + 2,
                       final_state=statuses[-1][1]["state"] if statuses else None)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        stop_processes(procs)
    print("PROBE " + json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
