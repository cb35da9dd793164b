"""The training benchmark: the same configuration on both training backends, timed.

Trains ``seeds`` seeds of one (algorithm, scenario) with the JAX backend (one
vectorised program) and with the SB3 backend (one run per seed, ``workers``
processes, as ``flexdis reproduce`` runs them), each backend in its own child process
so its peak memory is its own, then evaluates every trained agent on SS and OO with the
shared evaluation code. Reports each backend's aggregate env steps/s (all seeds
together: wall clock including process start-up and JAX compilation, and training
only), the ratios, peak RSS and the success rates. ``flexdis bench training``
(:mod:`flexdisassembly.cli.cmd_bench`) prints it.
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

import numpy as np

from flexdisassembly.agents import load_run_policy
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.evaluation import evaluate_policy
from flexdisassembly.experiments.executor_common import default_workers, raise_failures
from flexdisassembly.experiments.executors import LocalExecutor
from flexdisassembly.experiments.jobs import TrainJob, run_job

BENCH_TESTS = ("SS", "OO")


# -- the two phases, each in a child process --------------------------------------------------
def _peak_rss_mb(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0  # Linux: KiB


def _phase(backend: str, configs: list[dict[str, Any]], dirs: list[str], workers: int, out_json: str) -> None:
    if backend == "jax" and workers == 1:  # one core for each backend: one XLA thread
        os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    rcs = [RunConfig.from_dict(c) for c in configs]  # plain data across the process boundary
    start = time.perf_counter()
    if backend == "jax":
        # lazy: JAX (extra `jax`) is imported in this child, after XLA_FLAGS is set
        from flexdisassembly.agents.jax_backend import train_seeds

        results = train_seeds(rcs, dirs)
    else:
        jobs = [TrainJob(((rc, d),)) for rc, d in zip(rcs, dirs)]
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
    out = {}
    for test in BENCH_TESTS:
        sr, mr = [], []
        for d in dirs:
            m, _ = evaluate_policy(load_run_policy(d), test, episodes)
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
    """Train ``seeds`` seeds of ``algo`` on ``scenario`` with each of ``backends``, each
    backend in its own child process; evaluate every agent on :data:`BENCH_TESTS`.
    Returns the measurements (``flexdis bench training --json`` writes them)."""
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


__all__ = ["BENCH_TESTS", "bench_training"]
