"""``flexdis ros2 controller``: a policy driving a cell over ROS 2.

Each control tick (``control_rate`` Hz) it reads the latest F/T wrench and tool pose,
builds the observation ``[ex, ey, ez, F, d]`` relative to the grasp point, asks the
policy (behind the force shield unless ``force_limit`` is 0) for an action and publishes
the Cartesian target ``pose + step_size * action``. ``start`` begins an extraction
(``horizon`` targets, the policy reset), ``stop`` ends it. When the data is not fit to act
on (stale, NaN, none yet) the watchdog makes it hold: it publishes the last valid pose
as the target and says why on the status topic and in the log.

With ``wait_for_ack`` (the simulated cell stamps its sensor messages with the stamp of
the target it applied) one target is published per sensor update, so a simulated
extraction steps exactly like the env; a real cell's driver does not echo stamps: set it
to false and the controller acts on the latest data at its rate.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np

from flexdisassembly.deployment import load_policy
from flexdisassembly.deployment.policy import PRIVILEGED
from flexdisassembly.ros2 import interface as I
from flexdisassembly.ros2 import require_rclpy, spin_until_interrupted
from flexdisassembly.ros2.watchdog import SensorWatchdog
from flexdisassembly.safety import ForceShield
from flexdisassembly.task import TaskConfig

rclpy = require_rclpy()
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger


class ControllerNode(Node):
    """The controller node (parameters in docs/deployment.md, "Controller")."""

    def __init__(self, policy: str, **overrides: Any):
        super().__init__("flexdis_controller")
        params = {
            "policy": policy, "grasp_point": list(I.GRASP_POINT), "frame_id": I.FRAME_ID, "step_size": 0.05,
            "force_limit": 600.0, "control_rate": I.CONTROL_RATE_HZ, "watchdog_timeout": I.WATCHDOG_S, "horizon": 50,
            "phi_deg": float("nan"), "wait_for_ack": True,
        }
        params.update({k: v for k, v in overrides.items() if v is not None})
        for name, value in params.items():
            self.declare_parameter(name, value)
        get = lambda n: self.get_parameter(n).value
        self.grasp_point = np.asarray(get("grasp_point"), np.float64)
        if self.grasp_point.shape != (3,) or not np.all(np.isfinite(self.grasp_point)):
            raise ValueError(f"grasp_point: must be 3 finite numbers (m, in frame_id), got {get('grasp_point')!r}")
        self.frame_id = str(get("frame_id"))
        self.step_size = float(get("step_size"))
        if not 0 < self.step_size <= 0.1:
            raise ValueError(f"step_size: {self.step_size!r} is out of range; allowed: (0, 0.1] m")
        self.force_limit = float(get("force_limit"))
        if not (self.force_limit >= 0 and math.isfinite(self.force_limit)):
            raise ValueError(f"force_limit: {self.force_limit!r} is out of range; allowed: >= 0 N (0: shield off)")
        self.rate = float(get("control_rate"))
        if not 0 < self.rate <= 1000:
            raise ValueError(f"control_rate: {self.rate!r} is out of range; allowed: (0, 1000] Hz")
        self.horizon = int(get("horizon"))
        self.wait_for_ack = bool(get("wait_for_ack"))
        self.watchdog = SensorWatchdog(float(get("watchdog_timeout")))

        cfg = TaskConfig(max_step=self.step_size, horizon=self.horizon)
        phi = float(get("phi_deg"))

        if str(get("policy")) in PRIVILEGED and math.isnan(phi):
            raise ValueError(f"phi_deg: {get('policy')} is privileged and steers by the element's direction; "
                             "give it (--phi-deg, deg)")
        self.policy = load_policy(str(get("policy")), config=cfg, phi_deg=None if math.isnan(phi) else phi)
        self.shield = ForceShield(self.policy, self.force_limit, cfg) if self.force_limit > 0 else None
        self.act = self.shield or self.policy

        self.position: np.ndarray | None = None
        self.force = np.zeros(3)
        self.sensor_stamp = -1
        self.sensor_time = 0.0
        self.running = False
        self.steps = 0
        self.last_target_stamp = -1
        self.holding: str | None = None
        self.hold_since: float | None = None
        self.timing: dict[str, list[float]] = {"compute_ms": [], "period_ms": [], "round_trip_ms": []}
        self._last_publish = None

        self.create_subscription(WrenchStamped, I.WRENCH_TOPIC, self._on_wrench, I.qos())
        self.create_subscription(PoseStamped, I.POSE_TOPIC, self._on_pose, I.qos())
        self.target_pub = self.create_publisher(PoseStamped, I.TARGET_TOPIC, I.qos())
        self.status_pub = self.create_publisher(String, I.STATUS_TOPIC, I.qos(50))
        self.create_service(Trigger, I.START_SERVICE, self._on_start)
        self.create_service(Trigger, I.STOP_SERVICE, self._on_stop)
        self.create_timer(1.0 / self.rate, self._tick)
        shield = f"shield {self.force_limit:g} N" if self.shield else "shield OFF"
        self.get_logger().info(f"controller ready: policy {self.policy.name}, {shield}, {self.rate:g} Hz, "
                               f"watchdog {self.watchdog.timeout_s:g} s")

    # -- sensors ----------------------------------------------------------------------
    def _on_wrench(self, msg) -> None:
        f = msg.wrench.force
        values = (f.x, f.y, f.z)
        if self.watchdog.receive("wrench", values, time.monotonic()):
            self.force = np.asarray(values, np.float64)
        else:
            self._hold(self.watchdog.fault)

    def _on_pose(self, msg) -> None:
        p = msg.pose.position
        values = (p.x, p.y, p.z)
        if self.watchdog.receive("pose", values, time.monotonic()):
            self.position = np.asarray(values, np.float64)
            stamp = I.stamp_ns(msg)
            if stamp != self.sensor_stamp:  # the first message acknowledging a new target
                self.sensor_time = time.monotonic()
            self.sensor_stamp = stamp
        else:
            self._hold(self.watchdog.fault)

    # -- services ---------------------------------------------------------------------
    def _on_start(self, request, response):
        reason = self.watchdog.check(time.monotonic())
        if reason is not None:
            response.success, response.message = False, f"not started: {reason}"
            return response
        self.policy.reset(1)
        if self.shield is not None:
            self.shield.reset(1)
        self.running, self.steps, self.holding, self.last_target_stamp = True, 0, None, -1
        self.timing = {k: [] for k in self.timing}
        self._last_publish = None
        response.success, response.message = True, "extraction started"
        self._status("running")
        return response

    def _on_stop(self, request, response):
        was = self.running
        self.running = False
        if self.position is not None:
            self._publish(self.position)
        response.success, response.message = True, "stopped" if was else "was not running"
        self._status("stopped")
        return response

    # -- control loop -------------------------------------------------------------------
    def _tick(self) -> None:
        now = time.monotonic()
        reason = self.watchdog.check(now)
        if reason is not None:
            if self.running:
                self._hold(reason)
            return
        if self.holding is not None:
            self.get_logger().info(f"sensors back after {now - self.hold_since:.3f} s; resuming")
            self.holding = None
            if self.running:
                self._status("running")
        if not self.running:
            return
        if self.wait_for_ack and self.last_target_stamp >= 0 and self.sensor_stamp != self.last_target_stamp:
            if now - self._last_publish > self.watchdog.timeout_s:
                self._hold(f"the cell has not applied the last target for {now - self._last_publish:.3f} s")
            return
        if self.steps >= self.horizon:
            self.running = False
            self._status("done")
            return
        t0 = time.perf_counter()
        obs = I.observation(self.position, self.force, self.grasp_point)
        action = np.clip(self.act(obs[None, :], None)[0], -1.0, 1.0)
        target = self.position + self.step_size * action.astype(np.float64)
        self.timing["compute_ms"].append(1e3 * (time.perf_counter() - t0))
        if self.last_target_stamp >= 0 and self.wait_for_ack:
            self.timing["round_trip_ms"].append(1e3 * (self.sensor_time - self._last_publish))
        self._publish(target)
        self.steps += 1

    def _publish(self, target: np.ndarray) -> None:
        stamp = time.time_ns()
        self.target_pub.publish(I.pose_msg(target, self.frame_id, stamp))
        now = time.monotonic()
        if self._last_publish is not None and self.running:
            self.timing["period_ms"].append(1e3 * (now - self._last_publish))
        self._last_publish = now
        self.last_target_stamp = stamp

    def _hold(self, reason: str) -> None:
        if self.holding is None:  # entering hold: say so once, command the last valid pose once
            self.hold_since = time.monotonic()
            self.get_logger().warning(f"HOLD: {reason}; holding position")
            self.holding = reason
            if self.position is not None and self.running:
                self._publish(self.position)
        self.holding = reason
        self._status("hold")

    def _status(self, state: str) -> None:
        data = {"state": state, "steps": self.steps, "reason": self.holding, "refused": dict(self.watchdog.refused),
                "hold_since": self.hold_since, "time": time.monotonic()}
        if state == "done":
            data["timing"] = {k: v for k, v in self.timing.items()}
            if self.shield is not None:
                data["shield_interventions"] = int(self.shield.interventions[0])
        self.status_pub.publish(String(data=json.dumps(data)))


def spin(policy: str, **params: Any) -> int:
    """Run the controller until interrupted."""
    rclpy.init()
    return spin_until_interrupted(ControllerNode(policy, **params))
