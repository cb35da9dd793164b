"""Probes of the ROS 2 controller, run inside a loopback-only network namespace by
tests/test_ros2.py; each prints one JSON line with what it measured.

    python tests/ros2_probe.py killed-sim   # kill the sim mid-extraction: when does the controller hold?
    python tests/ros2_probe.py nan-wrench   # a NaN wrench (best-effort publisher): refused, held, resumed
    python tests/ros2_probe.py params [LIMIT STEPS]  # parameters set with a parameter client during extractions
    python tests/ros2_probe.py lifecycle    # unconfigured -> inactive -> active -> inactive, QoS, diagnostics
    python tests/ros2_probe.py names        # `ros2 cell` with --ros-args: namespace, -p, params file
    python tests/ros2_probe.py node-error   # a node that exits with its own error: reported at once
    python tests/ros2_probe.py tick-error   # the policy fails mid-extraction: safe hold, error, inactive
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger

from flexdisassembly.ros2 import topics as I
from flexdisassembly.ros2 import status
from flexdisassembly.ros2.launch import stop

WATCHDOG = 0.25
LOWERED = [200.0, 2]  # `params`: the limit set mid-pull (N) after that many targets (argv 2 and 3 change them)
BASE = [sys.executable, "-m", "flexdisassembly.cli.main", "ros2"]
REMAPPED_TARGET = "/arm/cartesian_target"  # `names`: the cell's targets remapped there


def spin_until(node, cond, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        if cond():
            return True
    return False


def wait(node, fut, timeout=10.0):
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    return fut.result()


def call(node, client, request=None, timeout=10.0):
    return wait(node, client.call_async(request if request is not None else client.srv_type.Request()), timeout)


class Probe:
    """The probe's node: what the controller publishes, with arrival times, and its clients."""

    def __init__(self, ns: str = "", target_topic: str | None = None):
        self.node = rclpy.create_node("flexdis_probe")
        self.statuses, self.targets = [], []
        self.node.create_subscription(DiagnosticArray, f"{ns}/{I.STATUS_TOPIC}", lambda m: self.statuses.append(
            (time.monotonic(), status.to_dict(m))), I.reliable_qos(50))
        self.node.create_subscription(PoseStamped, target_topic or f"{ns}/{I.TARGET_TOPIC}", lambda m: self.targets.append(
            (time.monotonic(), np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]))), I.reliable_qos(50))
        srv = lambda node, s: I.node_service(node, s, ns)  # noqa: E731
        self.start = self.node.create_client(Trigger, srv(I.CONTROLLER_NODE, I.START_SERVICE))
        self.stop = self.node.create_client(Trigger, srv(I.CONTROLLER_NODE, I.STOP_SERVICE))
        self.reset = self.node.create_client(Trigger, srv(I.SIM_NODE, I.SIM_RESET_SERVICE))
        self.report = self.node.create_client(Trigger, srv(I.SIM_NODE, I.SIM_REPORT_SERVICE))
        self.change = self.node.create_client(ChangeState, srv(I.CONTROLLER_NODE, "change_state"))
        self.get_state = self.node.create_client(GetState, srv(I.CONTROLLER_NODE, "get_state"))
        self.params = AsyncParameterClient(self.node, f"{ns}/{I.CONTROLLER_NODE}")

    def set(self, **values):
        """Set parameters one by one; [(successful, reason)] per parameter."""
        plist = [Parameter(k, value=v) for k, v in values.items()]
        res = wait(self.node, self.params.set_parameters(plist))
        return [(r.successful, r.reason) for r in res.results]

    def set_together(self, **values):
        """Set parameters atomically: (successful, reason)."""
        plist = [Parameter(k, value=v) for k, v in values.items()]
        r = wait(self.node, self.params.set_parameters_atomically(plist)).result
        return r.successful, r.reason

    def transition(self, tid):
        return call(self.node, self.change, ChangeState.Request(transition=Transition(id=tid))).success

    def lifecycle(self):
        return call(self.node, self.get_state).current_state.label

    def latest(self, after=0.0):
        got = [s for t, s in self.statuses if t > after]
        return got[-1] if got else None

    def begin(self, timeout=30):
        """Reset the sim and start an extraction; the time it started."""
        call(self.node, self.reset)
        assert spin_until(self.node, lambda: call(self.node, self.start).success, timeout), "controller did not start"
        return time.monotonic()


