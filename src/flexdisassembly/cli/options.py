"""Argument helpers and output shared by the commands."""

from __future__ import annotations

import argparse
import math
from typing import Any, Iterable

from flexdisassembly import scenarios
from flexdisassembly.agents.hyperparams import ALGOS
from flexdisassembly.agents.run_config import agent_config_path
from flexdisassembly.experiments.executors import EXECUTORS, make_executor
from flexdisassembly.task import TaskConfig
from flexdisassembly.validation import EPISODES_MAX, HORIZON_MAX, SEED_MAX, SEEDS_MAX, STEPS_MAX, load_yaml


def scenario_arg(text: str):
    """argparse type: any scenario text, refused with the scenario's own message."""
    try:
        return scenarios.parse(text)
    except scenarios.ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def scenarios_arg(text: str):
    """argparse type (use with ``action="extend"``): a scenario text or a set name
    (``table2``, ``heldout``), as a list of scenarios."""
    try:
        return scenarios.expand(text)
    except scenarios.ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


#: The largest integer an option takes unless it names a tighter maximum (validation's
#: SEED_MAX, EPISODES_MAX, ...): what every library's int32 holds.
INT_MAX = 2**31 - 1


def int_at_least(name: str, lo: int, hi: int = INT_MAX):
    """argparse type: an integer in ``[lo, hi]``, refused with one line naming ``name``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: {text!r} is not an integer; allowed: [{lo:,}, {hi:,}]") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{name}: {value:,} is out of range; allowed: [{lo:,}, {hi:,}]")
        return value

    return parse


def positive_int(name: str, hi: int = INT_MAX):
    return int_at_least(name, 1, hi)


def nonnegative_int(name: str, hi: int = INT_MAX):
    return int_at_least(name, 0, hi)


def seed_int(name: str = "--seed"):
    """argparse type of every ``--seed``: [0, SEED_MAX]."""
    return int_at_least(name, 0, SEED_MAX)


def episodes_int(name: str = "--episodes"):
    """argparse type of every ``--episodes`` of an evaluation: [1, EPISODES_MAX]."""
    return int_at_least(name, 1, EPISODES_MAX)


def steps_int(name: str = "--steps"):
    """argparse type of training steps (``--steps``, ``--checkpoint-every``): [1, STEPS_MAX]."""
    return int_at_least(name, 1, STEPS_MAX)


def seeds_int(name: str = "--seeds"):
    """argparse type of seed counts (``reproduce --seeds``, ``bench --seeds``): [1, SEEDS_MAX]."""
    return int_at_least(name, 1, SEEDS_MAX)


def pixels(name: str):
    """argparse type of a frame's ``--width`` / ``--height``: [16, 4096] pixels, on every simulator."""
    return int_at_least(name, 16, 4096)


