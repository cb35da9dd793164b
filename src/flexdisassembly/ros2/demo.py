"""``flexdis ros2 demo``: the controller and the simulated cell as two processes, N
extractions over DDS, and the metrics of ``flexdis evaluate`` plus the loop timing; with
``cells`` > 1, that many cells side by side in their own namespaces.

The demo process is the operator (:mod:`~flexdisassembly.ros2.supervisor`): it configures
and activates each controller through its lifecycle services; for each episode it resets
the sim (the next element), starts the controller, waits for the controller's ``done``
status, and asks the sim for the episode's trace. The traces become a
:class:`~flexdisassembly.evaluation.rollout.Rollout`, so success, force and steps are
computed by the same :func:`~flexdisassembly.evaluation.metrics.summarize` as ``evaluate``.
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.deployment.policy import PRIVILEGED
from flexdisassembly.evaluation.metrics import summarize
from flexdisassembly.evaluation.rollout import Rollout, _allocate
from flexdisassembly.ros2 import launch
from flexdisassembly.ros2 import params as P
from flexdisassembly.ros2 import init, require_rclpy
from flexdisassembly.ros2.policy_runtime import build_runtime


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


def check(policy: str, scen: scenarios.Scenario, phi_deg: float | None, force_limit: float, rate: float,
          watchdog: float) -> float | None:
    """Build the controller's policy once, here: a bad one is one line before any node starts.
    Returns the direction the privileged controllers are told (the scenario's, if fixed)."""
    if str(policy) in PRIVILEGED and phi_deg is None:
        if not scen.phi_deg.fixed:
            raise ValueError(f"--phi-deg: {policy} is privileged; on a scenario with a range of directions "
                             f"({scen.canonical()}) it cannot be told the element's direction over ROS")
        phi_deg = scen.phi_deg.lo  # the door model's direction, as a real cell would be told
    values = {s.name: s.default for s in P.CONTROLLER}
    values.update(policy=str(policy), force_limit=float(force_limit), control_rate=float(rate),
                  watchdog_timeout=float(watchdog), phi_deg=float("nan") if phi_deg is None else float(phi_deg))
    build_runtime(values)
    return phi_deg


def run_demo(policy: str, scenario: str, episodes: int, *, robot: bool = False, force_limit: float = 600.0,
             rate: float = 20.0, seed: int = 1_000_000, watchdog: float = 0.25, phi_deg: float | None = None,
             startup_timeout: float = 60.0, log_dir: str | Path | None = None, cells: int = 1) -> dict[str, Any]:
    """Run the demo here (the caller provides the network namespace) and return its metrics.

    ``cells`` > 1: that many cells side by side, each a sim and a controller in its own
    namespace (``/cell1``, ``/cell2``, ...), each running ``episodes`` extractions at once."""
    scen = scenarios.parse(scenario)
    phi_deg = check(policy, scen, phi_deg, force_limit, rate, watchdog)
    require_rclpy()
    with tempfile.TemporaryDirectory(prefix="flexdis-ros2-") as tmp:
        logs = Path(log_dir) if log_dir else Path(tmp)
        logs.mkdir(parents=True, exist_ok=True)
        namespaces = [""] if cells == 1 else [f"/cell{i + 1}" for i in range(cells)]
        sim = ["--scenario", scen.canonical(), "--seed", str(seed)] + (["--robot"] if robot else [])
        ctl = ["--policy", str(policy), "--force-limit", str(float(force_limit)), "--rate", str(float(rate)),
               "--watchdog", str(float(watchdog))] + ([] if phi_deg is None else ["--phi-deg", str(float(phi_deg))])
        t_start = time.monotonic()
        per_cell = _run_cells(namespaces, sim, ctl, logs, episodes, rate, startup_timeout)
    horizon = int(P.BY_NAME["horizon"].default)
    reports = [r for cell in per_cell for r, _ in cell]
    timing: dict[str, list[float]] = {"compute_ms": [], "period_ms": [], "round_trip_ms": []}
    for cell in per_cell:
        for _, done in cell:
            for key in timing:
                timing[key] += (done or {}).get("timing", {}).get(key, [])
    ro = _rollout(reports, horizon, scen.name)
    metrics = summarize(ro)
    metrics["max_force"] = float(ro.force.max())
    period = _percentiles(timing["period_ms"])
    return {"policy": str(policy), "scenario": scen.name, "scenario_text": scen.canonical(), "episodes": episodes,
            "cells": [ns or "/" for ns in namespaces],
            "per_cell_success": [float(np.mean([bool(r["success"]) and bool(r["done"]) for r, _ in c])) for c in per_cell],
            "env": "mujoco" if robot else "analytic", "shield": force_limit or None, "control_rate_hz": rate,
            "metrics": metrics, "loop": {"measured_rate_hz": 1e3 / period["p50"] if period["n"] else float("nan"),
                                         "period_ms": period, "compute_ms": _percentiles(timing["compute_ms"]),
                                         "round_trip_ms": _percentiles(timing["round_trip_ms"])},
            "wall_s": time.monotonic() - t_start,
            "elements": [{"k": r["k"], "phi_deg": r["phi_deg"], "success": r["success"]} for r in reports]}


def _run_cells(namespaces: list[str], sim: list[str], ctl: list[str], logs: Path, episodes: int, rate: float,
               startup_timeout: float) -> list[list[tuple[dict, dict | None]]]:
    """Start every cell's nodes, run each cell's episodes in its own thread, stop everything."""
    rclpy = require_rclpy()
    from rclpy.executors import SingleThreadedExecutor

    # lazy: rclpy (extra `ros`), imported by ros2.supervisor
    from flexdisassembly.ros2.supervisor import CellClient

    procs, handles, executor, spinner = [], [], None, None
    try:
        cells = []
        for ns in namespaces:
            cmds = launch.cell_commands(ns, sim, ctl)
            mine, files = {}, {}
            for name, cmd in cmds.items():
                files[name] = logs / f"{name}{ns.replace('/', '-')}.log"
                handles.append(open(files[name], "w"))  # noqa: SIM115 (closed in the finally below)
                mine[name] = launch.start(cmd, handles[-1])
                procs.append(mine[name])
            cells.append((ns, mine, files))
        init()  # no rclpy signal handlers: Ctrl-C and SIGTERM unwind this thread to the finally below
        node = rclpy.create_node("flexdis_demo")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        clients = [CellClient(node, ns, mine, files) for ns, mine, files in cells]
        results: list[Any] = [None] * len(clients)

        def work(i: int) -> None:
            try:
                clients[i].bring_up(startup_timeout)
                results[i] = [clients[i].episode(P.BY_NAME["horizon"].default, rate, startup_timeout)
                              for _ in range(episodes)]
            except BaseException as exc:  # re-raised in the main thread below
                results[i] = exc

        threads = [threading.Thread(target=work, args=(i,), daemon=True) for i in range(len(clients))]
        for t in threads:
            t.start()
        for t in threads:
            while t.is_alive():
                t.join(0.1)
        for r in results:
            if isinstance(r, BaseException):
                raise r
        return results
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if spinner is not None:  # rclpy torn down under a spinning thread aborts the process
            spinner.join(timeout=5.0)
        if rclpy.ok():
            rclpy.shutdown()
        launch.stop(procs)
        for h in handles:
            h.close()