def _msg(name, value):
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return ParameterMsg(name=name, value=value)


def _get(probe, name):
    res = wait(probe.node, probe.params.get_parameters([name]))
    return Parameter.from_parameter_msg(_msg(name, res.values[0])).value


def killed_sim(probe, procs, out):
    call(probe.node, probe.reset)
    probe.begin()
    assert spin_until(probe.node, lambda: len(probe.targets) >= 5, 20), "no targets"
    procs[0].send_signal(signal.SIGKILL)
    procs[0].wait()
    killed = time.monotonic()
    n_before = len(probe.targets)
    held = spin_until(probe.node, lambda: any(t > killed and s["state"] == "hold" for t, s in probe.statuses), 10)
    hold = [(t, s) for t, s in probe.statuses if t > killed and s["state"] == "hold"]
    # decided_s: when the controller held, by its own clock (time.monotonic is one clock for every process on the
    # machine); delay_s: when the probe received the hold, which adds the DDS delivery after a killed peer
    since = hold[0][1].get("hold_since") if hold else None
    out.update(held=held, delay_s=hold[0][0] - killed if hold else None, reason=hold[0][1]["reason"] if hold else None,
               decided_s=since - killed if since is not None else None,
               watchdog_s=WATCHDOG, targets_after_kill=len(probe.targets) - n_before)


