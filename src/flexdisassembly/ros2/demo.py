"""``flexdis ros2 demo``: the controller and the simulated cell as two processes, N
extractions over DDS, and the metrics of ``flexdis evaluate`` plus the loop timing.

The demo process is the operator: for each episode it resets the sim (the next
element), starts the controller, waits for the controller's ``done`` status, and asks
the sim for the episode's trace. The traces become a
:class:`~flexdisassembly.evaluation.rollout.Rollout`, so success, force and steps are
computed by the same :func:`~flexdisassembly.evaluation.metrics.summarize` as ``evaluate``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.deployment.policy import PRIVILEGED
from flexdisassembly.evaluation.metrics import summarize
from flexdisassembly.evaluation.rollout import Rollout, _allocate
from flexdisassembly.ros2 import interface as I
from flexdisassembly.ros2 import netns, require_rclpy


def _percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    v = np.asarray(values, np.float64)
    return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "max": float(v.max()), "n": int(v.size)}


def _rollout(reports: list[dict[str, Any]], horizon: int, scenario: str):
    buf = _allocate(len(reports), horizon)
    k, phi = np.zeros(len(reports)), np.zeros(len(reports))
    for i, r in enumerate(reports):
        steps = r["steps"]
        buf["position"][i, :steps + 1] = r["position"]
        for key in ("force", "sensed_force", "distance", "theta_deg"):
            buf[key][i, :steps + 1] = r[key]
        buf["reward"][i, :steps] = r["reward"]
        buf["active"][i, :steps] = True
        buf["length"][i] = steps
        buf["success"][i] = bool(r["success"]) and bool(r["done"])
        k[i], phi[i] = r["k"], r["phi_deg"]
    return Rollout(k=k, phi_deg=phi, scenario=scenario, **buf)


def run_demo(policy: str, scenario: str, episodes: int, *, robot: bool = False, force_limit: float = 600.0,
             rate: float = 20.0, seed: int = 1_000_000, watchdog: float = 0.25, phi_deg: float | None = None,
             startup_timeout: float = 60.0, log_dir: str | Path | None = None) -> dict[str, Any]:
    """Run the demo here (the caller provides the network namespace) and return its metrics."""
    rclpy = require_rclpy()
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    scen = scenarios.parse(scenario)

    if str(policy) in PRIVILEGED and phi_deg is None:
        if not scen.phi_deg.fixed:
            raise ValueError(f"--phi-deg: {policy} is privileged; on a scenario with a range of directions "
                             f"({scen.text()}) it cannot be told the element's direction over ROS")
        phi_deg = scen.phi_deg.lo  # the door model's direction, as a real cell would be told
    base = [sys.executable, "-m", "flexdisassembly.cli.main", "ros2"]
    sim_cmd = base + ["sim", "--scenario", scen.canonical(), "--seed", str(seed)] + (["--robot"] if robot else [])
    ctl_cmd = base + ["controller", "--policy", str(policy), "--force-limit", str(force_limit), "--rate", str(rate),
                      "--watchdog", str(watchdog)] + ([] if phi_deg is None else ["--phi-deg", str(phi_deg)])
    logs = Path(log_dir) if log_dir else None
    procs: list[subprocess.Popen] = []
    handles = []

    def start(cmd, name):
        out = subprocess.DEVNULL
        if logs:
            out = open(logs / f"{name}.log", "w")  # noqa: SIM115 (closed in the finally below)
            handles.append(out)
        procs.append(subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT))

    if logs:
        logs.mkdir(parents=True, exist_ok=True)
    start(sim_cmd, "sim")
    start(ctl_cmd, "controller")
    rclpy.init()
    node = rclpy.create_node("flexdis_demo")
    statuses: list[dict] = []
    node.create_subscription(String, I.STATUS_TOPIC, lambda m: statuses.append(json.loads(m.data)), I.qos(50))
    clients = {name: node.create_client(Trigger, srv) for name, srv in
               (("reset", I.SIM_RESET_SERVICE), ("report", I.SIM_REPORT_SERVICE), ("start", I.START_SERVICE))}

    def call(name: str, timeout: float = 10.0):
        fut = clients[name].call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
        if not fut.done():
            raise TimeoutError(f"ros2 demo: no answer from {clients[name].srv_name} in {timeout:g} s")
        return fut.result()

    reports, timing, t_start = [], {"compute_ms": [], "period_ms": [], "round_trip_ms": []}, time.monotonic()
    try:
        for client in clients.values():
            if not client.wait_for_service(timeout_sec=startup_timeout):
                dead = [p.args[4] for p in procs if p.poll() is not None]
                raise TimeoutError(f"ros2 demo: service {client.srv_name} did not appear in {startup_timeout:g} s"
                                   + (f" ({', '.join(dead)} exited)" if dead else ""))
        horizon = 50
        for ep in range(episodes):
            call("reset")
            deadline = time.monotonic() + startup_timeout
            while True:  # the controller starts once it has fresh sensor data
                ans = call("start")
                if ans.success or time.monotonic() > deadline:
                    break
                rclpy.spin_once(node, timeout_sec=0.05)
            if not ans.success:
                raise TimeoutError(f"ros2 demo: the controller did not start: {ans.message}")
            statuses.clear()
            deadline = time.monotonic() + 3 * horizon / rate + 20.0
            while not any(s["state"] == "done" for s in statuses) and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            done = [s for s in statuses if s["state"] == "done"]
            if done:
                for key in timing:
                    timing[key] += done[-1]["timing"][key]
            reports.append(json.loads(call("report").message))
    finally:
        node.destroy_node()
        rclpy.shutdown()
        netns.stop_processes(procs)
        for h in handles:
            h.close()
    ro = _rollout(reports, horizon, scen.name)
    metrics = summarize(ro)
    metrics["max_force"] = float(ro.force.max())
    period = _percentiles(timing["period_ms"])
    return {"policy": str(policy), "scenario": scen.name, "scenario_text": scen.text(), "episodes": episodes,
            "env": "mujoco" if robot else "analytic", "shield": force_limit or None, "control_rate_hz": rate,
            "metrics": metrics, "loop": {"measured_rate_hz": 1e3 / period["p50"] if period["n"] else float("nan"),
                                         "period_ms": period, "compute_ms": _percentiles(timing["compute_ms"]),
                                         "round_trip_ms": _percentiles(timing["round_trip_ms"])},
            "wall_s": time.monotonic() - t_start,
            "elements": [{"k": r["k"], "phi_deg": r["phi_deg"], "success": r["success"]} for r in reports]}
