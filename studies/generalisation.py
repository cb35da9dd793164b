"""Agents that generalise where the paper's failed: trained on O only, tested on U.

Compares the paper's observation (memoryless ``[e, F, d]``) with the ``local_delta``
features (memory of the last moves and of the changes of log(F/d) they caused, in a
frame turned with the heading: rotation-equivariant and stiffness-invariant by
construction; see ``flexdisassembly.observation.features``), same algorithms, same seeds,
same budget, all trained on OO and tested on the five Table 2 scenarios.

    python studies/generalisation.py --out runs/generalisation --seeds 3 --steps 300000 --workers 2

Writes OUT/generalisation.md and .json; resumable (finished runs are kept).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flexdisassembly.experiments.executors import make_executor
from flexdisassembly.experiments.sweep import Sweep, Variant, write_results
from flexdisassembly.scenarios import TABLE2_TEST

LOCAL_DELTA = {"features": {"type": "local_delta", "history": 4, "clock": False}, "net_arch": [128, 128], "learning_rate": 0.0003}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--algos", default="sac,ppo")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    algos = tuple(args.algos.split(","))
    sweep = Sweep(
        out=Path(args.out),
        variants=[Variant("paper"), Variant("local_delta", hyperparameters={a: dict(LOCAL_DELTA) for a in algos})],
        algos=algos, trains=("OO",), tests=TABLE2_TEST, seeds=args.seeds, steps=args.steps, episodes=args.episodes,
    )
    result = sweep.run(make_executor("local", args.workers))
    rows = ["| features | algo | test | seeds | success (mean ± std) | mean reward | final θ (deg) | final d (m) | force / ideal |",
            "|---|---|---|---|---|---|---|---|---|"]
    for c in result["cells"]:
        if not c["seeds"]:
            continue
        s, r = c["success_rate"], c["mean_reward"]
        rows.append(f"| {c['variant']} | {c['algo'].upper()} | {c['test']} | {c['seeds']} | {s['mean']:.2f} ± {s['std']:.2f} "
                    f"| {r['mean']:.3f} ± {r['std']:.3f} | {c['final_theta_deg']['mean']:.1f} | {c['final_distance']['mean']:.3f} "
                    f"| {c['force_ratio_ideal']['mean']:.2f} |")
    md = (f"# Generalisation: trained on OO, tested on all Table 2 scenarios\n\n`python studies/generalisation.py "
          f"--out {args.out} --seeds {args.seeds} --steps {args.steps} --episodes {args.episodes} --algos {args.algos}`\n\n"
          + "\n".join(rows) + "\n")
    write_results(args.out, "generalisation", md, result)


if __name__ == "__main__":
    main()
