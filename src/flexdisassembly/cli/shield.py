"""``--shield NEWTONS``: the force shield on the commands that run a policy."""

from __future__ import annotations

import argparse
import math
from typing import Any

from flexdisassembly.agents import load_policy
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.envs.simulators import simulator_factory
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.runs import evaluation_config
from flexdisassembly.safety import ForceShield
from flexdisassembly.safety.margin import for_simulator


def newtons(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shield: {text!r} is not a number; allowed: a force limit > 0 N") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"--shield: {value:g} is out of range; allowed: a force limit > 0 N")
    return value


def add_shield_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--shield", type=newtons, default=None, metavar="NEWTONS",
                        help="wrap the policy in the force shield at this limit, N (flexdisassembly.safety; default off)")


def apply_shield(policy: Any, args: argparse.Namespace, config: Any = None) -> Any:
    """``policy`` behind a :class:`~flexdisassembly.safety.ForceShield` when ``--shield`` is
    given, with the margin of the command's ``--sim`` (flexdisassembly.safety.margin)."""
    if getattr(args, "shield", None) is None:
        return policy

    return ForceShield(policy, args.shield, config, margin=for_simulator(getattr(args, "sim", "analytic"), config))


def evaluate_shielded(run_dir: Any, test: Any, episodes: int, *, limit: float, seed: int, env: str,
                      reward: str, task: dict[str, Any] | None = None) -> dict[str, Any]:
    """``evaluate_run``'s metrics for the shielded policy (not cached: the cache keys
    plain runs), plus the largest force of any step (``max_force``)."""
    cfg = evaluation_config(RunConfig.load(run_dir), reward, task=task)
    return shielded_metrics(load_policy(run_dir), cfg, test, episodes, limit=limit, seed=seed, env=env)


def shielded_metrics(policy: Any, cfg: Any, test: Any, episodes: int, *, limit: float, seed: int,
                     env: str) -> dict[str, Any]:
    """The metrics of ``policy`` behind the shield on task ``cfg``, with ``max_force`` and ``shield_limit``."""
    metrics, ro = evaluate_policy(ForceShield(policy, limit, cfg, margin=for_simulator(env, cfg)), test, episodes, seed=seed, config=cfg,
                                  make_env=simulator_factory(env))
    metrics["max_force"] = float(ro.force.max())
    metrics["shield_limit"] = float(limit)
    return metrics
