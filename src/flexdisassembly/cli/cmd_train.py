"""``flexdis train``: one training run into a run folder (resumes if interrupted)."""

from __future__ import annotations

from typing import Any

from flexdisassembly.agents import fastest_backend, train
from flexdisassembly.agents.hyperparams import ALGOS, BACKENDS
from flexdisassembly.agents.run_config import RunConfig, agent_config_path, shipped_config_algo
from flexdisassembly.cli.options import (
    add_quiet_option,
    add_task_options,
    out_path,
    scenario_arg,
    seed_int,
    steps_int,
    task_settings,
)
from flexdisassembly.extras import require_backend
from flexdisassembly.validation import load_yaml, parse_yaml


def register(sub) -> None:
    p = sub.add_parser("train", help="train SAC, DDPG or PPO on a scenario")
    p.add_argument("--algo", choices=ALGOS, default=None, help="algorithm (required unless --config is a run.yaml)")
    p.add_argument("--scenario", type=scenario_arg, default=None, help="training scenario (SS)")
    p.add_argument("--steps", type=steps_int(), default=None, help="env steps (300000)")
    p.add_argument("--seed", type=seed_int(), default=None, help="seed (0)")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="agent backend: sb3 or jax (default: the fastest installed, jax if JAX is installed, else sb3, "
                        "as for reproduce; a run.yaml given to --config keeps its own); the simulator is always the "
                        "analytic task")
    p.add_argument("--config", default=None,
                   help="a run.yaml to repeat, an agent config YAML (hyperparameters, e.g. from `flexdis tune --export`), "
                        "or a shipped agent config's name (ppo, ppo_memory, ...; the algorithm then defaults to its prefix)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one hyperparameter (YAML value), e.g. --set learning_rate=0.001")
    p.add_argument("--checkpoint-every", type=steps_int("--checkpoint-every"), default=None,
                   help="env steps (per seed) between checkpoints, both backends (sb3: 50000; jax: every 600 s)")
    p.add_argument("--trust-checkpoint", action="store_true",
                   help="sb3: resume from a checkpoint this user did not write (loads its pickles; docs/reliability.md)")
    p.add_argument("--out", type=out_path(), required=True, help="run folder")
    add_task_options(p)
    add_quiet_option(p)
    p.set_defaults(func=run)


def _overrides(items: list[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set: {item!r} is not KEY=VALUE")
        out[key.strip()] = parse_yaml(value, f"--set {key.strip()}")
    return out


def resolve(args) -> RunConfig:
    base: dict[str, Any] = {}
    if args.config:
        path = agent_config_path(args.config)
        data = load_yaml(path, "--config") or {}
        if not isinstance(data, dict):
            raise ValueError(f"--config: {args.config!r} must hold a mapping")
        if "algo" in data:  # a run.yaml
            base = RunConfig.load(path).to_dict()
        else:  # an agent config: hyperparameters only
            base = {"hyperparameters": data}
            algo = shipped_config_algo(args.config)
            if algo:
                base["algo"] = algo
    if args.algo:
        base["algo"] = args.algo
    if "algo" not in base:
        raise ValueError("--algo: required (sac, ddpg or ppo) unless --config is a run.yaml")
    if args.scenario is not None:
        base["scenario"] = args.scenario  # parsed once, by argparse; RunConfig keeps it and its canonical text
    for key in ("steps", "seed", "backend"):
        if getattr(args, key) is not None:
            base[key] = getattr(args, key)
    base.setdefault("backend", fastest_backend())
    base.setdefault("hyperparameters", {}).update(_overrides(args.set))
    base.setdefault("task", {}).update(task_settings(args))
    return RunConfig(**base)


def run(args) -> int:
    rc = resolve(args)
    require_backend(rc.backend)
    kwargs = {} if args.checkpoint_every is None else {"checkpoint_every": args.checkpoint_every}
    if rc.backend == "sb3" and args.trust_checkpoint:
        kwargs["trust_checkpoint"] = True
    print(f"training {rc.algo} ({rc.backend}) on {rc.scenario.canonical()} for {rc.steps:,} steps, seed {rc.seed} -> {args.out}")
    result = train(rc, args.out, **kwargs)
    print(f"done: {result['steps']:,} steps in {result['wall_s']:.1f} s ({result['steps_per_s']:.0f} steps/s)"
          + (f", resumed from {result['resumed_from']:,}" if result.get("resumed_from") else ""))
    return 0
