"""``flexdis ros2 {controller, sim, cell, demo}``: the ROS 2 nodes (extra ``[ros]``, docs/deployment.md).

The nodes' flags are ROS parameters: each one given becomes ``-p name:=value`` after any
``--ros-args`` (remaps, ``__ns``, ``-p``, ``--params-file``), which is passed to rclpy.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys

from flexdisassembly.cli.options import episodes_int, positive_int, scenario_arg
from flexdisassembly.envs.simulators import SIMULATORS
from flexdisassembly.io import atomic_write_json
from flexdisassembly.ros2 import topics as I
from flexdisassembly.ros2 import launch, netns, require_rclpy
from flexdisassembly.ros2 import params as P
from flexdisassembly.ros2.demo import check as check_demo
from flexdisassembly.ros2.demo import run_demo as demo
from flexdisassembly.ros2.policy_runtime import build_runtime

ROS_ARGS_HELP = "the rest goes to rclpy: -r from:=to, -r __ns:=/cell1, -p name:=value, --params-file FILE"


def seed_arg(text: str) -> int:
    """argparse type: the sim's first seed, in [0, SEED_MAX] (episode i uses seed + i)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed: {text!r} is not an integer; allowed: [0, {I.SEED_MAX}]") from None
    if not 0 <= value <= I.SEED_MAX:
        raise argparse.ArgumentTypeError(f"--seed: {value} is out of range; allowed: [0, {I.SEED_MAX}]")
    return value


def _controller_options(c, policy_required: bool) -> None:
    c.add_argument("--policy", required=policy_required, default=None,
                   help="run folder, pretrained:NAME, controller name, .npz or .onnx")
    c.add_argument("--force-limit", "--shield", type=float, default=None, dest="force_limit", metavar="NEWTONS",
                   help="force shield limit, N (600; 0 turns the shield off)")
    c.add_argument("--rate", type=float, default=None, help="control rate, Hz (20)")
    c.add_argument("--watchdog", type=float, default=None, help="hold when sensor data is older than this, s (0.25)")
    c.add_argument("--phi-deg", type=float, default=None, help="the element's direction, for ideal/deg45 only")


def _sim_options(m) -> None:
    m.add_argument("--sim", choices=SIMULATORS, default=None, help="the cell: analytic element or the MuJoCo iiwa 14")
    m.add_argument("--robot", action="store_true", help="the same as --sim mujoco")
    m.add_argument("--seed", type=seed_arg, default=None, help="seed of the first element (1,000,000: evaluate's)")


