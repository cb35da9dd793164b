"""``flexdis disassemble``: remove the whole seal of a door, grasp point by grasp point."""

from __future__ import annotations

import sys
from pathlib import Path

from flexdisassembly.baselines.controllers import CONTROLLERS
from flexdisassembly.cli.options import pixels, print_table
from flexdisassembly.cli.shield_option import add_shield_option
from flexdisassembly.extras import require, require_gl
from flexdisassembly.io import atomic_write_json
from flexdisassembly.planning.cell import TICK
from flexdisassembly.planning.disassembly import disassemble
from flexdisassembly.planning.door_files import load_door
from flexdisassembly.planning.grasp import grasp_points
from flexdisassembly.planning.global_planner import PlanningError
from flexdisassembly.planning.local_planner import make_local_planner
from flexdisassembly.planning.frame_strip import frame_strip
from flexdisassembly.progress import Progress
from flexdisassembly.robot.video import write_video
from flexdisassembly.safety import ForceShield, for_simulator
from flexdisassembly.task import TaskConfig

VIDEO_SUFFIXES = (".mp4", ".gif")


def register(sub) -> None:
    p = sub.add_parser("disassemble", help="remove a door's seal with the hybrid planner (global + local + manager)")
    p.add_argument("--door", default=None,
                   help="door config YAML or a shipped door name (default: the shipped refrigerator door; shipped: refrigerator, small)")
    p.add_argument("--local-planner", required=True, dest="local_planner", metavar="RUN_DIR|pretrained:NAME|CONTROLLER",
                   help=f"a trained run folder (either agent backend), pretrained:NAME or a scripted controller ({', '.join(CONTROLLERS)})")
    p.add_argument("--seal", choices=("analytic", "deformable"), default="analytic",
                   help="force source: the paper's analytic model, or the simulated peeling seal (analytic)")
    p.add_argument("--video", default=None, help="film the run: .mp4 or .gif")
    p.add_argument("--frames", default=None, help="also save a strip of frames of the run (.png)")
    p.add_argument("--json", default=None, help="write the results (per point and for the door) to this JSON file")
    p.add_argument("--camera", choices=("overview", "top"), default="overview", help="video camera (overview)")
    p.add_argument("--width", type=pixels("--width"), default=640, help="video width, pixels (640)")
    p.add_argument("--height", type=pixels("--height"), default=480, help="video height, pixels (480)")
    p.add_argument("--speed", type=float, default=4.0,
                   help="video playback speed over simulated time (4: one frame every 0.2 s simulated, at 20 fps)")

    add_shield_option(p)
    p.add_argument("--no-progress", "--quiet", action="store_true", dest="no_progress",
                   help="no progress output (bar on a terminal, a line per point otherwise)")
    p.set_defaults(func=run)


def _check_args(args) -> None:
    if args.video and Path(args.video).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--video: {args.video!r} has suffix {Path(args.video).suffix!r}; allowed: {', '.join(VIDEO_SUFFIXES)}")
    if args.frames and Path(args.frames).suffix.lower() != ".png":
        raise ValueError(f"--frames: {args.frames!r} must end in .png")
    if not 0.25 <= args.speed <= 50:
        raise ValueError(f"--speed: {args.speed} is out of range; allowed: [0.25, 50]")
    for name in ("width", "height"):
        v = getattr(args, name)
        if not 16 <= v <= 4096:
            raise ValueError(f"--{name}: {v} is out of range; allowed: [16, 4096]")