def out_path(name: str = "--out"):
    """argparse type of an output path: refused when empty (``--out ""`` would write
    into the current folder) or only blanks."""
    def parse(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{name}: is empty; allowed: a file or folder path")
        return text

    return parse


def name_list(name: str, allowed: tuple[str, ...]):
    """argparse type of a comma-separated subset of ``allowed`` (``--algos``, ``--backends``):
    at least one name, each known, none twice."""
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(x.strip() for x in text.split(","))
        if not text.strip() or "" in names:
            raise argparse.ArgumentTypeError(f"{name}: {text!r} has an empty name; allowed: a comma-separated subset "
                                             f"of {','.join(allowed)}")
        for x in names:
            if x not in allowed:
                raise argparse.ArgumentTypeError(f"{name}: unknown name {x!r}; allowed: {', '.join(allowed)}")
        if len(set(names)) != len(names):
            raise argparse.ArgumentTypeError(f"{name}: {text!r} names one twice; allowed: each of "
                                             f"{', '.join(allowed)} at most once")
        return names

    return parse


def add_executor_options(parser: argparse.ArgumentParser, workers_help: str = "parallel processes (all cores)") -> None:
    """``--executor``, ``--workers``, ``--ray-address``: where the many trainings run."""
    g = parser.add_argument_group("executor")
    g.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local: a process pool here; ray: tasks on a Ray cluster (local)")
    g.add_argument("--workers", type=positive_int("--workers"), default=None, help=workers_help)
    g.add_argument("--ray-address", default=None, metavar="ADDRESS",
                   help="with --executor ray: a running cluster (auto, ray://HOST:10001); default: start a local one")


def add_quiet_option(parser: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress bar or status lines (flexdisassembly.progress), results only."""
    parser.add_argument("--quiet", action="store_true", help="no progress output (bar or status lines)")


def executor_from_args(args: argparse.Namespace, workers: int | None = None):
    return make_executor(args.executor, args.workers if workers is None else workers, ray_address=args.ray_address)


def agent_config_arg(text: str) -> tuple[str, dict[str, Any]]:
    """argparse type for ``ALGO=FILE``: an agent config (e.g. from ``flexdis tune --export``)
    or a shipped config's name (``ppo=ppo_memory``)."""

    algo, sep, path = text.partition("=")
    if not sep or algo not in ALGOS:
        raise argparse.ArgumentTypeError(f"--config: {text!r} is not ALGO=FILE with ALGO one of {', '.join(ALGOS)}")

    try:
        file = agent_config_path(path)
        data = load_yaml(file, "--config") or {}
    except (FileNotFoundError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if not isinstance(data, dict) or "algo" in data:
        raise argparse.ArgumentTypeError(f"--config: {path!r} must be an agent config (a mapping of hyperparameters)")
    return algo, data  # its keys are checked once, against the chosen backend's table (cmd_reproduce)


#: The perturbation options: (flag, task setting, help); each takes a level or LO:HI.
PERTURBATION_OPTIONS = (
    ("--force-noise", "force_noise_std", "force sensor noise sigma, N (0)"),
    ("--force-bias", "force_bias_std", "sensor bias drawn per episode, its sigma, N (0)"),
    ("--force-drift", "force_drift_std", "sensor random-walk drift, N per step (0)"),
    ("--force-lag", "force_lag", "sensor first-order lag coefficient in [0, 1) (0)"),
    ("--force-delay", "force_delay", "sensor delay, whole steps (0)"),
    ("--force-quantum", "force_quantum", "sensor quantum, N (0)"),
    ("--friction", "friction_force", "Coulomb friction of the element, N (0)"),
    ("--hardening", "stiffness_hardening", "stiffness k (1 + h d / d_s), h (0; < 0 softens)"),
    ("--hysteresis", "hysteresis", "elastic loss when unloading, in [0, 1) (0)"),
    ("--tracking-gain", "tracking_gain", "executed / commanded move (1)"),
    ("--force-motion-gain", "force_motion_gain", "sensed offset per m of the step's move, N/m (0; the robot's -40)"),
)


def level_arg(flag: str, setting: str):
    """argparse type: a perturbation level ``X`` or a per-episode range ``LO:HI``, checked
    by :class:`~flexdisassembly.task.TaskConfig` (one line naming the flag and the range)."""
    def parse(text: str):
        parts = text.split(":")
        try:
            values = [int(p) if setting == "force_delay" else float(p) for p in parts]
            value = values[0] if len(values) == 1 else values
            TaskConfig(**{setting: value})
        except ValueError as exc:
            detail = str(exc) if "must be" in str(exc) else f"{text!r} is not a level or LO:HI"
            raise argparse.ArgumentTypeError(detail) from None
        return value

    return parse


def add_task_options(parser: argparse.ArgumentParser) -> None:
    """Task settings that commands expose (the rest keep docs/task.md's defaults)."""
    g = parser.add_argument_group("task settings")
    g.add_argument("--horizon", type=positive_int("--horizon", HORIZON_MAX), default=None, help="steps per episode (50)")
    for flag, setting, text in PERTURBATION_OPTIONS:
        g.add_argument(flag, type=level_arg(flag, setting), default=None, dest=setting, metavar="X|LO:HI", help=text)
    g.add_argument("--reward", choices=("adaptive", "fixed"), default=None, help="reward (adaptive)")
    g.add_argument("--r-min", choices=("symmetric", "zero", "workspace"), default=None, dest="r_min", help="R_min strategy")
    g.add_argument("--force-limit", type=float, default=None, dest="force_limit", help="damage termination above this force, N")


def task_settings(args: argparse.Namespace) -> dict[str, Any]:
    keys = ("horizon", "reward", "r_min", "force_limit") + tuple(setting for _, setting, _ in PERTURBATION_OPTIONS)
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def fmt(value: Any) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.3f}" if abs(value) < 1000 else f"{value:,.0f}"
    return str(value)


def print_table(title: str, columns: list[str], rows: Iterable[list[Any]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, title_justify="left")
    for i, c in enumerate(columns):
        table.add_column(c, justify="left" if i == 0 else "right")
    for row in rows:
        table.add_row(*[fmt(v) for v in row])
    Console(width=160).print(table)