def register(sub) -> None:
    p = sub.add_parser("ros2", help="ROS 2 nodes: the policy controller, a simulated cell, and a demo over DDS")
    s = p.add_subparsers(dest="ros2_command", metavar="NODE")

    c = s.add_parser("controller", help="run a policy on a cell (lifecycle node): F/T + tool pose in, target out")
    _controller_options(c, policy_required=False)
    c.add_argument("--step-size", type=float, default=None, help="largest move per axis per step, m (0.05)")
    c.add_argument("--grasp-point", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="grasp point G in --frame, m (0.6 0 0.5)")
    c.add_argument("--frame", default=None, help="frame of poses and targets (world)")
    c.add_argument("--no-ack", action="store_true", help="act on the latest data at the rate (a real cell's driver)")
    c.add_argument("--activate", action="store_true", help="configure and activate at once (else: lifecycle services)")
    c.set_defaults(func=run_controller)

    m = s.add_parser("sim", help="a simulated cell (analytic element, or the MuJoCo iiwa 14) behind the same topics")
    m.add_argument("--scenario", type=scenario_arg, default=None, help="element scenario (S)")
    _sim_options(m)
    m.add_argument("--sensor-rate", type=float, default=None, help="F/T and pose publishing rate, Hz (100)")
    m.set_defaults(func=run_sim)

    e = s.add_parser("cell", help="the sim and an active controller, as a launch file would bring them up")
    e.add_argument("--scenario", type=scenario_arg, default=None, help="element scenario (S)")
    _controller_options(e, policy_required=True)
    _sim_options(e)
    e.add_argument("--params-file", default=str(launch.PARAMS_FILE), help="parameters YAML of both nodes (the shipped one)")
    e.set_defaults(func=run_cell)

    d = s.add_parser("demo", help="controller + sim as processes, N extractions over DDS, metrics as JSON")
    _controller_options(d, policy_required=True)
    d.add_argument("--scenario", type=scenario_arg, required=True, help="element scenario")
    _sim_options(d)
    d.add_argument("--episodes", type=episodes_int(), default=5, help="extractions per cell (5)")
    d.add_argument("--cells", type=positive_int("--cells"), default=1, help="cells side by side, /cell1, /cell2, ... (1)")
    d.add_argument("--json", default=None, help="write the metrics here")
    d.add_argument("--logs", default=None, help="write the nodes' logs to this folder")
    d.add_argument("--host-network", action="store_true",
                   help="use the host's network instead of a private loopback-only namespace")
    d.set_defaults(func=run_demo)
    p.set_defaults(func=lambda args: p.print_help() or 2)
    for q in (c, m, e):
        q.add_argument("--ros-args", nargs=argparse.REMAINDER, default=[], dest="ros_args", help=ROS_ARGS_HELP)


def _check(args) -> None:
    """The controller's flags against the parameter table's ranges (as the node's descriptors would)."""
    for flag, name in (("--force-limit", "force_limit"), ("--rate", "control_rate"), ("--watchdog", "watchdog_timeout"),
                       ("--step-size", "step_size")):
        value, spec = getattr(args, flag[2:].replace("-", "_"), None), P.BY_NAME[name]
        if value is not None and not (math.isfinite(value) and spec.lo <= value <= spec.hi):
            raise ValueError(f"{flag}: {value:g} is out of range; allowed: {spec.range_text()}")
    if getattr(args, "phi_deg", None) is not None and P.check("phi_deg", args.phi_deg):
        raise ValueError("--" + P.check("phi_deg", args.phi_deg).replace("_", "-", 1))


def _check_policy(args) -> None:
    """Build the policy once here: a bad one is one line before any node starts."""
    values = {s.name: s.default for s in P.CONTROLLER}
    values.update({k: v for k, v in _controller_params(args).items() if v is not None})
    build_runtime(values)


def _controller_params(args) -> dict:
    return {"policy": args.policy, "force_limit": args.force_limit, "control_rate": args.rate,
            "watchdog_timeout": args.watchdog, "phi_deg": args.phi_deg,
            "step_size": getattr(args, "step_size", None), "grasp_point": getattr(args, "grasp_point", None),
            "frame_id": getattr(args, "frame", None), "wait_for_ack": False if getattr(args, "no_ack", False) else None}


def _sim_params(args) -> dict:
    robot = True if args.robot or args.sim == "mujoco" else None
    return {"scenario": args.scenario.canonical() if args.scenario is not None else None, "robot": robot,
            "seed": args.seed, "sensor_rate": getattr(args, "sensor_rate", None)}


def run_controller(args) -> int:
    _check(args)
    if args.policy is not None:
        _check_policy(args)
    # lazy: rclpy (extra `ros`), imported by ros2.controller_node; a missing rclpy is one line (MissingPiece)
    from flexdisassembly.ros2.controller_node import spin

    return spin(list(args.ros_args) + P.ros_overrides(_controller_params(args)), activate=args.activate)


def run_sim(args) -> int:
    if args.sensor_rate is not None and not 0 < args.sensor_rate <= 2000:
        raise ValueError(f"--sensor-rate: {args.sensor_rate:g} is out of range; allowed: (0, 2000] Hz")
    # lazy: rclpy (extra `ros`), imported by ros2.sim; a missing rclpy is one line (MissingPiece)
    from flexdisassembly.ros2.sim import spin

    return spin(list(args.ros_args) + P.ros_overrides(_sim_params(args)))


