"""Remove the seal of a door with several local planners on both seal models and write the
"Refrigerator door: hybrid planning" section of docs/results.md.

    python studies/door_results.py --door refrigerator --planners force_feedback,ideal \\
        --agent RUN_DIR [--agent RUN_DIR ...] --json-dir DIR --frames docs/figures/door_strip.png \\
        --film RUN_DIR:deformable --out docs/results.md

Each (local planner, seal model) pair is one ``flexdis disassemble`` run (same code, in
process); its JSON goes to ``--json-dir``. Any run folder works as ``--agent``, so the
section can be regenerated with the project's final agent.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from flexdisassembly.io import write_markdown_section

HEADING = "## Refrigerator door: hybrid planning"


def describe(planner: str) -> str:
    p = Path(planner)
    if not p.is_dir():
        return planner
    from flexdisassembly.agents.run_config import RunConfig

    rc = RunConfig.load(p)
    return f"{rc.algo} ({rc.backend}) trained on {rc.scenario.canonical()}, {rc.steps:,} steps, seed {rc.seed} (`{p}`)"


def label(planner: str) -> str:
    p = Path(planner)
    if not p.is_dir():
        return planner
    from flexdisassembly.agents.run_config import RunConfig

    rc = RunConfig.load(p)
    return f"{rc.algo} {rc.scenario.canonical()} ({p.name})"


def section(config, runs, command: str, note: str, frames: str | None) -> str:
    n = len(runs[0][2].points)
    out = [HEADING, "", f"`{command}`", ""]
    if note:
        out += [note, ""]
    out += [f"Door `{config.name}` ({config.door.width:g} m x {config.door.length:g} m, {n} grasp points: straight runs "
            f"k {config.seal.straight.k:g} N/m, phi {config.seal.straight.phi_deg:+g} deg; corners k "
            f"{config.seal.corner.k:g} N/m, phi {config.seal.corner.phi_deg:+g} deg; docs/planning.md). Local "
            "planners:", ""]
    for planner in dict.fromkeys(r[0] for r in runs):
        out.append(f"- `{label(planner)}`: {describe(planner)}")
    out += ["", "Forces are the tared F/T sensor's: *peak* over the 20 ms controller ticks while the gripper held the "
            "seal, *mean* over the 0.2 s control steps the local planner saw (all attempts). Times are simulated. "
            "Removed: analytic seal, the point's extraction succeeded (the task's success window); deformable seal, the "
            "point's attachment let go (fraction = attachments released / attachments).", "",
            "| local planner | seal | points removed | fraction of seal removed | skipped | regrasps | peak force (N) | "
            "mean force (N) | total time (s) | wall time (s) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for planner, seal, res, wall in runs:
        skipped = [p.index for p in res.points if p.status == "skipped"]
        out.append(f"| {label(planner)} | {seal} | {res.points_removed}/{n} | {res.fraction_removed:.3f} | "
                   f"{len(skipped)}{' (' + ', '.join(map(str, skipped)) + ')' if skipped else ''} | "
                   f"{sum(p.retries for p in res.points)} | {res.peak_force:.1f} | {res.mean_force:.1f} | "
                   f"{res.total_time_s:.1f} | {wall:.0f} |")
    for seal in dict.fromkeys(r[1] for r in runs):
        these = [r for r in runs if r[1] == seal]
        out += ["", f"Per grasp point, {seal} seal (outcome: x extracted, f already free, - skipped; "
                "peak / mean force in N; time in s from the start of the approach to the end of the retreat; "
                "r: regrasps):", ""]
        head = "| point | kind | " + " | ".join(label(r[0]) for r in these) + " |"
        out += [head, "| --- | --- | " + " | ".join("---" for _ in these) + " |"]
        for i in range(n):
            cells = []
            for _, _, res, _ in these:
                p = res.points[i]
                mark = {"extracted": "x", "already_free": "f", "skipped": "-"}[p.status]
                cells.append(f"{mark} {p.peak_force:.0f} / {p.mean_force:.0f}, {p.time_s:.1f} s"
                             + (f", r{p.retries}" if p.retries else ""))
            p0 = these[0][2].points[i]
            out.append(f"| {i} | {p0.kind} | " + " | ".join(cells) + " |")
    if frames:
        out += ["", f"![frames of the run]({frames})", ""]
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--door", default="refrigerator")
    ap.add_argument("--planners", default="force_feedback,ideal", help="scripted controllers, comma separated")
    ap.add_argument("--agent", action="append", default=[], help="a trained run folder (repeatable)")
    ap.add_argument("--seals", default="analytic,deformable")
    ap.add_argument("--json-dir", default=None, help="write each run's JSON here")
    ap.add_argument("--film", default=None, help="PLANNER:SEAL of the run to film (frames strip / video)")
    ap.add_argument("--frames", default=None, help="frame strip PNG of the filmed run")
    ap.add_argument("--video", default=None, help="video (.mp4/.gif) of the filmed run")
    ap.add_argument("--camera", default="overview")
    ap.add_argument("--note", default="", help="a paragraph put under the command line")
    ap.add_argument("--out", default=None, help="Markdown file whose door section is (re)written")
    ap.add_argument("--reuse", action="store_true",
                    help="take a run from its JSON in --json-dir if it is there (same door config) instead of "
                         "rerunning (the filmed run too if its --frames/--video files are there)")
    args = ap.parse_args()

    from flexdisassembly.io import atomic_write_json
    from flexdisassembly.planning.disassembly import disassemble
    from flexdisassembly.planning.door_files import load_door

    config = load_door(args.door)
    planners = [p for p in args.planners.split(",") if p] + list(args.agent)
    seals = [s for s in args.seals.split(",") if s]
    runs = []
    for planner in planners:
        for seal in seals:
            film = args.film is not None and args.film == f"{planner}:{seal}"
            path = Path(args.json_dir) / f"{Path(planner).name}_{seal}.json" if args.json_dir else None
            have_film = not film or ((not args.frames or Path(args.frames).is_file())
                                     and (not args.video or Path(args.video).is_file()))
            if args.reuse and path is not None and path.is_file() and have_film:
                from flexdisassembly.io import read_json
                from flexdisassembly.planning.disassembly import DoorResult

                data = read_json(path)
                if data.get("config") == config.to_dict():
                    runs.append((planner, seal, DoorResult.from_dict(data), float(data.get("wall_s", float("nan")))))
                    print(f"{label(planner)} / {seal}: reused {path}", flush=True)
                    continue
            render = {"width": 640, "height": 480, "camera": args.camera, "every": 10} if film else None
            t0 = time.time()
            res, cell = disassemble(config, planner, seal, render=render)
            wall = time.time() - t0
            print(f"{label(planner)} / {seal}: removed {res.points_removed}/{len(res.points)}, fraction "
                  f"{res.fraction_removed:.3f}, peak {res.peak_force:.1f} N, {res.total_time_s:.1f} s simulated, "
                  f"{wall:.0f} s wall", flush=True)
            if path is not None:
                data = res.to_dict()
                data["config"] = config.to_dict()
                data["wall_s"] = wall
                atomic_write_json(path, data)
            if film:
                if args.frames:
                    from flexdisassembly.planning.frame_strip import frame_strip

                    frame_strip(cell.frames, args.frames)
                    print(f"wrote {args.frames}", file=sys.stderr)
                if args.video:
                    from flexdisassembly.robot.video import write_video

                    write_video(args.video, cell.frames, 20.0)
                    print(f"wrote {args.video} ({len(cell.frames)} frames)", file=sys.stderr)
            cell.close()
            runs.append((planner, seal, res, wall))
    argv = list(sys.argv[1:])
    if "--note" in argv:  # the note is printed below the command, not inside it
        argv[argv.index("--note") + 1] = "<the paragraph below>"
    command = "python studies/door_results.py " + " ".join(a if " " not in a else repr(a) for a in argv)
    frames_rel = None
    if args.frames and args.out:
        import os

        frames_rel = os.path.relpath(args.frames, Path(args.out).parent)
    text = section(config, runs, command.strip(), args.note, frames_rel)
    print(text)
    if args.out:
        write_markdown_section(args.out, HEADING, text)
        print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
