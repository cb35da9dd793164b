"""``flexdis evaluate RUN_DIR...``: the paper's evaluation of trained runs."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from flexdisassembly.agents.pretrained import resolve_run_dir
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.cli.common import episodes_int, print_table, scenario_arg, scenarios_arg, seed_int
from flexdisassembly.cli.shield import add_shield_option, evaluate_shielded
from flexdisassembly.envs.simulators import add_simulator_option
from flexdisassembly.evaluation.evaluate import TEST_SEED
from flexdisassembly.evaluation.metrics import THRESHOLDS_DEG
from flexdisassembly.evaluation.runs import aggregate, evaluate_run
from flexdisassembly.extras import require
from flexdisassembly.io import atomic_write_json


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate trained run folders on test scenarios")
    p.add_argument("runs", nargs="+", help="run folders (or folders holding run folders, or pretrained:NAME)")
    p.add_argument("--test", type=scenarios_arg, action="extend", default=None,
                   help="test scenario or set name (table2, heldout; repeatable; default SS)")
    p.add_argument("--episodes", type=episodes_int(), default=100, help="test episodes per run (100)")
    p.add_argument("--seed", type=seed_int(), default=TEST_SEED, help=f"seed of the first test episode ({TEST_SEED})")
    add_simulator_option(p)
    p.add_argument("--reward", choices=("adaptive", "fixed"), default="adaptive", help="reward used to score (adaptive)")
    p.add_argument("--json", default=None, help="write per-run and aggregated metrics here")
    add_shield_option(p)
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=run)


def find_runs(paths: list[str]) -> list[Path]:
    runs: list[Path] = []
    for p in map(resolve_run_dir, paths):
        if p.is_file():
            raise NotADirectoryError(f"runs: {str(p)!r} is a file; give run folders (or folders holding them)")
        if (p / "run.yaml").is_file():
            runs.append(p)
        elif p.is_dir():
            found = sorted(q.parent for q in p.rglob("run.yaml"))
            if not found:
                raise FileNotFoundError(f"runs: {str(p)!r} holds no run folder (no run.yaml)")
            runs.extend(found)
        else:
            raise FileNotFoundError(f"runs: {str(p)!r} does not exist")
    unique = {str(r.resolve()): r for r in runs}  # a folder named twice is one run
    return list(unique.values())


def group_name(rc: RunConfig) -> str:
    reward = rc.task.get("reward", "adaptive")
    return f"{rc.algo}/{rc.backend} train {rc.scenario}" + ("" if reward == "adaptive" else f" ({reward} reward)")


def mean_metrics(ms: list[dict]) -> dict:
    """The mean of several runs' metrics (same seed: one sample for the seed statistics)."""
    if len(ms) == 1:
        return ms[0]
    import numpy as np

    out = {}
    for key, value in ms[0].items():
        if isinstance(value, dict):
            out[key] = {k: float(np.nanmean([m[key][k] for m in ms])) for k in value}
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and key != "episodes":
            vals = np.array([m[key] for m in ms], dtype=float)
            out[key] = float(np.nanmean(vals)) if np.isfinite(vals).any() else float("nan")
        else:
            out[key] = value
    return out


def run(args) -> int:
    runs = find_runs(args.runs)

    if args.sim == "mujoco":
        require("mujoco", "--sim mujoco")
    for backend in sorted({RunConfig.load(d).backend for d in runs} - {"jax"}):
        require(backend, f"evaluating {backend} run folders")
    tests = args.test or [scenario_arg("SS")]
    per_run: dict[str, dict[str, dict]] = defaultdict(dict)
    groups: dict[tuple[str, str], dict[int, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for run_dir in runs:
        rc = RunConfig.load(run_dir)
        for test in tests:
            if args.shield is None:
                m = evaluate_run(run_dir, test, args.episodes, seed=args.seed, env=args.sim, reward=args.reward)
            else:
                m = evaluate_shielded(run_dir, test, args.episodes, limit=args.shield, seed=args.seed, env=args.sim,
                                      reward=args.reward)
            per_run[str(run_dir)][test.name] = m
            groups[(group_name(rc), test.name)][rc.seed].append(m)
    # runs trained with the same seed are one sample, not several: averaged into one per seed
    summary = {f"{g} | test {t}": aggregate([mean_metrics(ms) for ms in by_seed.values()])
               for (g, t), by_seed in groups.items()}
    # success CI: bootstrap over seeds (Wilson over one seed's episodes), inside [0, 1]; IQM: interquartile mean
    cols = ["runs | test", "seeds", "success (mean ± std)", "95% CI", "IQM [95% CI]", "mean reward", "force/ideal", "force/deg45", "steps to extr."]
    rows = []
    for name, agg in summary.items():
        s, r = agg["success_rate"], agg["mean_reward"]
        rows.append([name, agg["seeds"], f"{s['mean']:.3f} ± {s['std']:.3f}", f"[{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}]",
                     f"{s['iqm']:.3f} [{s['iqm_ci95'][0]:.3f}, {s['iqm_ci95'][1]:.3f}]",
                     f"{r['mean']:.3f} ± {r['std']:.3f}", agg["force_ratio_ideal"]["mean"], agg["force_ratio_deg45"]["mean"],
                     agg["steps_to_extraction"]["mean"]])
    shield = "" if args.shield is None else f", shield {args.shield:g} N"
    print_table(f"evaluation, {args.episodes} episodes per run, simulator {args.sim}{shield}", cols, rows)
    curve_cols = ["runs | test"] + [f"≤{t}°" for t in THRESHOLDS_DEG]
    print_table("success against the direction threshold (mean over seeds)", curve_cols,
                [[name] + [agg["success_vs_threshold"][str(t)] for t in THRESHOLDS_DEG] for name, agg in summary.items()])
    if args.json:
        atomic_write_json(args.json, {"shield": args.shield, "episodes": args.episodes, "seed": args.seed, "env": args.sim, "reward": args.reward,
                                      "runs": per_run, "summary": summary})
        print(f"wrote {args.json}")
    return 0
