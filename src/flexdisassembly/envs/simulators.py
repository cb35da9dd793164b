"""Which simulator runs an evaluation: ``--sim {analytic, mujoco}`` on the CLI.

"Simulator" is what the episodes run on; it is not the *agent backend* (``sb3`` or
``jax``, who trains: ``--backend``, :data:`flexdisassembly.agents.hyperparams.BACKENDS`).
Training always runs on the analytic task; any trained policy can be evaluated on
either simulator. ``--env``, the old spelling of ``--sim``, is refused with a hint.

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
    raise ValueError(f"--sim: unknown simulator {name!r}; allowed: {', '.join(SIMULATORS)}")


def renamed(new: str) -> type[argparse.Action]:
    """The action of a retired option: an argparse error naming its new spelling, exit 2
    (``--env was renamed --sim``)."""
    class Renamed(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            parser.error(f"{option_string} was renamed {new}")

    return Renamed


def add_simulator_option(parser: argparse.ArgumentParser, default: str = "analytic", help: str = "simulator") -> None:
    """``--sim {analytic,mujoco}`` (``args.sim``); ``--env``, its old spelling, is refused
    with a one-line hint."""
    parser.add_argument("--sim", dest="sim", choices=SIMULATORS, default=default, help=f"{help} ({default})")
    parser.add_argument("--env", action=renamed("--sim"), nargs="?", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
