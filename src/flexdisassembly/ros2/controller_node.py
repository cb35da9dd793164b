"""``flexdis ros2 controller``: a policy driving a cell over ROS 2, as a lifecycle node.

Lifecycle (managed node): *unconfigured* (parameters declared, nothing loaded) ->
``configure`` (the policy and shield are built; a bad policy fails the transition with
the reason) -> *inactive* (sensors read, status published, nothing commanded) ->
``activate`` -> *active*: ``~/start`` begins an extraction. ``deactivate``, an error in a
tick and ``shutdown`` put the cell in a safe hold first (one target at the last valid
pose, then no more commands).

Each tick (``control_rate`` Hz) it reads the latest F/T wrench and tool pose, builds the
observation ``[ex, ey, ez, F, d]`` relative to the grasp point, asks the policy (behind the
force shield unless ``force_limit`` is 0) for an action and publishes the Cartesian target
``pose + step_size * action``. When the data is not fit to act on (stale, NaN, none yet)
the watchdog makes it hold and say why; it resumes when fresh data comes back.

Parameters (:mod:`~flexdisassembly.ros2.params`) are live or change between extractions;
the status goes out as ``diagnostic_msgs/DiagnosticArray`` (:mod:`~flexdisassembly.ros2.status`).
With ``wait_for_ack`` (the simulated cell stamps its sensor messages with the stamp of the
target it applied) one target is published per sensor update, so a simulated extraction
steps exactly like the env; a real cell's driver does not echo stamps: set it to false.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from flexdisassembly.ros2 import topics as I
from flexdisassembly.ros2 import params as P
from flexdisassembly.ros2 import init, require_rclpy, spin_until_interrupted, status
from flexdisassembly.ros2.policy_runtime import Runtime, build_runtime, reshield
from flexdisassembly.ros2.watchdog import SensorWatchdog

rclpy = require_rclpy()
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from std_srvs.srv import Trigger

TYPES = {"double": ParameterType.PARAMETER_DOUBLE, "integer": ParameterType.PARAMETER_INTEGER,
         "string": ParameterType.PARAMETER_STRING, "bool": ParameterType.PARAMETER_BOOL,
         "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY}


def descriptor(spec: P.Spec) -> ParameterDescriptor:
    """The ROS descriptor of ``spec``: type, range, and what a change does."""
    d = ParameterDescriptor(name=spec.name, type=TYPES[spec.kind], description=f"{spec.doc} ({spec.when})",
                            additional_constraints=spec.range_text())
    if spec.lo is not None and spec.kind == "double":
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif spec.lo is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    return d


def _plain(value: Any) -> Any:
    """A parameter value as Python compares it (rclpy gives arrays as ``array.array``)."""
    return [float(v) for v in value] if hasattr(value, "typecode") or isinstance(value, (list, tuple)) else value


class ControllerNode(LifecycleNode):
    """The controller (parameters, QoS, lifecycle: docs/deployment.md, "ROS 2 nodes")."""

    def __init__(self, **overrides: Any):
        super().__init__(I.CONTROLLER_NODE)
        for spec in P.CONTROLLER:
            value = overrides.get(spec.name)
            try:
                self.declare_parameter(spec.name, spec.default if value is None else value, descriptor(spec))
            except ParameterException as exc:  # an out-of-range -p or --params-file value
                raise ValueError(f"{spec.name}: refused ({str(exc).split('Reason: ')[-1]}); allowed: "
                                 f"{spec.range_text()}") from None
        self.values = {s.name: _plain(self.get_parameter(s.name).value) for s in P.CONTROLLER}
        for name, value in self.values.items():
            reason = P.check(name, value)
            if reason:
                raise ValueError(reason)
        self.watchdog = SensorWatchdog(float(self.values["watchdog_timeout"]))
        self.run: Runtime | None = None
        self.lifecycle, self.active, self.running = "unconfigured", False, False
        self.position: np.ndarray | None = None
        self.force = np.zeros(3)
        self.sensor_stamp, self.sensor_time, self.last_target_stamp = -1, 0.0, -1
        self.steps, self.state = 0, "idle"
        self.holding: str | None = None
        self.hold_since: float | None = None
        self.timing: dict[str, list[float]] = {"compute_ms": [], "period_ms": [], "round_trip_ms": []}
        self._last_publish: float | None = None

        self.create_subscription(WrenchStamped, I.WRENCH_TOPIC, self._on_wrench, I.sensor_qos())
        self.create_subscription(PoseStamped, I.POSE_TOPIC, self._on_pose, I.sensor_qos())
        self.target_pub = self.create_publisher(PoseStamped, I.TARGET_TOPIC, I.reliable_qos())
        self.status_pub = self.create_publisher(DiagnosticArray, I.STATUS_TOPIC, I.reliable_qos(50))
        self.create_service(Trigger, I.START_SERVICE, self._on_start)
        self.create_service(Trigger, I.STOP_SERVICE, self._on_stop)
        self.timer = self.create_timer(1.0 / float(self.values["control_rate"]), self._tick)
        self.create_timer(1.0, self._heartbeat)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(f"controller up (unconfigured): policy {self.values['policy'] or '(not given)'}")

    # -- lifecycle ----------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            self.run = build_runtime(self.values)
        except ValueError as exc:
            self.get_logger().error(f"configure failed: {exc}")
            self.config_error = str(exc)
            return TransitionCallbackReturn.FAILURE
        self.lifecycle, self.state = "inactive", "idle"
        shield = f"shield {self.values['force_limit']:g} N" if self.run.shield else "shield OFF"
        self.get_logger().info(f"configured: policy {self.run.policy.name}, {shield}, "
                               f"{self.values['control_rate']:g} Hz, watchdog {self.watchdog.timeout_s:g} s")
        self._status()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.lifecycle, self.active = "active", True
        self._status()
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._safe_hold("deactivated")
        self.lifecycle = "inactive"
        self._status()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self.run, self.lifecycle, self.state = None, "unconfigured", "idle"
        self._status()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._safe_hold("shutting down")
        self.lifecycle = "finalized"
        self._status()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state) -> TransitionCallbackReturn:
        self._safe_hold("error")
        self.run, self.lifecycle = None, "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def _safe_hold(self, why: str) -> None:
        """Stop commanding: one target at the last valid pose if an extraction ran."""
        if self.running and self.position is not None:
            self._publish(self.position)
            self.get_logger().warning(f"safe hold ({why}): holding position, commanding nothing more")
            self.state = "stopped"
        self.running, self.active = False, False

    # -- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, changes) -> SetParametersResult:
        """Validate a change as a whole; apply it (live at the next tick, idle at once) or refuse it."""
        new = dict(self.values)
        for p in changes:
            new[p.name] = _plain(p.value)
            reason = P.check(p.name, new[p.name]) if p.name in P.BY_NAME else None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        changed = [n for n in P.BY_NAME if n in new and new[n] != self.values[n]
                   and not (n == "phi_deg" and math.isnan(new[n]) and math.isnan(self.values[n]))]
        idle = [n for n in changed if P.BY_NAME[n].when == "idle"]
        if self.running and idle:
            return SetParametersResult(successful=False, reason=f"{', '.join(idle)}: changes between extractions only "
                                       "(an extraction is running; stop it first)")
        if self.running and "force_limit" in changed and new["force_limit"] == 0:
            return SetParametersResult(successful=False, reason="force_limit: the shield cannot be turned off during "
                                       "an extraction (stop it first)")
        if idle and self.run is not None:
            try:
                run = build_runtime(new)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.run = run
        elif "force_limit" in changed and self.run is not None:
            reshield(self.run, float(new["force_limit"]), self.running)
        if "control_rate" in changed:
            self.timer.timer_period_ns = int(1e9 / float(new["control_rate"]))
        if "watchdog_timeout" in changed:
            self.watchdog.timeout_s = float(new["watchdog_timeout"])
        self.values = new
        if changed:
            self.get_logger().info("parameters set: " + ", ".join(f"{n}={new[n]}" for n in changed))
        return SetParametersResult(successful=True)

    # -- sensors ------------------------------------------------------------------------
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

    # -- services -----------------------------------------------------------------------
    def _on_start(self, request, response):
        reason = None if self.active else f"the controller is {self.lifecycle}; activate it first (lifecycle)"
        reason = reason or self.watchdog.check(time.monotonic())
        if reason is not None:
            response.success, response.message = False, f"not started: {reason}"
            return response
        self.run.act.reset(1)  # the shield's reset resets its policy
        self.running, self.steps, self.holding, self.last_target_stamp = True, 0, None, -1
        self.timing = {k: [] for k in self.timing}
        self._last_publish = None
        response.success, response.message = True, "extraction started"
        self._status("running")
        return response

    def _on_stop(self, request, response):
        was = self.running
        self.running = False
        if was and self.position is not None:
            self._publish(self.position)
        response.success, response.message = True, "stopped" if was else "was not running"
        self._status("stopped")
        return response

    # -- control loop -------------------------------------------------------------------
    def _tick(self) -> None:
        if not self.active:
            return  # unconfigured or inactive: command nothing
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
        if self.wait_for_ack_pending(now):
            return
        if self.steps >= int(self.values["horizon"]):
            self.running = False
            self._status("done")
            return
        try:
            self._step()
        except Exception as exc:  # a policy's failure must not leave the cell moving: safe hold, then inactive
            self.get_logger().error(f"tick failed: {type(exc).__name__}: {exc}")
            self._safe_hold("error")
            self.holding, self.state = f"error: {type(exc).__name__}: {exc}", "error"
            self.trigger_deactivate()

    def wait_for_ack_pending(self, now: float) -> bool:
        """With ``wait_for_ack``: True while the cell has not applied the last target (hold when too long)."""
        if not (self.values["wait_for_ack"] and self.last_target_stamp >= 0 and self.sensor_stamp != self.last_target_stamp):
            return False
        if now - self._last_publish > self.watchdog.timeout_s:
            self._hold(f"the cell has not applied the last target for {now - self._last_publish:.3f} s")
        return True

    def _step(self) -> None:
        t0 = time.perf_counter()
        grasp = np.asarray(self.values["grasp_point"], np.float64)
        obs = I.observation(self.position, self.force, grasp)
        action = np.clip(self.run.act(obs[None, :], None)[0], -1.0, 1.0)
        target = self.position + float(self.values["step_size"]) * action.astype(np.float64)
        if not np.all(np.isfinite(target)):
            raise ValueError(f"the policy gave a non-finite action {action.tolist()}")
        self.timing["compute_ms"].append(1e3 * (time.perf_counter() - t0))
        if self.last_target_stamp >= 0 and self.values["wait_for_ack"]:
            self.timing["round_trip_ms"].append(1e3 * (self.sensor_time - self._last_publish))
        self._publish(target)
        self.steps += 1

    def _publish(self, target: np.ndarray) -> None:
        stamp = time.time_ns()
        self.target_pub.publish(I.pose_msg(target, str(self.values["frame_id"]), stamp))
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

    # -- status -------------------------------------------------------------------------
    def _heartbeat(self) -> None:
        self._status(self.state)

    def _status(self, state: str | None = None) -> None:
        self.state = state or self.state
        limit = self.run.shield.limit if self.run is not None and self.run.shield is not None else 0.0
        force = float(np.linalg.norm(self.force))
        data = {"state": self.state, "lifecycle": self.lifecycle, "steps": self.steps, "force_N": force,
                "force_limit_N": limit, "shield_margin_N": limit - force if limit else None,
                "shield_interventions": int(getattr(self.run.shield, "interventions", [0])[0]) if limit else 0,
                "reason": self.holding, "policy": self.run.policy.name if self.run is not None else "",
                "refused_wrench": self.watchdog.refused["wrench"], "refused_pose": self.watchdog.refused["pose"],
                "hold_since": self.hold_since, "time": time.monotonic()}
        if self.state == "done":
            data["timing"] = self.timing
        self.status_pub.publish(status.message(self.get_fully_qualified_name(), self.get_namespace(), data, time.time_ns()))


def spin(ros_args: list[str] | None = None, activate: bool = False, **params: Any) -> int:
    """Run the controller until interrupted; ``activate``: configure and activate it first
    (as a launch file's lifecycle manager would), failing with the reason if it cannot."""
    init(ros_args)
    try:
        node = ControllerNode(**params)
    except ValueError:
        rclpy.shutdown()
        raise
    if activate:
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            reason = getattr(node, "config_error", "configure failed")
            node.destroy_node()
            rclpy.shutdown()
            raise ValueError(reason)
        node.trigger_activate()
    return spin_until_interrupted(node, close=node.trigger_shutdown)  # on_shutdown: a safe hold
