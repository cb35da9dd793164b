"""Trials per hour of ``flexdis tune``: the JAX population path against the SB3 path, at the
same search space, steps and validation episodes, one after the other in one run.

    python benchmarks/tune_trials_per_hour.py --algo ppo --trials 32 --sb3-trials 2 --steps 100000 \
        --population 32 --out BENCH_DIR

Each backend runs a fresh study (its own folder under ``--out``) as a subprocess of
``flexdis tune`` with one worker; the wall time includes start-up, compilation (JAX), the
intermediate validations (every ``--eval-every`` steps, 10 episodes) and the trials' final
validation. The space is numeric only (the algorithm's data hyperparameters around Table 1;
the structure fixed), so one JAX program trains each population; pruning is off (the pruner
waits for more trials than the study has), so both backends train every step of every trial.

Trials per hour is a per-trial rate: the SB3 path trains its trials one after the other, one
process each, so ``--sb3-trials`` (default ``--trials``) may be smaller than the JAX study
and still measure the same rate. The 1-minute load average (``/proc/loadavg``) is printed
before and after each backend, since the machine may be shared.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

_PRUNE_OFF = "sampler: {n_startup_trials: 5}\npruner: {n_startup_trials: 1000, n_warmup_evaluations: 0}\n"
SPACES = {
    "ppo": """params:
  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
  gamma: {type: float, low: 0.9, high: 0.999}
  gae_lambda: {type: float, low: 0.8, high: 0.99}
  clip_range: {type: float, low: 0.1, high: 0.4}
  ent_coef: {type: float, low: 0.0, high: 0.01}
fixed: {n_steps: 256}
""",
    "sac": """params:
  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
  gamma: {type: float, low: 0.9, high: 0.999}
  tau: {type: float, low: 1.0e-3, high: 5.0e-2, log: true}
""",
    "ddpg": """params:
  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
  gamma: {type: float, low: 0.9, high: 0.999}
  tau: {type: float, low: 1.0e-3, high: 5.0e-2, log: true}
  action_noise_std: {type: float, low: 0.05, high: 0.5, log: true}
""",
}


def load1() -> float:
    """The 1-minute load average (0 where /proc is absent)."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except OSError:
        return 0.0


def run(backend: str, trials: int, a, out: Path, space: Path) -> dict:
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "tune", "--algo", a.algo, "--scenario", a.scenario,
           "--trials", str(trials), "--steps", str(a.steps), "--space", str(space), "--backend", backend,
           "--population", str(a.population), "--episodes", str(a.episodes), "--eval-episodes", "10",
           "--out", str(out / backend)]
    if a.eval_every:
        cmd += ["--eval-every", str(a.eval_every)]
    load_before, t0 = load1(), time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{backend}: flexdis tune failed:\n{done.stderr[-2000:]}")
    return {"backend": backend, "wall_s": wall, "trials": trials, "trials_per_hour": trials * 3600.0 / wall,
            "env_steps_per_s": trials * a.steps / wall, "load_before": load_before, "load_after": load1()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="ppo", choices=tuple(SPACES))
    ap.add_argument("--scenario", default="OO")
    ap.add_argument("--trials", type=int, default=8, help="trials of the JAX study")
    ap.add_argument("--sb3-trials", type=int, default=None, help="trials of the SB3 study (default --trials)")
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--eval-every", type=int, default=None, help="steps between validations (tune's default: steps/5)")
    ap.add_argument("--episodes", type=int, default=20, help="validation episodes of a trial's final score")
    ap.add_argument("--backends", default="jax,sb3", help="which to run, in order")
    ap.add_argument("--out", required=True, help="folder for the studies (must not hold them yet)")
    ap.add_argument("--json", default=None, help="also write the figures here")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    space = out / "space.yaml"
    space.write_text(SPACES[a.algo] + _PRUNE_OFF)
    counts = {"jax": a.trials, "sb3": a.sb3_trials or a.trials}
    rows = []
    for b in a.backends.split(","):
        rows.append(run(b, counts[b], a, out, space))
        r = rows[-1]
        print(f"{a.algo} {r['backend']}: {r['trials']} trials x {a.steps:,} steps in {r['wall_s']:.1f} s = "
              f"{r['trials_per_hour']:.1f} trials/hour ({r['env_steps_per_s']:,.0f} env steps/s; "
              f"load {r['load_before']:.1f} -> {r['load_after']:.1f})", flush=True)
    by = {r["backend"]: r for r in rows}
    ratio = by["jax"]["trials_per_hour"] / by["sb3"]["trials_per_hour"] if len(by) == 2 else None
    if ratio is not None:
        print(f"{a.algo} jax population / sb3: {ratio:.1f}x")
    if a.json:
        Path(a.json).write_text(json.dumps({"args": vars(a), "rows": rows, "ratio": ratio}, indent=2))


if __name__ == "__main__":
    main()