def run(args) -> int:
    _check_args(args)
    _require_pieces(args)
    config = load_door(args.door)
    n = len(grasp_points(config))
    render = None
    if args.video or args.frames:
        every = max(1, int(round(args.speed / 20.0 / TICK)))
        render = {"width": args.width, "height": args.height, "camera": args.camera, "every": every}
    label = f"{config.name} door, {args.seal} seal, {Path(args.local_planner).name}"
    # one reporter, as every long command: a bar on a terminal, else a line per point
    # with the rate and the time left
    progress = Progress(label, n, unit="points", every_s=0.0, enabled=not args.no_progress)

    def done(rec) -> None:
        progress.advance(1, last=f"point {rec.index} {rec.status}" + (f" ({rec.reason})" if rec.reason else ""))

    try:
        result, cell = disassemble(config, _local_planner(args, config), args.seal, render=render, on_point_done=done)
    except PlanningError as exc:
        if args.debug:
            raise
        print(f"flexdis disassemble: error: no plan for door {config.name!r}: {exc}", file=sys.stderr)
        return 2
    finally:
        progress.close()
    _print_results(args, config, result, n)
    _write_outputs(args, config, result, cell)
    if result.points_removed < n:
        # The door is not done: a script running this must be able to tell (results above are kept).
        print(f"flexdis disassemble: {n - result.points_removed} of {n} grasp points not removed", file=sys.stderr)
        return 1
    return 0


def _require_pieces(args) -> None:
    """MuJoCo, and for a video or frames the video extra and an OpenGL context: one line each if missing."""
    require("mujoco", "flexdis disassemble (the robot cell)")
    if args.video or args.frames:
        require("video")
        if args.video and args.video.lower().endswith(".mp4"):
            require("mp4")
        require_gl()


def _local_planner(args, config):
    """``--local-planner`` as given, or with ``--shield`` the planner built here with the
    force shield around its policy (its task: the door's horizon)."""
    if args.shield is None:
        return args.local_planner
    shield_task = TaskConfig(horizon=config.process.horizon)
    local = make_local_planner(args.local_planner, shield_task)
    local.policy = ForceShield(local.policy, args.shield, shield_task, margin=for_simulator("mujoco", shield_task))
    return local


def _print_results(args, config, result, n: int) -> None:
    """The per-point table, the door's table and a line per skipped point."""
    rows = [[p.index, p.kind, f"{p.k:g}", f"{p.phi_deg:+g}", p.station, p.status, "yes" if p.success else "no",
             p.retries, p.peak_force, p.mean_force, p.extraction_time_s, p.time_s, p.robot] for p in result.points]
    print_table(f"{config.name} door, {args.seal} seal, local planner {result.local_planner}: per grasp point",
                ["point", "kind", "k", "phi", "station", "outcome", "success", "retries", "peak F (N)", "mean F (N)",
                 "extraction (s)", "time (s)", "robot"], rows)
    door_rows = [["points removed", f"{result.points_removed}/{n}"],
                 ["points the arm cannot hold (robot map, not scored)", str(result.points_infeasible)],
                 ["fraction of seal removed", f"{result.fraction_removed:.3f}"]]
    if result.attachments_total is not None:
        door_rows.append(["attachments left", f"{result.attachments_left}/{result.attachments_total}"])
    door_rows += [["total time (s, simulated)", f"{result.total_time_s:.1f}"], ["peak force (N)", f"{result.peak_force:.1f}"],
                  ["mean force (N)", f"{result.mean_force:.1f}"], ["stations", str(len(result.stations))]]
    print_table("door", ["", "value"], door_rows)
    for p in result.points:
        if p.status == "skipped":
            print(f"skipped point {p.index}: {p.reason}")


def _write_outputs(args, config, result, cell) -> None:
    """``--json``, ``--video`` and ``--frames``; the cell is closed in any case."""
    if args.json:
        data = result.to_dict()
        data["command"] = " ".join(["flexdis"] + sys.argv[1:]) if sys.argv and sys.argv[0].endswith("flexdis") else None
        data["config"] = config.to_dict()
        atomic_write_json(args.json, data)
        print(f"wrote {args.json}")
    try:
        if args.video:
            write_video(args.video, cell.frames, 20.0)
            print(f"wrote {args.video} ({len(cell.frames)} frames)")
        if args.frames:
            frame_strip(cell.frames, args.frames)
            print(f"wrote {args.frames}")
    finally:
        cell.close()