def _sensor_publishers(probe):
    """Best-effort publishers, as an F/T driver's sensor-data profile."""
    pose_pub = probe.node.create_publisher(PoseStamped, I.POSE_TOPIC, I.sensor_qos())
    wrench_pub = probe.node.create_publisher(WrenchStamped, I.WRENCH_TOPIC, I.sensor_qos())
    position = np.array(I.GRASP_POINT) + [0.002, 0.001, 0.0]

    def publish(f):
        pose_pub.publish(I.pose_msg(position, I.FRAME_ID, 0))
        wrench_pub.publish(I.wrench_msg(f, I.FRAME_ID, 0))

    def publish_until(f, cond, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            publish(f)
            if spin_until(probe.node, cond, 0.01):
                return True
        return False

    return position, publish, publish_until


def nan_wrench(probe, procs, out):
    position, publish, publish_until = _sensor_publishers(probe)
    force = np.array([-3.0, -1.5, 0.0])
    publish_until(force, lambda: call(probe.node, probe.start).success, 30)
    assert publish_until(force, lambda: len(probe.targets) >= 3, 10), "no targets"
    moving = probe.targets[-1][1]
    sent = time.monotonic()
    publish(np.array([float("nan"), 0.0, 0.0]))
    hold = spin_until(probe.node, lambda: any(t > sent and s["state"] == "hold" for t, s in probe.statuses)
                      and any(t > sent for t, _ in probe.targets), 5)
    st = [s for t, s in probe.statuses if t > sent and s["state"] == "hold"]
    after = [p for t, p in probe.targets if t > sent]
    spin_until(probe.node, lambda: False, 0.5)  # no more messages: stays held (and goes stale)
    resumed_from = len(probe.targets)
    publish_until(force, lambda: False, 1.0)  # valid data again
    out.update(held=hold, reason=st[0]["reason"] if st else None, refused=st[0]["refused_wrench"] if st else None,
               moved_before=bool(np.abs(moving - position).max() > 1e-4),
               held_target_error_m=float(np.abs(after[0] - position).max()) if after else None,
               resumed=len(probe.targets) > resumed_from + 2,
               final_state=probe.statuses[-1][1]["state"] if probe.statuses else None)


def _done(probe, after):
    return spin_until(probe.node, lambda: any(t > after and s["state"] == "done" for t, s in probe.statuses), 30)


def _periods(targets, t0, t1):
    ts = [t for t, _ in targets if t0 <= t <= t1]
    return float(np.median(np.diff(ts))) if len(ts) > 3 else None


def params(probe, procs, out):
    """deg45 on k=1500,phi=60 at 10 Hz: the limit lowered to 200 N mid-pull, an out-of-range,
    a shield-off and a between-extractions change refused; then a policy change and a
    live watchdog change measured on a second extraction."""
    t0 = probe.begin()
    assert spin_until(probe.node, lambda: len(probe.targets) >= LOWERED[1], 20), "no targets"
    out["set_limit"] = probe.set(force_limit=LOWERED[0])
    n0 = json.loads(call(probe.node, probe.report).message)["steps"]
    out["out_of_range"] = probe.set(force_limit=-5.0)
    out["off_mid_pull"] = probe.set(force_limit=0.0)
    out["idle_mid_pull"] = probe.set(step_size=0.02)
    out["limit_after_refusals"] = _get(probe, "force_limit")
    out["step_size_after_refusal"] = _get(probe, "step_size")
    assert _done(probe, t0), "the first extraction did not finish"
    rep = json.loads(call(probe.node, probe.report).message)
    out.update(limit_step=n0, force=rep["force"])
    out["bad_policy"] = probe.set_together(policy="/nonexistent/policy.onnx", phi_deg=float("nan"))
    out["policy_after_refusal"] = _get(probe, "policy")
    out["new_policy"] = probe.set_together(policy="force_feedback", phi_deg=float("nan"))
    out["set_watchdog"] = probe.set(watchdog_timeout=1.0)
    t1 = probe.begin()
    assert spin_until(probe.node, lambda: sum(t > t1 for t, _ in probe.targets) >= 3, 20), "no targets"
    out["policy_after"] = probe.latest()["policy"]
    procs[0].send_signal(signal.SIGKILL)
    procs[0].wait()
    killed = time.monotonic()
    spin_until(probe.node, lambda: any(t > killed and s["state"] == "hold" for t, s in probe.statuses), 10)
    hold = [(t, s) for t, s in probe.statuses if t > killed and s["state"] == "hold"]
    out["watchdog_hold_delay_s"] = hold[0][0] - killed if hold else None  # received by the probe
    since = hold[0][1].get("hold_since") if hold else None  # decided by the controller (killed_sim's comment)
    out["watchdog_hold_decided_s"] = since - killed if since is not None else None


def lifecycle(probe, procs, out):
    position, publish, publish_until = _sensor_publishers(probe)
    force = np.array([-30.0, -15.0, 0.0])
    out["states"] = [probe.lifecycle()]
    publish_until(force, lambda: False, 0.5)
    out["start_unconfigured"] = call(probe.node, probe.start).message
    out["configure"] = probe.transition(Transition.TRANSITION_CONFIGURE)
    out["states"].append(probe.lifecycle())
    publish_until(force, lambda: False, 0.5)
    out["start_inactive"] = call(probe.node, probe.start).message
    out["targets_before_active"] = len(probe.targets)
    out["activate"] = probe.transition(Transition.TRANSITION_ACTIVATE)
    out["states"].append(probe.lifecycle())
    publish_until(force, lambda: call(probe.node, probe.start).success, 10)
    assert publish_until(force, lambda: len(probe.targets) >= 3, 10), "no targets"
    out["diagnostics"] = probe.latest()
    t_rate = time.monotonic()  # the rate, live: 20 -> 50 Hz (no ack here: one target per tick)
    publish_until(force, lambda: False, 1.5)
    out["set_rate"] = probe.set(control_rate=50.0)
    publish_until(force, lambda: False, 1.5)
    out.update(period_before_s=_periods(probe.targets, t_rate, t_rate + 1.5),
               period_after_s=_periods(probe.targets, t_rate + 1.6, t_rate + 3.0))
    out["deactivate"] = probe.transition(Transition.TRANSITION_DEACTIVATE)
    t_off = time.monotonic()
    out["states"].append(probe.lifecycle())
    publish_until(force, lambda: False, 1.0)  # fresh sensor data keeps coming: no command may follow
    out["targets_after_deactivate"] = len([t for t, _ in probe.targets if t > t_off + 0.1])
    out["hold_target_error_m"] = float(np.abs(probe.targets[-1][1] - position).max())
    out["after_deactivate"] = probe.latest()
    out["sensor_force_N"] = float(np.linalg.norm(force))
    qos = {}
    for topic, kind in ((I.WRENCH_TOPIC, "sub"), (I.POSE_TOPIC, "sub"), (I.TARGET_TOPIC, "pub"), (I.STATUS_TOPIC, "pub")):
        infos = (probe.node.get_subscriptions_info_by_topic if kind == "sub" else probe.node.get_publishers_info_by_topic)(
            "/" + topic)
        mine = [i for i in infos if i.node_name == I.CONTROLLER_NODE]
        qos[topic] = [mine[0].qos_profile.reliability.name, mine[0].qos_profile.history.name] if mine else None
    out["qos"] = qos


def names(probe, procs, out):
    """The cell (started by main) in /cell7 with -p force_limit:=300.0 on top of the shipped YAML,
    and its targets remapped to /arm/cartesian_target (both nodes get the same --ros-args)."""
    assert spin_until(probe.node, lambda: probe.get_state.service_is_ready() and probe.reset.service_is_ready(), 60)
    assert spin_until(probe.node, lambda: probe.lifecycle() == "active", 20), "cell's controller not active"
    out["force_limit"] = _get(probe, "force_limit")
    out["control_rate"] = _get(probe, "control_rate")
    out["topics"] = sorted(n for n, _ in probe.node.get_topic_names_and_types())
    out["services"] = sorted(n for n, _ in probe.node.get_service_names_and_types() if "flexdis" in n)
    t0 = probe.begin()
    out["done"] = _done(probe, t0)
    out["success"] = json.loads(call(probe.node, probe.report).message)["success"]
    t1 = probe.begin()  # a second extraction, stopped by SIGTERM of the cell mid-pull
    assert spin_until(probe.node, lambda: sum(t > t1 for t, _ in probe.targets) >= 3, 20), "no targets"
    procs[0].send_signal(signal.SIGTERM)
    t = time.monotonic()
    procs[0].wait(timeout=20)
    out["cell_exit_s"] = time.monotonic() - t
    spin_until(probe.node, lambda: False, 0.3)
    out["last_status"] = probe.latest()


def node_error(out) -> None:
    """A cell whose controller exits with its own error: the operator says so at once."""
    import tempfile
    from pathlib import Path

    from flexdisassembly.ros2.launch import start
    from flexdisassembly.ros2.supervisor import CellClient, NodeFailed

    rclpy.init()
    node = rclpy.create_node("flexdis_probe")
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "controller.log"
        with open(log, "w") as fh:
            proc = start(BASE + ["controller", "--policy", "force_feedback", "--activate", "--ros-args", "-p",
                                 "horizon:=0"], fh)
            t = time.monotonic()
            try:
                CellClient(node, "", {"controller": proc}, {"controller": log}).wait_ready(60)
                out["error"] = None
            except NodeFailed as exc:
                out["error"] = str(exc)
            out["after_s"] = time.monotonic() - t
            stop([proc])
    node.destroy_node()
    rclpy.shutdown()


class Broken:
    """A policy that fails on its next call: the fault injected into a running controller."""
    name = "broken"

    def reset(self, n=1):
        pass

    def __call__(self, obs, info=None):
        raise RuntimeError("injected failure")


def tick_error(out) -> None:
    """The controller in this process (its own executor thread); mid-extraction its policy
    starts failing: safe hold, `error`, inactive."""
    import threading

    from rclpy.executors import SingleThreadedExecutor

    from flexdisassembly.ros2.controller_node import ControllerNode
    from flexdisassembly.ros2.policy_runtime import Runtime

    rclpy.init()
    ctl = ControllerNode(policy="force_feedback", wait_for_ack=False)
    ctl.trigger_configure()
    ctl.trigger_activate()
    executor = SingleThreadedExecutor()
    executor.add_node(ctl)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    probe = Probe()
    position, publish, publish_until = _sensor_publishers(probe)
    force = np.array([-30.0, -15.0, 0.0])
    try:
        publish_until(force, lambda: call(probe.node, probe.start).success, 30)
        assert publish_until(force, lambda: len(probe.targets) >= 3, 10), "no targets"
        ctl.run = Runtime(ctl.run.config, Broken(), None)
        t = time.monotonic()
        publish_until(force, lambda: any(s["state"] == "error" for tt, s in probe.statuses if tt > t), 5)
        publish_until(force, lambda: False, 1.0)  # sensor data keeps coming: no command may follow
        err = [(tt, s) for tt, s in probe.statuses if tt > t and s["state"] == "error"]
        out.update(error=err[0][1] if err else None, lifecycle=probe.lifecycle(),
                   hold_target_error_m=float(np.abs(probe.targets[-1][1] - position).max()),
                   targets_after=len([tt for tt, _ in probe.targets if err and tt > err[0][0] + 0.1]))
    finally:
        executor.shutdown(timeout_sec=5.0)
        spinner.join(timeout=5.0)  # destroying the nodes under a spinning thread aborts the process (SIGABRT)
        ctl.destroy_node()
        probe.node.destroy_node()
        rclpy.shutdown()


def main(mode: str) -> int:
    if mode == "tick-error":
        out = {"mode": mode}
        tick_error(out)
        print("PROBE " + json.dumps(out))
        return 0
    if mode == "node-error":
        out = {"mode": mode}
        node_error(out)
        print("PROBE " + json.dumps(out))
        return 0
    ns = "/cell7" if mode == "names" else ""
    procs = []
    if mode in ("killed-sim", "params"):
        procs.append(subprocess.Popen(BASE + ["sim", "--scenario", "k=600,phi=90" if mode == "killed-sim" else "k=1500,phi=60"]))
    if mode == "killed-sim":
        procs.append(subprocess.Popen(BASE + ["controller", "--policy", "force_feedback", "--rate", "20", "--activate",
                                              "--watchdog", str(WATCHDOG)]))
    elif mode == "params":
        procs.append(subprocess.Popen(BASE + ["controller", "--policy", "deg45", "--phi-deg", "60", "--rate", "10",
                                              "--activate", "--watchdog", str(WATCHDOG)]))
    elif mode in ("nan-wrench", "lifecycle"):
        procs.append(subprocess.Popen(BASE + ["controller", "--policy", "force_feedback", "--rate", "20", "--no-ack",
                                              "--watchdog", str(WATCHDOG)]
                                     + (["--activate"] if mode == "nan-wrench" else ["--ros-args", "-p", "horizon:=500"])))
    else:
        procs.append(subprocess.Popen(BASE + ["cell", "--policy", "force_feedback", "--scenario", "k=800,phi=45",
                                              "--ros-args", "-r", f"__ns:={ns}", "-p", "force_limit:=300.0",
                                              "-r", f"target_pose:={REMAPPED_TARGET}"]))
    rclpy.init()
    probe = Probe(ns, REMAPPED_TARGET if mode == "names" else None)
    out = {"mode": mode}
    try:
        assert probe.start.wait_for_service(timeout_sec=60), "controller start service missing"
        {"killed-sim": killed_sim, "nan-wrench": nan_wrench, "params": params, "lifecycle": lifecycle,
         "names": names}[mode](probe, procs, out)
    finally:
        probe.node.destroy_node()
        rclpy.shutdown()
        stop(procs)
    print("PROBE " + json.dumps(out, default=lambda v: None if isinstance(v, float) and math.isnan(v) else str(v)))
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 3:
        LOWERED[:] = [float(sys.argv[2]), int(sys.argv[3])]
    sys.exit(main(sys.argv[1]))
