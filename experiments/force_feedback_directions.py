"""``force_feedback`` over every direction the task admits (phi in [-90, 90] deg).

Runs ``flexdis baseline force_feedback`` on a grid of fixed elements, k in {10, 50,
200, 1000, 1500} N/m and phi from -90 to 90 deg (every 5 deg, every degree from 85 to
90 on both sides, both edges exactly), 100 test episodes each, and reports the worst
success and force / ideal per k, plus a figure.

    python experiments/force_feedback_directions.py --json RUNS/ff_directions.json \
        --figure docs/figures/force_feedback_directions.png --doc docs/evaluation.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from flexdisassembly.cli.main import main as flexdis
from flexdisassembly.io import read_json

BEGIN, END = "<!-- ff_directions:begin -->", "<!-- ff_directions:end -->"
KS = (10, 50, 200, 1000, 1500)
PHIS = tuple(sorted(set(range(-90, 91, 5)) | set(range(-90, -84)) | set(range(85, 91))))


def measure(json_path: Path, episodes: int, extra: list[str]) -> tuple[dict, str, float]:
    argv = ["baseline", "force_feedback", "--episodes", str(episodes), "--json", str(json_path), *extra]
    for k in KS:
        for phi in PHIS:
            argv += ["--scenario", f"k={k},phi={phi}"]
    t0 = time.perf_counter()
    if flexdis(argv) != 0:
        raise SystemExit("flexdis baseline failed")
    wall = time.perf_counter() - t0
    grid_text = "--scenario k=K,phi=PHI for every K, PHI of the grid"
    return read_json(json_path)["scenarios"], f"flexdis baseline force_feedback --episodes {episodes} {' '.join(extra)} {grid_text}".replace("  ", " "), wall


def figure(path: Path, res: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6))
    for k in KS:
        s = [res[f"k={k},phi={p}"]["success_rate"] for p in PHIS]
        r = [res[f"k={k},phi={p}"]["force_ratio_ideal"] for p in PHIS]
        a1.plot(PHIS, s, marker=".", label=f"k = {k} N/m")
        a2.plot(PHIS, r, marker=".", label=f"k = {k} N/m")
    a1.set_ylim(-0.05, 1.05)
    a1.set_xlabel("phi (deg)")
    a1.set_ylabel("success")
    a2.set_xlabel("phi (deg)")
    a2.set_ylabel("force / ideal")
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.axvspan(-30, 30, color="0.9", zorder=0)
        a.set_xticks(range(-90, 91, 30))
    fig.suptitle("force_feedback on fixed elements over the admitted directions (grey: the O range of phi)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section(res: dict, script: str, command: str, wall: float, episodes: int) -> str:
    lines = [BEGIN, f"`{script}` runs `{command}` ({len(res)} elements, {episodes} episodes each, {wall:.0f} s):", "",
             "| k (N/m) | worst success (phi) | mean success | force / ideal: phi = 0 | worst force / ideal (phi) | at phi = -90 / +90 |",
             "|---|---|---|---|---|---|"]
    for k in KS:
        rows = {p: res[f"k={k},phi={p}"] for p in PHIS}
        s = {p: m["success_rate"] for p, m in rows.items()}
        r = {p: m["force_ratio_ideal"] for p, m in rows.items()}
        ws = min(s, key=lambda p: (s[p], -abs(p)))
        wr = max(r, key=r.get)
        lines.append(f"| {k} | {s[ws]:.2f} ({ws:+d}) | {np.mean(list(s.values())):.3f} | {r[0]:.2f} | {r[wr]:.2f} ({wr:+d}) "
                     f"| {r[-90]:.2f} / {r[90]:.2f} |")
    lines.append(END)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", required=True, help="where flexdis baseline writes the per-element metrics")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--figure", default=None)
    ap.add_argument("--doc", default=None, help="(re)write the marked section of this Markdown file")
    ap.add_argument("extra", nargs="*", help="more flexdis baseline options after --, e.g. -- --force-noise 0.5")
    args = ap.parse_args()
    res, command, wall = measure(Path(args.json), args.episodes, args.extra)
    failed = {n: m["success_rate"] for n, m in res.items() if m["success_rate"] < 1.0}
    print(f"{len(res)} elements, {len(failed)} below success 1.00: {failed}")
    if args.figure:
        figure(Path(args.figure), res)
        print(f"wrote {args.figure}")
    if args.doc:
        from flexdisassembly.io import atomic_write_text

        doc = Path(args.doc)
        text = doc.read_text()
        if BEGIN not in text or END not in text:
            raise SystemExit(f"--doc: {doc} has no {BEGIN} ... {END} markers")
        head, rest = text.split(BEGIN, 1)
        script = (f"python experiments/force_feedback_directions.py --json RUNS/ff_directions.json --episodes {args.episodes}"
                  + (f" --figure {args.figure}" if args.figure else "") + f" --doc {args.doc}")
        atomic_write_text(doc, head + section(res, script, command, wall, args.episodes) + rest.split(END, 1)[1])
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
