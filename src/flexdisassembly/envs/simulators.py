"""Which simulator runs an evaluation: ``--sim {analytic, mujoco}`` on the CLI.

"Simulator" is what the episodes run on; it is not the *agent backend* (``sb3`` or
``jax``, who trains: ``--backend``, :data:`flexdisassembly.agents.hyperparams.BACKENDS`).
Training always runs on the analytic task; any trained policy can be evaluated on
either simulator. ``--env`` is the old spelling of ``--sim`` and still accepted.

``simulator_factory(name)`` returns what :func:`flexdisassembly.evaluation.rollout` takes
as ``make_env``: ``None`` for the analytic task (all episodes at once in the native
vector env) or a factory ``make_env(scenario, **task_settings) -> gymnasium.Env`` of a
single env with the same observation, action and info keys (``mujoco``: the simulated
KUKA LBR iiwa 14, :class:`~flexdisassembly.envs.mujoco_env.FlexibleExtractionMujocoEnv`).
"""

from __future__ import annotations

import argparse
from typing import Any, Callable

from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

SIMULATORS = ("analytic", "mujoco")


def make_mujoco_env(scenario: Any, **settings: Any):
    """A :class:`~flexdisassembly.envs.mujoco_env.FlexibleExtractionMujocoEnv` (task and
    robot settings as keywords); MuJoCo is imported when the env is made (an optional extra)."""
    try:
        return FlexibleExtractionMujocoEnv(scenario, **settings)
    except ModuleNotFoundError as exc:
        if exc.name != "mujoco":
            raise
        raise ImportError(
            f"--sim mujoco needs the MuJoCo extra: pip install -c constraints.txt -e '.[mujoco]' ({exc})"
        ) from exc


def simulator_factory(name: str) -> Callable[..., Any] | None:
    """``make_env`` of simulator ``name`` (None: the analytic vector env)."""
    if name == "analytic":
        return None
    if name == "mujoco":
        return make_mujoco_env
    raise ValueError(f"--sim/--env: unknown simulator {name!r}; allowed: {', '.join(SIMULATORS)}")


def add_simulator_option(parser: argparse.ArgumentParser, default: str = "analytic", help: str = "simulator") -> None:
    """``--sim {analytic,mujoco}`` (``args.sim``), with ``--env``, its old spelling, accepted."""
    parser.add_argument("--sim", "--env", dest="sim", choices=SIMULATORS, default=default,
                        help=f"{help} ({default}; --env is the old spelling)")
