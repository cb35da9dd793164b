"""Executors: wall time of ``flexdis reproduce TARGET --quick`` with 1 and 2 local
workers (and optionally the ``ray`` executor on a 2-CPU local cluster), each into a
fresh output folder, one after another in this run.

    python benchmarks/executors.py [--target table2] [--ray] [--json FILE] [--keep DIR]
    python benchmarks/executors.py --steps 2048 --algos ppo --ray   # a smoke test of the script

Prints each configuration's wall time, the speed-up of each over ``local`` with one
worker measured in the same run, the CPU seconds it used (this process's children:
Ray's workers are not all counted) and so the cores it got on average, the 1-minute
load average before and after each (the machine may be shared), and what a job sends and returns (pickled job size,
result size, run-folder size) for the scale-out estimate in docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(target: str, out: Path, workers: int, executor: str, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "reproduce", target, "--quick", "--out", str(out),
           "--workers", str(workers), "--executor", executor, *extra]
    load_before = os.getloadavg()[0]
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{done.stderr[-3000:]}")
    return {"command": "flexdis " + " ".join(cmd[3:]), "executor": executor, "workers": workers, "wall_s": wall,
            "cpu_s": cpu, "cores_used": cpu / wall, "load1_before": load_before, "load1_after": os.getloadavg()[0]}


def job_sizes(out: Path) -> dict:
    """Bytes a train job sends (pickled) and returns, and what its run folder holds."""
    import yaml

    from flexdisassembly.experiments.jobs import TrainJob
    from flexdisassembly.io import read_json

    runs = sorted(p.parent for p in out.glob("runs/*/*/seed_*/result.json"))
    sent = [len(pickle.dumps(TrainJob(((yaml.safe_load((r / "run.yaml").read_text()), str(r)),)))) for r in runs]
    back = [len(pickle.dumps([read_json(r / "result.json")])) for r in runs]
    folder = [sum(f.stat().st_size for f in r.rglob("*") if f.is_file()) for r in runs]
    # the trained policy: SB3 saves model.zip + vecnormalize.pkl, the JAX backend policy.npz
    model = [sum((r / n).stat().st_size for n in ("model.zip", "vecnormalize.pkl", "policy.npz") if (r / n).is_file())
             for r in runs]
    steps_per_s = [read_json(r / "result.json")["steps_per_s"] for r in runs]
    return {"runs": len(runs), "job_pickle_bytes_max": max(sent), "result_pickle_bytes_max": max(back),
            "run_folder_bytes_mean": sum(folder) / len(folder), "policy_bytes_mean": sum(model) / len(model),
            "train_steps_per_s_mean": sum(steps_per_s) / len(steps_per_s)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", default="table2", help="reproduce target (table2)")
    ap.add_argument("--ray", action="store_true", help="also time --executor ray --workers 2 (local cluster)")
    ap.add_argument("--json", default=None, help="write the figures here")
    ap.add_argument("--steps", default=None, help="override the quick preset's steps (a smoke test)")
    ap.add_argument("--algos", default=None, help="override the quick preset's algorithms (a smoke test)")
    ap.add_argument("--backend", default=None, choices=("sb3", "jax"), help="training backend (reproduce's default: jax where installed)")
    ap.add_argument("--keep", default=None, help="keep the output folders here (default: a temporary folder, removed)")
    args = ap.parse_args()
    base = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="flexdis-bench-"))
    configs = [("local", 1), ("local", 2)] + ([("ray", 2)] if args.ray else [])
    rows = []
    try:
        for executor, workers in configs:
            out = base / f"{executor}-{workers}"
            if out.exists():
                shutil.rmtree(out)
            extra = ((["--steps", args.steps] if args.steps else []) + (["--algos", args.algos] if args.algos else [])
                     + (["--backend", args.backend] if args.backend else []))
            row = run(args.target, out, workers, executor, extra)
            rows.append(row)
            print(f"{row['command']}: {row['wall_s']:.1f} s wall, {row['cpu_s']:.1f} CPU s ({row['cores_used']:.2f} cores "
                  f"on average; load1 {row['load1_before']:.2f} -> {row['load1_after']:.2f})", flush=True)
        sizes = job_sizes(base / "local-1")
    finally:
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)
    ref = rows[0]["wall_s"]
    for row in rows:
        row["speedup_vs_local_1"] = ref / row["wall_s"]
        print(f"{row['executor']} x{row['workers']}: speed-up {row['speedup_vs_local_1']:.2f}x over local x1")
    print("per train job: " + ", ".join(f"{k} {v:,.0f}" for k, v in sizes.items()))
    print(f"cores: {os.cpu_count()}")
    if args.json:
        Path(args.json).write_text(json.dumps({"target": args.target, "runs": rows, "job_sizes": sizes,
                                               "cpu_count": os.cpu_count()}, indent=2))


if __name__ == "__main__":
    main()
