"""Trials per hour of ``flexdis tune``: the JAX population path against the SB3 path, at the
same search space, steps and validation episodes, one after the other in one run.

    python benchmarks/tune_trials_per_hour.py --trials 8 --steps 8192 --population 8 --out BENCH_DIR

Each backend runs a fresh study (its own folder under ``--out``) as a subprocess of
``flexdis tune`` with one worker; the wall time includes start-up, compilation (JAX) and the
trials' final validation. The space is numeric only (learning rate, gamma, gae_lambda,
clip_range, ent_coef around Table 1; n_steps fixed), so one JAX program trains the whole
population; pruning is off (the pruner waits for more trials than the study has), so
both backends train every step of every trial. Prints one line per backend and the ratio.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

SPACE = """params:
  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
  gamma: {type: float, low: 0.9, high: 0.999}
  gae_lambda: {type: float, low: 0.8, high: 0.99}
  clip_range: {type: float, low: 0.1, high: 0.4}
  ent_coef: {type: float, low: 0.0, high: 0.01}
fixed: {n_steps: 256}
sampler: {n_startup_trials: 5}
pruner: {n_startup_trials: 1000, n_warmup_evaluations: 0}
"""


def run(backend: str, a, out: Path, space: Path) -> dict:
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "tune", "--algo", a.algo, "--scenario", a.scenario,
           "--trials", str(a.trials), "--steps", str(a.steps), "--space", str(space), "--backend", backend,
           "--population", str(a.population), "--episodes", str(a.episodes), "--eval-episodes", "10",
           "--out", str(out / backend)]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{backend}: flexdis tune failed:\n{done.stderr[-2000:]}")
    return {"backend": backend, "wall_s": wall, "trials": a.trials, "trials_per_hour": a.trials * 3600.0 / wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="ppo", choices=("ppo",))
    ap.add_argument("--scenario", default="OO")
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--episodes", type=int, default=20, help="validation episodes of a trial's final score")
    ap.add_argument("--out", required=True, help="folder for the two studies (must not hold them yet)")
    ap.add_argument("--json", default=None, help="also write the figures here")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    space = out / "space.yaml"
    space.write_text(SPACE)
    rows = [run(b, a, out, space) for b in ("jax", "sb3")]
    for r in rows:
        print(f"{r['backend']}: {r['trials']} trials x {a.steps:,} steps in {r['wall_s']:.1f} s = "
              f"{r['trials_per_hour']:.0f} trials/hour")
    ratio = rows[0]["trials_per_hour"] / rows[1]["trials_per_hour"]
    print(f"jax population / sb3: {ratio:.2f}x")
    if a.json:
        Path(a.json).write_text(json.dumps({"args": vars(a), "rows": rows, "ratio": ratio}, indent=2))


if __name__ == "__main__":
    main()
