"""``flexdis ros2 {controller, sim, demo}``: the ROS 2 nodes (extra ``[ros]``, docs/deployment.md)."""

from __future__ import annotations

import sys

from flexdisassembly.cli.common import positive_int, scenario_arg
from flexdisassembly.io import atomic_write_json
from flexdisassembly.ros2 import netns, require_rclpy
from flexdisassembly.ros2.demo import run_demo as demo


def register(sub) -> None:
    p = sub.add_parser("ros2", help="ROS 2 nodes: the policy controller, a simulated cell, and a demo over DDS")
    s = p.add_subparsers(dest="ros2_command", metavar="NODE")

    c = s.add_parser("controller", help="run a policy on a cell: F/T + tool pose in, Cartesian target out")
    c.add_argument("--policy", required=True, help="run folder, pretrained:NAME, controller name, .npz or .onnx")
    c.add_argument("--force-limit", "--shield", type=float, default=600.0, dest="force_limit", metavar="NEWTONS",
                   help="force shield limit, N (600; 0 turns the shield off)")
    c.add_argument("--rate", type=float, default=20.0, help="control rate, Hz (20)")
    c.add_argument("--step-size", type=float, default=0.05, help="largest move per axis per step, m (0.05)")
    c.add_argument("--grasp-point", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="grasp point G in --frame, m (0.6 0 0.5)")
    c.add_argument("--frame", default=None, help="frame of poses and targets (world)")
    c.add_argument("--watchdog", type=float, default=0.25, help="hold when sensor data is older than this, s (0.25)")
    c.add_argument("--phi-deg", type=float, default=None, help="the element's direction, for ideal/deg45 only")
    c.add_argument("--no-ack", action="store_true", help="act on the latest data at the rate (a real cell's driver)")
    c.set_defaults(func=run_controller)

    m = s.add_parser("sim", help="a simulated cell (analytic element, or the MuJoCo iiwa 14) behind the same topics")
    m.add_argument("--scenario", type=scenario_arg, default=scenario_arg("S"), help="element scenario (S)")
    m.add_argument("--robot", action="store_true", help="the MuJoCo iiwa 14 with the element (extra mujoco)")
    m.add_argument("--seed", type=int, default=1_000_000, help="seed of the first element (evaluate's test seed)")
    m.add_argument("--sensor-rate", type=float, default=100.0, help="F/T and pose publishing rate, Hz (100)")
    m.set_defaults(func=run_sim)

    d = s.add_parser("demo", help="controller + sim as two processes, N extractions over DDS, metrics as JSON")
    d.add_argument("--policy", required=True, help="as for the controller")
    d.add_argument("--scenario", type=scenario_arg, required=True, help="element scenario")
    d.add_argument("--episodes", type=positive_int("--episodes"), default=5, help="extractions (5)")
    d.add_argument("--json", default=None, help="write the metrics here")
    d.add_argument("--robot", action="store_true", help="the MuJoCo iiwa 14 as the cell")
    d.add_argument("--force-limit", "--shield", type=float, default=600.0, dest="force_limit", metavar="NEWTONS",
                   help="controller's shield, N (600; 0: off)")
    d.add_argument("--rate", type=float, default=20.0, help="control rate, Hz (20)")
    d.add_argument("--seed", type=int, default=1_000_000, help="seed of the first element")
    d.add_argument("--phi-deg", type=float, default=None, help="for ideal/deg45 on a fixed-direction scenario")
    d.add_argument("--logs", default=None, help="write the nodes' logs to this folder")
    d.add_argument("--host-network", action="store_true",
                   help="use the host's network instead of a private loopback-only namespace")
    d.set_defaults(func=run_demo)
    p.set_defaults(func=lambda args: p.print_help() or 2)
    for q in (c, m, d):
        q.add_argument("--debug", action="store_true", help="show tracebacks")


def _check(args) -> None:
    import math

    if not (math.isfinite(args.force_limit) and args.force_limit >= 0):
        raise ValueError(f"--force-limit: {args.force_limit:g} is out of range; allowed: >= 0 N (0: shield off)")
    if not 0 < args.rate <= 1000:
        raise ValueError(f"--rate: {args.rate:g} is out of range; allowed: (0, 1000] Hz")


def run_controller(args) -> int:
    _check(args)
    # lazy: rclpy (extra `ros`), imported by ros2.controller; a missing rclpy is one line (MissingPiece)
    from flexdisassembly.ros2.controller import spin

    return spin(args.policy, force_limit=args.force_limit, control_rate=args.rate, step_size=args.step_size,
                grasp_point=args.grasp_point, frame_id=args.frame, watchdog_timeout=args.watchdog,
                phi_deg=args.phi_deg, wait_for_ack=not args.no_ack)


def run_sim(args) -> int:
    # lazy: rclpy (extra `ros`), imported by ros2.sim; a missing rclpy is one line (MissingPiece)
    from flexdisassembly.ros2.sim import spin

    if not 0 < args.sensor_rate <= 2000:
        raise ValueError(f"--sensor-rate: {args.sensor_rate} is out of range; allowed: (0, 2000] Hz")
    return spin(args.scenario.canonical(), robot=args.robot, seed=args.seed, sensor_rate=args.sensor_rate)


def run_demo(args) -> int:
    import subprocess

    _check(args)

    require_rclpy()
    if not args.host_network and not netns.inside():
        # the same demo again, inside a fresh loopback-only network namespace
        cmd = netns.isolated_command([sys.executable, "-m", "flexdisassembly.cli.main", *_argv(args)])
        return subprocess.run(cmd, env=netns.isolated_env()).returncode

    result = demo(args.policy, args.scenario.canonical(), args.episodes, robot=args.robot, force_limit=args.force_limit,
                  rate=args.rate, seed=args.seed, phi_deg=args.phi_deg, log_dir=args.logs)
    m, loop = result["metrics"], result["loop"]
    print(f"ros2 demo: {args.policy} on {result['scenario']} ({result['env']}), {args.episodes} extractions over DDS: "
          f"success {m['success_rate']:.2f}, mean force {m['mean_force']:.1f} N, max force {m['max_force']:.1f} N, "
          f"loop {loop['measured_rate_hz']:.1f} Hz, compute p50/p99 {loop['compute_ms']['p50']:.2f}/"
          f"{loop['compute_ms']['p99']:.2f} ms, DDS round trip p50/p99 {loop['round_trip_ms']['p50']:.2f}/"
          f"{loop['round_trip_ms']['p99']:.2f} ms")
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def _argv(args) -> list[str]:
    out = ["ros2", "demo", "--policy", args.policy, "--scenario", args.scenario.canonical(), "--episodes", str(args.episodes),
           "--force-limit", str(args.force_limit), "--rate", str(args.rate), "--seed", str(args.seed)]
    for flag, value in (("--json", args.json), ("--phi-deg", args.phi_deg), ("--logs", args.logs)):
        if value is not None:
            out += [flag, str(value)]
    return out + (["--robot"] if args.robot else [])
