"""Wall clock of a memory agent's JAX training against the paper-observation PPO's.

Trains, in this one process and one after the other, a single seed of PPO on OO with
the paper's observation (configs/agents/ppo.yaml) and with ``ppo_memory`` (the
local_estimate features), same steps, and prints both wall clocks (compilation
included, as a user waits for it) and their ratio (docs/benchmarks.md, "Memory
features on the JAX backend"). The order alternates over ``--repeats`` to even out
machine load.

    python benchmarks/memory_training.py --steps 300000 --repeats 2 --json memory_training.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import yaml

from flexdisassembly.agents import RunConfig
from flexdisassembly.agents.jax_backend import train_seeds
from flexdisassembly.agents.run_config import agent_config_path


def one(hp: dict, steps: int, seed: int) -> dict:
    rc = RunConfig(algo="ppo", scenario="OO", steps=steps, seed=seed, backend="jax", hyperparameters=hp)
    with tempfile.TemporaryDirectory() as tmp:
        r = train_seeds([rc], [Path(tmp) / "run"])[0]
    return {"wall_s": r["wall_s"], "compile_s": r["compile_s"], "train_s": r["train_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    memory = yaml.safe_load(agent_config_path("ppo_memory").read_text())
    rows = {"paper": [], "ppo_memory": []}
    for i in range(args.repeats):
        order = [("paper", {}), ("ppo_memory", memory)]
        for name, hp in order if i % 2 == 0 else order[::-1]:
            rows[name].append(one(hp, args.steps, seed=i))
            print(f"{name} repeat {i}: {rows[name][-1]}", flush=True)
    mean = {k: sum(r["wall_s"] for r in v) / len(v) for k, v in rows.items()}
    ratio = mean["ppo_memory"] / mean["paper"]
    print(f"single seed, {args.steps:,} steps on OO: paper {mean['paper']:.1f} s, ppo_memory {mean['ppo_memory']:.1f} s, "
          f"ratio {ratio:.2f} (target <= 2)")
    if args.json:
        Path(args.json).write_text(json.dumps({"steps": args.steps, "runs": rows, "mean_wall_s": mean, "ratio": ratio}, indent=2))


if __name__ == "__main__":
    main()