def _flags(values: dict, names: dict[str, str]) -> list[str]:
    out = []
    for key, flag in names.items():
        value = values.get(key)
        if value is True:
            out.append(flag)
        elif value is not None and value is not False:
            out += [flag, str(value)]
    return out


def run_cell(args) -> int:
    """Sim + controller as two child processes (the controller activated), until Ctrl-C or SIGTERM."""
    _check(args)
    _check_policy(args)
    require_rclpy()
    sim = _flags({**_sim_params(args), "robot": args.robot or args.sim == "mujoco"},
                 {"scenario": "--scenario", "seed": "--seed", "robot": "--robot"})
    ctl = _flags(vars(args), {"policy": "--policy", "force_limit": "--force-limit", "rate": "--rate",
                              "watchdog": "--watchdog", "phi_deg": "--phi-deg"}) + ["--activate"]
    cmds = launch.cell_commands("", sim, ctl, args.params_file, args.ros_args)
    procs = [launch.start(cmd) for cmd in cmds.values()]
    try:
        while all(p.poll() is None for p in procs):
            try:
                procs[0].wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                pass
        failed = [name for name, p in zip(cmds, procs) if p.returncode not in (0, None)]
        return 1 if failed else 0
    finally:
        launch.stop(procs)


def run_demo(args) -> int:
    _check(args)
    require_rclpy()
    robot = args.robot or args.sim == "mujoco"
    if not args.host_network and not netns.inside():
        check_demo(args.policy, args.scenario, **_demo_settings(args))  # at once, before the namespace and the nodes
        # the same demo again, inside a fresh loopback-only network namespace; it dies with this process
        debug = ["--debug"] if args.debug else []
        cmd = netns.isolated_command([sys.executable, "-m", "flexdisassembly.cli.main", *debug, *_argv(args)])
        return launch.wait(launch.start(cmd, env=netns.isolated_env()))

    result = demo(args.policy, args.scenario.canonical(), args.episodes, robot=robot, seed=_or(args.seed, 1_000_000),
                  log_dir=args.logs, cells=args.cells, **_demo_settings(args))
    m, loop = result["metrics"], result["loop"]
    cells = f" in {args.cells} cells" if args.cells > 1 else ""
    print(f"ros2 demo: {args.policy} on {result['scenario']} ({result['env']}), {args.episodes} extractions{cells} over "
          f"DDS: success {m['success_rate']:.2f}, mean force {m['mean_force']:.1f} N, max force {m['max_force']:.1f} N, "
          f"loop {loop['measured_rate_hz']:.1f} Hz, compute p50/p99 {loop['compute_ms']['p50']:.2f}/"
          f"{loop['compute_ms']['p99']:.2f} ms, DDS round trip p50/p99 {loop['round_trip_ms']['p50']:.2f}/"
          f"{loop['round_trip_ms']['p99']:.2f} ms")
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def _or(value, default):
    return default if value is None else value


def _demo_settings(args) -> dict:
    d = P.BY_NAME
    return {"force_limit": _or(args.force_limit, d["force_limit"].default), "rate": _or(args.rate, d["control_rate"].default),
            "watchdog": _or(args.watchdog, d["watchdog_timeout"].default), "phi_deg": args.phi_deg}


def _argv(args) -> list[str]:
    out = ["ros2", "demo", "--scenario", args.scenario.canonical(), "--episodes", str(args.episodes),
           "--cells", str(args.cells)]
    out += _flags(vars(args), {"policy": "--policy", "force_limit": "--force-limit", "rate": "--rate",
                               "watchdog": "--watchdog", "phi_deg": "--phi-deg", "seed": "--seed", "json": "--json",
                               "logs": "--logs", "sim": "--sim", "robot": "--robot"})
    return out
