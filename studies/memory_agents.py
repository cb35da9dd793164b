"""Learned controllers against the scripted ``force_feedback``: memory designs side by side.

Trains every design (PPO, JAX backend, all seeds of a design in one program) on one
scenario, then evaluates each seed's policy, ``force_feedback`` and the scripted
``--baselines`` (``estimate_line`` by default) on the same test episodes (same seeds) of the Table 2 scenarios and the held-out elements, with and
without a force-sensor noise of ``--noise`` (relative: the reading is
``F (1 + noise N(0, 1))``; the env's ``force_noise_std`` is absolute, in N).

    python studies/memory_agents.py --out runs/memory --seeds 10 --steps 300000 --designs paper,local_delta,local_estimate

Writes OUT/memory_agents.json (every number) and OUT/memory_agents.md (the tables);
resumable (finished runs are kept, as train_seeds does).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents import RunConfig, load_run_policy
from flexdisassembly.agents.jax_backend import train_seeds
from flexdisassembly.agents.jax_backend.trainer import stderr_progress
from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation import evaluate_policy
from flexdisassembly.evaluation.evaluate import TEST_SEED
from flexdisassembly.io import atomic_write_json, atomic_write_text
from flexdisassembly.scenarios import SCENARIO_SETS, TABLE2_TEST
from flexdisassembly.task import TaskConfig

#: Held-out elements (the "heldout" scenario set shared with the scenario parser).
HELDOUT = SCENARIO_SETS["heldout"]  # the named held-out set (scenarios.py)

#: Training settings of every memory design (those of configs/agents/ppo_memory.yaml).
MEMORY = {"net_arch": [128, 128], "learning_rate": 0.001, "log_std_init": -1.0}
#: Designs by name: PPO hyperparameters over configs/agents/ppo.yaml.
DESIGNS: dict[str, dict[str, Any]] = {
    "paper": {},
    "local_delta": {**MEMORY, "features": {"type": "local_delta", "history": 4, "clock": False}},
    "local_estimate": {**MEMORY, "features": {"type": "local_estimate", "history": 8}},
    "local_estimate_noise": {**MEMORY, "features": {"type": "local_estimate", "history": 8}, "force_noise_rel": 0.02},
    "local_estimate_shaped": {**MEMORY, "features": {"type": "local_estimate", "history": 8}, "force_shaping": 3.0},
    # residual PPO on the estimate_line base (flexdisassembly/data/agents/ppo_residual.yaml)
    "local_residual": {**MEMORY, "features": {"type": "local_residual", "history": 8, "residual_scale": 0.1},
                       "force_shaping": 10.0, "force_noise_rel": [0.0, 0.02]},
}


class RelativeForceNoise:
    """A policy that sees the force reading ``F (1 + sigma N(0, 1))`` (clipped at 0)."""

    def __init__(self, policy: Any, sigma: float, seed: int = 0):
        self.policy, self.sigma = policy, float(sigma)
        self.rng = np.random.default_rng(seed)

    def reset(self, n: int) -> None:
        self.policy.reset(n)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        obs = np.array(obs, dtype=np.float64)
        obs[:, 3] = np.maximum(obs[:, 3] * (1.0 + self.sigma * self.rng.standard_normal(len(obs))), 0.0)
        return self.policy(obs, info)


def evaluate(policy_factory, tests, episodes: int, noise: float) -> dict[str, dict[str, float]]:
    out = {}
    cfg = TaskConfig()
    for test in tests:
        row = {}
        for tag, sigma in (("clean", 0.0), ("noise", noise)) if noise else (("clean", 0.0),):
            policy = policy_factory()
            if sigma:
                policy = RelativeForceNoise(policy, sigma, seed=TEST_SEED)
            m, _ = evaluate_policy(policy, test, episodes, seed=TEST_SEED, config=cfg)
            row[tag] = {"success": m["success_rate"], "force_ratio": m["force_ratio_ideal"], "reward": m["mean_reward"]}
        out[test] = row
    return out


def train_design(name: str, hp: dict[str, Any], out: Path, seeds: int, steps: int, scenario: str,
                 task: dict[str, Any]) -> tuple[list[Path], float]:
    rcs = [RunConfig(algo="ppo", scenario=scenario, steps=steps, seed=s, backend="jax", hyperparameters=hp, task=task)
           for s in range(seeds)]
    dirs = [out / name / f"seed_{s}" for s in range(seeds)]
    t0 = time.perf_counter()
    train_seeds(rcs, dirs, progress=stderr_progress)
    return dirs, time.perf_counter() - t0


def table(results: dict[str, Any], tests, tag: str) -> str:
    designs = [d for d in results if d != "force_feedback"]
    head = "| element | " + " | ".join(f"{d} success | {d} F/ideal" for d in designs) + " | force_feedback success | force_feedback F/ideal |"
    rows = [head, "|" + "---|" * (1 + 2 * len(designs) + 2)]
    for test in tests:
        cells = []
        for d in designs:
            per_seed = [r[test][tag] for r in results[d]["seeds"]]
            s = np.array([p["success"] for p in per_seed])
            f = np.array([p["force_ratio"] for p in per_seed])
            cells.append(f"{s.mean():.2f} ± {s.std():.2f} (min {s.min():.2f}) | {np.nanmean(f):.3f}")
        ff = results["force_feedback"][test][tag]
        rows.append(f"| {test} | " + " | ".join(cells) + f" | {ff['success']:.2f} | {ff['force_ratio']:.3f} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--designs", default="paper,local_delta,local_estimate",
                    help="comma-separated design names (DESIGNS), or NEW=NAME for a variant changed with --set")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--scenario", default="OO")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--noise", type=float, default=0.02, help="relative force noise of the second table (0: no second table)")
    ap.add_argument("--tests", default="table2;heldout", help="test scenarios separated by ;, table2 and heldout expand")
    ap.add_argument("--set", action="append", default=[], metavar="DESIGN.KEY=JSON",
                    help="override a design's hyperparameter for this run, e.g. local_estimate.learning_rate=0.001")
    ap.add_argument("--baselines", default="estimate_line",
                    help="scripted controllers evaluated as rows beside the designs (force_feedback always), separated by ;"
                         " each NAME or LABEL=NAME:JSON_KWARGS, e.g. 'nofreeze=estimate_line:{\"freeze_step\": 51}'")
    ap.add_argument("--run", action="append", default=[], metavar="NAME=RUN_DIR",
                    help="evaluate a finished run folder as one more row (e.g. the universal policy); repeatable")
    args = ap.parse_args()
    out = Path(args.out)
    sets = {"table2": tuple(TABLE2_TEST), "heldout": HELDOUT}
    tests = tuple(t for item in args.tests.split(";") for t in sets.get(item, (item,)))
    designs = {}
    for item in filter(None, args.designs.split(",")):  # NAME, or NEW=NAME for a variant to --set
        new, _, base = item.partition("=")
        designs[new] = json.loads(json.dumps(DESIGNS[base or new]))
    for item in args.set:
        key, _, value = item.partition("=")
        name, _, hp_key = key.partition(".")
        designs[name][hp_key] = json.loads(value)
    results: dict[str, Any] = {}
    cfg = TaskConfig()
    results["force_feedback"] = evaluate(lambda: make_controller("force_feedback", cfg), tests, args.episodes, args.noise)
    for item in filter(None, args.baselines.split(";")):
        label, _, spec = item.rpartition("=") if "=" in item.split(":")[0] else ("", "", item)
        name, _, kw = spec.partition(":")
        kwargs = json.loads(kw) if kw else {}
        results[label or name] = {"scripted": True, "kwargs": kwargs, "seeds": [
            evaluate(lambda n=name, k=kwargs: make_controller(n, cfg, **k), tests, args.episodes, args.noise)]}
    for item in args.run:
        name, _, run_dir = item.partition("=")
        results[name] = {"run": run_dir, "seeds": [evaluate(lambda d=run_dir: load_run_policy(d), tests, args.episodes, args.noise)]}
    for name, hp in designs.items():
        dirs, wall = train_design(name, hp, out, args.seeds, args.steps, args.scenario, {})
        per_seed = [evaluate(lambda d=d: load_run_policy(d), tests, args.episodes, args.noise) for d in dirs]
        results[name] = {"hyperparameters": hp, "train_wall_s": wall, "seeds": per_seed}
        print(f"{name}: trained+loaded in {wall:.0f} s", file=sys.stderr, flush=True)
    cmd = "python studies/memory_agents.py " + " ".join(sys.argv[1:])
    what = (f"PPO (JAX), trained on {args.scenario}, {args.seeds} seeds x {args.steps:,} steps" if designs else
            "Run folders " + ", ".join(item.partition("=")[0] for item in args.run))
    md = (f"`{cmd}`\n\n{what}, "
          f"{args.episodes} test episodes per element (seed {TEST_SEED}); success mean ± std over seeds (min), "
          f"force/ideal mean over seeds.\n\n### Noise-free sensor\n\n{table(results, tests, 'clean')}\n\n"
          + (f"### Force noise {args.noise:.0%} of the force\n\n{table(results, tests, 'noise')}\n" if args.noise else ""))
    atomic_write_json(out / "memory_agents.json", results)
    atomic_write_text(out / "memory_agents.md", md)
    print(md)


if __name__ == "__main__":
    main()
