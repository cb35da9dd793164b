"""``flexdis bench training``: the same training configuration on both backends, timed.

The options and the printed table; the benchmark itself is
:func:`flexdisassembly.benchmarking.training.bench_training` (its docstring says what is
measured). ``--json FILE`` keeps every measurement.
"""

from __future__ import annotations

from flexdisassembly.agents.hyperparams import ALGOS
from flexdisassembly.benchmarking.training import bench_training
from flexdisassembly.cli.options import (
    episodes_int,
    name_list,
    out_path,
    positive_int,
    print_table,
    scenario_arg,
    seeds_int,
    steps_int,
)
from flexdisassembly.io import atomic_write_json


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: training throughput of the two backends")
    bsub = p.add_subparsers(dest="bench", metavar="WHAT", required=True)
    t = bsub.add_parser("training", help="train one configuration with the JAX and the SB3 backend; compare")
    t.add_argument("--algo", choices=ALGOS, required=True)
    t.add_argument("--seeds", type=seeds_int(), default=50, help="seeds (50)")
    t.add_argument("--steps", type=steps_int(), default=300_000, help="env steps per seed (300000)")
    t.add_argument("--scenario", type=scenario_arg, default="SS", help="training scenario (SS)")
    t.add_argument("--sb3-seeds", type=seeds_int("--sb3-seeds"), default=None,
                   help="train only the first N seeds with SB3 (default: all); its aggregate steps/s does not "
                        "depend on the seed count beyond --workers, and the output says when this is used")
    t.add_argument("--backends", type=name_list("--backends", ("jax", "sb3")), default=("jax", "sb3"), help="comma-separated subset of jax,sb3 (both)")
    t.add_argument("--workers", type=positive_int("--workers"), default=None,
                   help="SB3 processes (all cores); with 1, the JAX program also runs on one XLA thread, so each "
                        "backend uses one core (a fair comparison on a loaded machine)")
    t.add_argument("--episodes", type=episodes_int(), default=100, help="test episodes per agent and test (100)")
    t.add_argument("--out", type=out_path(), default=None, help="keep the run folders here (default: a temporary folder)")
    t.add_argument("--json", default=None, metavar="FILE", help="write the measurements to FILE")
    t.set_defaults(func=run)


def run(args) -> int:
    backends = args.backends
    scen = args.scenario.canonical()
    report = bench_training(args.algo, args.seeds, args.steps, scen, sb3_seeds=args.sb3_seeds, backends=backends,
                            workers=args.workers, episodes=args.episodes, out=args.out)
    rows = []
    for name, e in report["backends"].items():
        rows.append([
            name, e["seeds"], e["processes"], e["env_steps"], e["wall_s"], e["steps_per_s"],
            e.get("steps_per_s_training_only", float("nan")), e["peak_rss_mb"],
            e["test"]["SS"]["success_rate"], e["test"]["OO"]["success_rate"],
        ])  # fmt: skip
    print_table(
        f"training throughput: {args.algo} on {scen}, {args.steps:,} steps per seed",
        ["backend", "seeds", "processes", "env steps", "wall s", "env steps/s", "training only", "peak RSS MB",
         "success SS", "success OO"],
        rows,
    )
    if "ratio_jax_over_sb3" in report:
        print(f"ratio JAX / SB3 (aggregate env steps/s, wall clock): {report['ratio_jax_over_sb3']:.1f}x; "
              f"training only (no start-up, no compilation): {report['ratio_jax_over_sb3_training_only']:.1f}x")
    sb3 = report["backends"].get("sb3")
    if sb3 and sb3["seeds"] < args.seeds:
        print(f"note: SB3 trained {sb3['seeds']} of the {args.seeds} seeds (--sb3-seeds); its aggregate rate is "
              f"that of {sb3['processes']} worker process(es), which more seeds would not change")
    if args.json:
        atomic_write_json(args.json, report)
        print(f"wrote {args.json}")
    return 0
