"""The JAX trainer's compiled programs: compile time per algorithm, cold and warm, and
the settings that decide it, each measured against its alternative in the same run.

Each configuration trains in a fresh child process (one XLA thread, ``--cpu`` pins it to
one core) through the trainer itself (``train_seeds``) and reports what the trainer
measured: ``compile_s`` (tracing, lowering, XLA, the initialisation program's run) and
``train_s`` (the training chunks). Three studies:

* ``compile``: per algorithm, cold (a fresh persistent cache) and warm (a second process
  on the cache the first filled), with the trainer's XLA options
  (``trainer.CPU_COMPILER_OPTIONS``: level 0 for the initialisation, 1 for the chunk)
  and with XLA's defaults (level 2 for both);
* ``groups``: seeds trained as calls of ``--per-call`` seeds each (``trainer.SEEDS_PER_CALL``),
  e.g. 50 seeds as 5 x 10 against 1 x 50;
* ``phases``: how training time splits into rollout (env steps, buffers, statistics) and
  gradient updates: SAC and DDPG trained once as configured and once with
  ``learning_starts`` at the budget (no update at all); PPO with its 10 epochs and with 1
  (``T10 = R + 10 u``, ``T1 = R + u``).

    python benchmarks/jax_programs.py compile [--algos sac,ddpg,ppo] [--seeds 2] [--steps 30000]
    python benchmarks/jax_programs.py groups --seeds 50 --steps 5000 --per-call 10,50 [--algos sac,ddpg]
    python benchmarks/jax_programs.py phases --seeds 10 --steps 20000

Tables of both are in docs/benchmarks.md ("Compile once").
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def _child(spec: dict) -> dict:
    """Train one group as ``spec`` says; return the trainer's figures (runs in a child)."""
    from flexdisassembly.agents.jax_backend import trainer
    from flexdisassembly.agents.run_config import RunConfig

    if spec.get("xla_defaults"):
        trainer.CPU_COMPILER_OPTIONS = {"init": {}, "chunk": {}}
    if spec.get("per_call"):
        trainer.SEEDS_PER_CALL[spec["algo"]] = int(spec["per_call"])
    rcs = [RunConfig(algo=spec["algo"], scenario="OO", steps=spec["steps"], seed=s, backend="jax",
                     hyperparameters=spec.get("hyperparameters", {})) for s in range(spec["seeds"])]
    with tempfile.TemporaryDirectory() as tmp:
        results = trainer.train_seeds(rcs, [Path(tmp) / f"seed_{s}" for s in range(spec["seeds"])])
    r = results[0]
    return {"compile_s": r["compile_s"], "train_s": r["train_s"], "seeds_in_program": r["seeds_in_program"]}


def _run(spec: dict, cache: str, cpu: str | None) -> dict:
    env = dict(os.environ, XLA_FLAGS=ONE_THREAD, JAX_COMPILATION_CACHE_DIR=cache, TF_CPP_MIN_LOG_LEVEL="3")
    cmd = [sys.executable, __file__, "_child", json.dumps(spec)]
    if cpu is not None:
        cmd = ["taskset", "-c", cpu] + cmd
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"child failed ({spec}):\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def study_compile(args) -> list[dict]:
    rows = []
    for algo in args.algos:
        for label, defaults in (("trainer's options (init O0, chunk O1)", False), ("XLA defaults (O2)", True)):
            with tempfile.TemporaryDirectory() as cache:
                spec = {"algo": algo, "seeds": args.seeds, "steps": args.steps, "xla_defaults": defaults}
                cold = _run(spec, cache, args.cpu)
                warm = _run(spec, cache, args.cpu)
            row = {"algo": algo, "options": label, "cold_compile_s": cold["compile_s"],
                   "warm_compile_s": warm["compile_s"], "train_s": cold["train_s"]}
            rows.append(row)
            print(f"{algo:5s} {label:40s} compile cold {row['cold_compile_s']:5.1f} s, warm "
                  f"{row['warm_compile_s']:4.1f} s; training {row['train_s']:5.1f} s", flush=True)
    return rows


