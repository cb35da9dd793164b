"""``flexdis bench training``: the same training configuration on both backends, timed.

Trains ``--seeds`` seeds of one (algorithm, scenario) with the JAX backend (one
vectorised program) and with the SB3 backend (one run per seed, ``--workers``
processes, as ``flexdis reproduce`` runs them), each backend in its own child process
so its peak memory is its own, then evaluates every trained agent on SS and OO with the
shared evaluation code. Prints each backend's aggregate env steps/s (all seeds
together: wall clock including process start-up and JAX compilation, and training
only), the ratios, peak RSS
and the success rates; ``--json FILE`` keeps it all.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from flexdisassembly.agents.run_config import ALGOS, RunConfig
from flexdisassembly.cli.common import positive_int, print_table, scenario_arg

BENCH_TESTS = ("SS", "OO")


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: training throughput of the two backends")
    bsub = p.add_subparsers(dest="bench", metavar="WHAT", required=True)
    t = bsub.add_parser("training", help="train one configuration with the JAX and the SB3 backend; compare")
    t.add_argument("--algo", choices=ALGOS, required=True)
    t.add_argument("--seeds", type=positive_int("--seeds"), default=50, help="seeds (50)")
    t.add_argument("--steps", type=positive_int("--steps"), default=300_000, help="env steps per seed (300000)")
    t.add_argument("--scenario", type=scenario_arg, default="SS", help="training scenario (SS)")
    t.add_argument("--sb3-seeds", type=positive_int("--sb3-seeds"), default=None,
                   help="train only the first N seeds with SB3 (default: all); its aggregate steps/s does not "
                        "depend on the seed count beyond --workers, and the output says when this is used")
    t.add_argument("--backends", default="jax,sb3", help="comma-separated subset of jax,sb3 (both)")
    t.add_argument("--workers", type=positive_int("--workers"), default=None,
                   help="SB3 processes (all cores); with 1, the JAX program also runs on one XLA thread, so each "
                        "backend uses one core (a fair comparison on a loaded machine)")
    t.add_argument("--episodes", type=positive_int("--episodes"), default=100, help="test episodes per agent and test (100)")
    t.add_argument("--out", default=None, help="keep the run folders here (default: a temporary folder)")
    t.add_argument("--json", default=None, metavar="FILE", help="write the measurements to FILE")
    t.add_argument("--debug", action="store_true", help="show tracebacks")
    t.set_defaults(func=run)


# -- the two phases, each in a child process --------------------------------------------------
def _peak_rss_mb(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0  # Linux: KiB


def _phase(backend: str, configs: list[dict[str, Any]], dirs: list[str], workers: int, out_json: str) -> None:
    if backend == "jax" and workers == 1:  # one core for each backend: one XLA thread
        os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    rcs = [RunConfig(**c) for c in configs]
    start = time.perf_counter()
    if backend == "jax":
        from flexdisassembly.agents.jax_backend import train_seeds

        results = train_seeds(rcs, dirs)
    else:
        from flexdisassembly.experiments.executors import LocalExecutor, raise_failures
        from flexdisassembly.experiments.jobs import TrainJob, run_job

        jobs = [TrainJob(((c, d),)) for c, d in zip(configs, dirs)]
        results = LocalExecutor(workers).map(run_job, jobs, label=f"bench sb3 {rcs[0].algo}")
        raise_failures(results)
        results = [r[0] for r in results]
    wall = time.perf_counter() - start
    info = {
        "wall_s": wall,
        "results": results,
        "peak_rss_mb_self": _peak_rss_mb(resource.RUSAGE_SELF),
        "peak_rss_mb_children": _peak_rss_mb(resource.RUSAGE_CHILDREN),
    }
    Path(out_json).write_text(json.dumps(info))


def _run_phase(backend: str, configs, dirs, workers: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out_json = os.path.join(tmp, "phase.json")
        ctx = mp.get_context("spawn")
        proc = ctx.Process(target=_phase, args=(backend, configs, dirs, workers, out_json))
        proc.start()
        proc.join()
        if proc.exitcode != 0 or not os.path.exists(out_json):
            raise RuntimeError(f"bench: the {backend} phase failed (exit code {proc.exitcode})")
        return json.loads(Path(out_json).read_text())


def _evaluate(dirs: list[str], episodes: int) -> dict[str, dict[str, float]]:
    import numpy as np

    from flexdisassembly.agents import load_policy
    from flexdisassembly.evaluation import evaluate_policy

    out = {}
    for test in BENCH_TESTS:
        sr, mr = [], []
        for d in dirs:
            m, _ = evaluate_policy(load_policy(d), test, episodes)
            sr.append(m["success_rate"])
            mr.append(m["mean_reward"])
        out[test] = {
            "success_rate": float(np.mean(sr)),
            "success_rate_std": float(np.std(sr)),
            "mean_reward": float(np.mean(mr)),
            "agents": len(dirs),
        }
    return out


def _loadavg() -> str:
    try:
        return Path("/proc/loadavg").read_text().strip()
    except OSError:
        return ""


def bench_training(algo: str, seeds: int, steps: int, scenario: str = "SS", *, sb3_seeds: int | None = None,
                   backends: tuple[str, ...] = ("jax", "sb3"), workers: int | None = None, episodes: int = 100,
                   out: str | None = None) -> dict[str, Any]:
    from flexdisassembly.experiments.executors import default_workers

    workers = workers or default_workers()
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="flexdis-bench-")
        out = tmp.name
    report: dict[str, Any] = {
        "command": "flexdis " + " ".join(sys.argv[1:]),
        "algo": algo, "scenario": scenario, "seeds": seeds, "steps": steps, "episodes": episodes,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "loadavg_at_start": _loadavg()},
        "backends": {},
    }  # fmt: skip
    try:
        for backend in backends:
            n = seeds if backend == "jax" else min(sb3_seeds or seeds, seeds)
            configs = [RunConfig(algo=algo, scenario=scenario, steps=steps, seed=s, backend=backend).to_dict()
                       for s in range(n)]
            dirs = [str(Path(out) / f"{algo}-{backend}" / f"seed_{s:03d}") for s in range(n)]
            print(f"bench: training {algo} with {backend}: {n} seeds x {steps:,} steps on {scenario} ...",
                  file=sys.stderr, flush=True)
            phase = _run_phase(backend, configs, dirs, workers)
            total = sum(int(r["steps"]) for r in phase["results"])
            entry = {
                "seeds": n,
                "processes": 1 if backend == "jax" else min(workers, n),
                "xla_threads": (1 if workers == 1 else "default") if backend == "jax" else None,
                "env_steps": total,
                "wall_s": phase["wall_s"],
                "steps_per_s": total / phase["wall_s"],
                "peak_rss_mb": max(phase["peak_rss_mb_self"], phase["peak_rss_mb_children"]),
                "peak_rss_note": "largest single process (the JAX program; or the biggest SB3 worker / parent)",
            }
            if backend == "jax":
                r0 = phase["results"][0]
                entry["compile_s"] = r0["compile_s"]
                entry["steps_per_s_training_only"] = total / r0["train_s"]  # without start-up and compilation
            else:  # the runs' own timers (model.learn), without process start-up and imports
                busy = sum(float(r["wall_s"]) for r in phase["results"]) / entry["processes"]
                entry["steps_per_s_training_only"] = total / busy
            entry["runs"] = phase["results"]
            entry["test"] = _evaluate(dirs, episodes)
            report["backends"][backend] = entry
    finally:
        if tmp is not None:
            tmp.cleanup()
    report["machine"]["loadavg_at_end"] = _loadavg()
    b = report["backends"]
    if "jax" in b and "sb3" in b:
        report["ratio_jax_over_sb3"] = b["jax"]["steps_per_s"] / b["sb3"]["steps_per_s"]
        report["ratio_jax_over_sb3_training_only"] = (
            b["jax"]["steps_per_s_training_only"] / b["sb3"]["steps_per_s_training_only"]
        )
    return report


def run(args) -> int:
    backends = tuple(x.strip() for x in args.backends.split(",") if x.strip())
    for b in backends:
        if b not in ("jax", "sb3"):
            raise ValueError(f"--backends: unknown backend {b!r}; allowed: jax, sb3")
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
        from flexdisassembly.io import atomic_write_json

        atomic_write_json(args.json, report)
        print(f"wrote {args.json}")
    return 0
