"""What pruning saves in ``flexdis tune --backend jax``: the same study (trials, seeds, space)
with each pruner of ``--pruners`` and with pruning off, one after the other.

    python benchmarks/tune_pruning_saving.py --trials 16 --steps 16384 --population 8 --out BENCH_DIR

Reports, per study, the best score, the wall time, the *trial steps* (Optuna's view: a completed
trial counts ``--steps``, a pruned one the step it was pruned at, ``pruned.json``) and the
*computed steps*: what the programs trained, summed from the study folder's ``programs.jsonl``
(members x steps of each program). A pruning compacts the population (the survivors go on as a
smaller group from the chunk's checkpoints) when that saves more than a compile costs
(``tuning.population.COMPACT_MIN_STEPS``); otherwise the pruned members train on and the two
counts differ. The wall time (the smaller groups' compilations included) checks that the
saving is real.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from flexdisassembly.io import atomic_write_json
from tune_trials_per_hour import SPACES, load1  # the same PPO space as the trials-per-hour benchmark (sibling script)

SPACE = SPACES["ppo"] + "sampler: {n_startup_trials: 5}\n"
PRUNERS = {"off": "pruner: {type: median, n_startup_trials: 100000, n_warmup_evaluations: 0}\n",
           "median": "pruner: {type: median, n_startup_trials: 3, n_warmup_evaluations: 1}\n",
           "halving2": "pruner: {type: successive_halving, reduction_factor: 2, n_warmup_evaluations: 1}\n",
           "halving2w2": "pruner: {type: successive_halving, reduction_factor: 2, n_warmup_evaluations: 2}\n",
           "halving3": "pruner: {type: successive_halving, reduction_factor: 3, n_warmup_evaluations: 1}\n",
           "hyperband": "pruner: {type: hyperband, reduction_factor: 3, n_warmup_evaluations: 1}\n"}


def study_steps(out: Path, trials: int, steps: int) -> dict:
    """Computed steps and the best score of the study in ``out`` (from its folders and its database)."""
    import optuna

    study = optuna.load_study(study_name=None, storage=f"sqlite:///{out / 'study.db'}")
    done = [t for t in study.get_trials(deepcopy=False) if t.value is not None]
    best = max(done, key=lambda t: t.value)
    own = 0  # Optuna's view: a pruned trial counts the step it was pruned at
    for n in range(trials):
        pruned = out / "trials" / f"trial_{n:04d}" / "pruned.json"
        own += json.loads(pruned.read_text())["step"] if pruned.is_file() else steps
    programs = [json.loads(line) for line in (out / "programs.jsonl").read_text().splitlines()]
    computed = sum(len(p["trials"]) * (p["to"] - p["from"]) for p in programs)  # what the programs trained
    states = [t.state.name for t in study.get_trials(deepcopy=False)]
    return {"best": best.value, "best_trial": best.number, "computed_steps": computed, "trial_steps": own,
            "programs": len(programs),
            "pruned": states.count("PRUNED"), "complete": states.count("COMPLETE")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="OO")
    ap.add_argument("--trials", type=int, default=16)
    ap.add_argument("--steps", type=int, default=16384)
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pruners", default="median,halving2", help=f"after 'off', which of {', '.join(PRUNERS)}")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    rows = {}
    for name in ["off", *a.pruners.split(",")]:
        pruner = PRUNERS[name]
        out = Path(a.out) / f"{name}-seed{a.seed}"
        if (out / "row.json").is_file():  # measured by an earlier run of this command (same --out): kept
            rows[name] = json.loads((out / "row.json").read_text())
            print(f"pruner {name}: kept from {out / 'row.json'}", flush=True)
            continue
        out.mkdir(parents=True, exist_ok=True)
        (out / "space.yaml").write_text(SPACE + pruner)
        cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "tune", "--algo", "ppo", "--scenario", a.scenario,
               "--trials", str(a.trials), "--steps", str(a.steps), "--eval-every", str(a.steps // 4),
               "--eval-episodes", "10", "--episodes", "20", "--space", str(out / "space.yaml"), "--backend", "jax",
               "--population", str(a.population), "--seed", str(a.seed), "--out", str(out)]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{name}: flexdis tune failed:\n{done.stderr[-2000:]}")
        rows[name] = {**study_steps(out, a.trials, a.steps), "wall_s": time.perf_counter() - t0, "load_after": load1()}
        r = rows[name]
        atomic_write_json(out / "row.json", r)  # the mark of a measured row: never half written
        print(f"pruner {name}: best {r['best']:.3f} (trial {r['best_trial']}); {r['complete']} complete, "
              f"{r['pruned']} pruned; {r['programs']} programs; trial steps {r['trial_steps']:,}, computed steps {r['computed_steps']:,} "
              f"({1 - r['computed_steps'] / rows['off']['computed_steps']:.1%} saved); {r['wall_s']:.0f} s "
              f"({1 - r['wall_s'] / rows['off']['wall_s']:.1%} saved; load {r['load_after']:.1f})", flush=True)
    atomic_write_json(Path(a.out) / f"pruning-seed{a.seed}.json", {"args": vars(a), "rows": rows})


if __name__ == "__main__":
    main()