def study_groups(args) -> list[dict]:
    rows = []
    for algo in args.algos:
        base = None
        for per_call in args.per_call:
            with tempfile.TemporaryDirectory() as cache:
                r = _run({"algo": algo, "seeds": args.seeds, "steps": args.steps, "per_call": per_call}, cache, args.cpu)
            base = base or r["train_s"]
            rows.append({"algo": algo, "seeds": args.seeds, "per_call": r["seeds_in_program"], "train_s": r["train_s"],
                         "compile_s": r["compile_s"], "ratio_to_first": r["train_s"] / base})
            print(f"{algo:5s} {args.seeds} seeds as calls of {r['seeds_in_program']:3d}: training {r['train_s']:6.1f} s "
                  f"({r['train_s'] / base:.2f}x the first), compile {r['compile_s']:.1f} s", flush=True)
    return rows


def study_phases(args) -> list[dict]:
    rows = []
    for algo in args.algos:
        spec = {"algo": algo, "seeds": args.seeds, "steps": args.steps}
        with tempfile.TemporaryDirectory() as cache:
            full = _run(spec, cache, args.cpu)["train_s"]
            if algo == "ppo":
                one = _run(dict(spec, hyperparameters={"n_epochs": 1}), cache, args.cpu)["train_s"]
                update = (full - one) / 9.0
                rollout = one - update
                update *= 10
            else:
                rollout = _run(dict(spec, hyperparameters={"learning_starts": args.steps}), cache, args.cpu)["train_s"]
                update = full - rollout
        rows.append({"algo": algo, "seeds": args.seeds, "steps": args.steps, "train_s": full,
                     "rollout_s": rollout, "updates_s": update, "updates_share": update / full})
        print(f"{algo:5s} {args.seeds} seeds x {args.steps} steps: training {full:6.1f} s = rollout {rollout:6.1f} s "
              f"+ updates {update:6.1f} s ({100 * update / full:.0f} % updates)", flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "_child":
        print(json.dumps(_child(json.loads(argv[1]))))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", choices=["compile", "groups", "phases"])
    ap.add_argument("--algos", default=None, help="comma-separated subset of sac,ddpg,ppo (all)")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per group (compile 2, groups 50, phases 10)")
    ap.add_argument("--steps", type=int, default=None, help="steps per seed (compile 30000, groups 5000, phases 20000)")
    ap.add_argument("--per-call", default="10,50", help="groups: seeds per call to compare (first = baseline)")
    ap.add_argument("--cpu", default="1", help="taskset core list for the children ('' for none; default 1)")
    ap.add_argument("--json", help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    args.algos = (args.algos or "sac,ddpg,ppo").split(",")
    for a in args.algos:
        if a not in ("sac", "ddpg", "ppo"):
            ap.error(f"--algos: unknown algorithm {a!r}; allowed: sac, ddpg, ppo")
    args.seeds = args.seeds or {"compile": 2, "groups": 50, "phases": 10}[args.study]
    args.steps = args.steps or {"compile": 30_000, "groups": 5_000, "phases": 20_000}[args.study]
    try:
        args.per_call = [int(x) for x in args.per_call.split(",")]
    except ValueError:
        ap.error(f"--per-call: comma-separated whole numbers >= 1, got {args.per_call!r}")
    if args.seeds < 1 or args.steps < 1 or min(args.per_call) < 1:
        ap.error("--seeds, --steps and --per-call: must be >= 1")
    args.cpu = args.cpu or None
    print(f"load average before: {os.getloadavg()[0]:.2f}", flush=True)
    rows = {"compile": study_compile, "groups": study_groups, "phases": study_phases}[args.study](args)
    if args.json:
        from flexdisassembly.io import atomic_write_text

        atomic_write_text(args.json, json.dumps({"study": args.study, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
