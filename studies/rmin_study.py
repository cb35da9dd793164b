"""Choose R_min by measurement (issue: adaptive-reward normalisation).

Trains every algorithm on SS and OO under each R_min strategy (same seeds, same
budget) and scores all of them with one yardstick (adaptive reward, symmetric R_min),
so success rates and mean rewards compare across strategies.

    python studies/rmin_study.py --out runs/rmin --seeds 3 --steps 100000 --workers 2

Writes OUT/rmin_study.md and OUT/rmin_study.json; resumable (finished runs are kept).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flexdisassembly.experiments.executors import make_executor
from flexdisassembly.experiments.sweep import Sweep, Variant, write_results
from flexdisassembly.rewards import R_MIN_STRATEGIES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--algos", default="sac,ddpg,ppo")
    ap.add_argument("--backend", default="sb3")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    sweep = Sweep(
        out=Path(args.out), variants=[Variant(f"rmin_{s}", task={"r_min": s}) for s in R_MIN_STRATEGIES],
        algos=tuple(args.algos.split(",")), seeds=args.seeds, steps=args.steps, episodes=args.episodes,
        backend=args.backend,
    )
    result = sweep.run(make_executor("local", args.workers))
    rows = ["| R_min | algo | train | test | seeds | success (mean ± std) | mean reward (symmetric yardstick) |",
            "|---|---|---|---|---|---|---|"]
    for c in result["cells"]:
        if c["seeds"] == 0:
            continue
        s, r = c["success_rate"], c["mean_reward"]
        rows.append(f"| {c['variant'].removeprefix('rmin_')} | {c['algo'].upper()} | {c['train']} | {c['test']} | {c['seeds']} "
                    f"| {s['mean']:.2f} ± {s['std']:.2f} | {r['mean']:.3f} ± {r['std']:.3f} |")
    summary = {}
    for c in result["cells"]:
        if c["seeds"]:
            summary.setdefault(c["variant"], []).append(c["success_rate"]["mean"])
    rows.append("")
    rows.append("Mean success over all (algo, train, test) cells: " + ", ".join(
        f"{k.removeprefix('rmin_')} {sum(v) / len(v):.3f}" for k, v in summary.items()))
    md = (f"# R_min study\n\n`python studies/rmin_study.py --out {args.out} --seeds {args.seeds} --steps {args.steps} "
          f"--episodes {args.episodes} --algos {args.algos} --backend {args.backend}`\n\n" + "\n".join(rows) + "\n")
    write_results(args.out, "rmin_study", md, result)


if __name__ == "__main__":
    main()
