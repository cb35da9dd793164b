"""What pruning saves in ``flexdis tune --backend jax``: the same study (trials, seeds, space)
with the space file's median pruner and with pruning off, one after the other.

    python benchmarks/tune_pruning_saving.py --trials 12 --steps 16384 --population 4 --out BENCH_DIR

Reports, per study, the best score and two step counts: the *trial steps* (a completed trial
counts ``--steps``, a pruned one the step it was pruned at: Optuna's view) and the *computed
steps* (what the programs trained: a population's pruned members keep their slot, so a batch
trains every member to the end unless all of them are pruned, then to the last pruning).
With one worker the batches are consecutive trial numbers, ``--population`` at a time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from tune_trials_per_hour import SPACES  # the same PPO space as the trials-per-hour benchmark (sibling script)

SPACE = SPACES["ppo"] + "sampler: {n_startup_trials: 5}\n"
PRUNERS = {"median": "pruner: {n_startup_trials: 3, n_warmup_evaluations: 1}\n",
           "off": "pruner: {n_startup_trials: 100000, n_warmup_evaluations: 0}\n"}


def study_steps(out: Path, trials: int, steps: int, population: int) -> dict:
    """Trial steps, computed steps and the best score of the study in ``out`` (from its folders and its database)."""
    import optuna

    study = optuna.load_study(study_name=None, storage=f"sqlite:///{out / 'study.db'}")
    values = [t.value for t in study.get_trials(deepcopy=False) if t.value is not None]
    own, computed = {}, 0
    for n in range(trials):
        d = out / "trials" / f"trial_{n:04d}"
        pruned = d / "pruned.json"
        own[n] = json.loads(pruned.read_text())["step"] if pruned.is_file() else steps
    for b in range(0, trials, population):
        batch = [n for n in range(b, min(b + population, trials))]
        full = any((out / "trials" / f"trial_{n:04d}" / "result.json").is_file() for n in batch)
        computed += len(batch) * (steps if full else max(own[n] for n in batch))
    states = [t.state.name for t in study.get_trials(deepcopy=False)]
    return {"best": max(values), "trial_steps": sum(own.values()), "computed_steps": computed,
            "pruned": states.count("PRUNED"), "complete": states.count("COMPLETE")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="OO")
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--steps", type=int, default=16384)
    ap.add_argument("--population", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    rows = {}
    for name, pruner in PRUNERS.items():
        out = Path(a.out) / f"{name}-seed{a.seed}"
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
        rows[name] = {**study_steps(out, a.trials, a.steps, a.population), "wall_s": time.perf_counter() - t0}
        r = rows[name]
        print(f"pruner {name}: best {r['best']:.3f}; {r['complete']} complete, {r['pruned']} pruned; trial steps "
              f"{r['trial_steps']:,}, computed steps {r['computed_steps']:,}; {r['wall_s']:.0f} s", flush=True)
    for k in ("trial_steps", "computed_steps"):
        print(f"saving in {k.replace('_', ' ')}: {1 - rows['median'][k] / rows['off'][k]:.1%}")
    (Path(a.out) / f"pruning-seed{a.seed}.json").write_text(json.dumps({"args": vars(a), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
