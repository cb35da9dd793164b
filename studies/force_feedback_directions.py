"""``force_feedback`` over every direction the task admits (phi in [-90, 90] deg).

Runs ``flexdis baseline force_feedback`` on a grid of fixed elements, k in {10, 50,
200, 1000, 1500} N/m and phi from -90 to 90 deg (every 5 deg, every degree from 85 to
90 on both sides, both edges exactly), 100 test episodes each, and reports the worst
success and force / ideal per k, plus a figure. ``--noise-rel 0.02`` also runs the
grid with relative force-sensor noise (the controller reads ``F (1 + 0.02 n)``,
:class:`flexdisassembly.evaluation.noise.RelativeForceNoise`; the CLI's ``--force-noise``
is absolute), in-process with the same test seeds.

    python studies/force_feedback_directions.py --json RUNS/ff_directions.json \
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


def measure_noisy(rel: float, episodes: int) -> dict:
    from flexdisassembly.baselines.controllers import make_controller
    from flexdisassembly.evaluation.evaluate import evaluate_policy
    from flexdisassembly.evaluation.noise import RelativeForceNoise
    from flexdisassembly.task import TaskConfig

    cfg = TaskConfig()
    return {f"k={k},phi={phi}": evaluate_policy(RelativeForceNoise(make_controller("force_feedback", cfg), rel, seed=7),
                                                 f"k={k},phi={phi}", episodes, config=cfg)[0]
            for k in KS for phi in PHIS}


def figure(path: Path, res: dict, noisy: dict | None = None, rel: float = 0.0) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6))
    for i, k in enumerate(KS):
        s = [res[f"k={k},phi={p}"]["success_rate"] for p in PHIS]
        r = [res[f"k={k},phi={p}"]["force_ratio_ideal"] for p in PHIS]
        a1.plot(PHIS, s, marker=".", color=f"C{i}", label=f"k = {k} N/m")
        a2.plot(PHIS, r, marker=".", color=f"C{i}", label=f"k = {k} N/m")
        if noisy:
            a1.plot(PHIS, [noisy[f"k={k},phi={p}"]["success_rate"] for p in PHIS], ls="--", color=f"C{i}", lw=1)
    if noisy:
        a1.plot([], [], ls="--", color="k", lw=1, label=f"{rel:.0%} force noise")
        a1.legend(fontsize=8, loc="lower center")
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


def section(res: dict, script: str, command: str, wall: float, episodes: int, noisy: dict | None = None,
            rel: float = 0.0) -> str:
    lines = [BEGIN, f"`{script}` runs `{command}` ({len(res)} elements, {episodes} episodes each, {wall:.0f} s):", "",
             "| k (N/m) | worst success (phi) | mean success | force / ideal: phi = 0 | worst force / ideal (phi) | at phi = -90 / +90 "
             + (f"| {rel:.0%} noise: worst success (phi) | {rel:.0%} noise: worst success, abs(phi) <= 30 |" if noisy else "|"),
             "|---|---|---|---|---|---|" + ("---|---|" if noisy else "")]
    for k in KS:
        rows = {p: res[f"k={k},phi={p}"] for p in PHIS}
        s = {p: m["success_rate"] for p, m in rows.items()}
        r = {p: m["force_ratio_ideal"] for p, m in rows.items()}
        ws = min(s, key=lambda p: (s[p], -abs(p)))
        wr = max(r, key=r.get)
        row = (f"| {k} | {s[ws]:.2f} ({ws:+d}) | {np.mean(list(s.values())):.3f} | {r[0]:.2f} | {r[wr]:.2f} ({wr:+d}) "
               f"| {r[-90]:.2f} / {r[90]:.2f} |")
        if noisy:
            sn = {p: noisy[f"k={k},phi={p}"]["success_rate"] for p in PHIS}
            wn = min(sn, key=lambda p: (sn[p], -abs(p)))
            wo = min(sn[p] for p in PHIS if abs(p) <= 30)
            row += f" {sn[wn]:.2f} ({wn:+d}) | {wo:.2f} |"
        lines.append(row)
    lines.append(END)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", required=True, help="where flexdis baseline writes the per-element metrics")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--figure", default=None)
    ap.add_argument("--doc", default=None, help="(re)write the marked section of this Markdown file")
    ap.add_argument("--noise-rel", type=float, default=0.0, help="also run the grid with this relative force noise")
    ap.add_argument("extra", nargs="*", help="more flexdis baseline options after --, e.g. -- --force-noise 0.5")
    args = ap.parse_args()
    res, command, wall = measure(Path(args.json), args.episodes, args.extra)
    failed = {n: m["success_rate"] for n, m in res.items() if m["success_rate"] < 1.0}
    print(f"{len(res)} elements, {len(failed)} below success 1.00: {failed}")
    noisy = measure_noisy(args.noise_rel, args.episodes) if args.noise_rel > 0 else None
    if noisy:
        bad = {n: m["success_rate"] for n, m in noisy.items() if m["success_rate"] < 1.0}
        print(f"with {args.noise_rel:.0%} relative force noise, {len(bad)} below 1.00: {bad}")
    if args.figure:
        figure(Path(args.figure), res, noisy, args.noise_rel)
        print(f"wrote {args.figure}")
    if args.doc:
        from flexdisassembly.io import write_marked_block

        doc = Path(args.doc)
        script = (f"python studies/force_feedback_directions.py --json RUNS/ff_directions.json --episodes {args.episodes}"
                  + (f" --noise-rel {args.noise_rel:g}" if noisy else "")
                  + (f" --figure {args.figure}" if args.figure else "") + f" --doc {args.doc}")
        try:
            write_marked_block(doc, BEGIN, END, section(res, script, command, wall, args.episodes, noisy, args.noise_rel))
        except ValueError as exc:
            raise SystemExit(f"--doc: {exc}") from None
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
