"""What a training run is: the resolved configuration written into its run folder.

``run.yaml`` holds this :class:`RunConfig`, fully resolved (what ``--config`` can load
back). The rest of the folder (its file names, the same-run guard, ``result.json``) is
:mod:`flexdisassembly.agents.run_folder`'s.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from flexdisassembly import scenarios
from flexdisassembly.agents import hyperparams
from flexdisassembly.agents.hyperparams import ALGOS
from flexdisassembly.agents.run_folder import CURVE_COLUMNS, CURVE_FILE, RESULT_FILE, RUN_FILE, is_finished
from flexdisassembly.io import atomic_write_text
from flexdisassembly.task import TaskConfig
from flexdisassembly.validation import SEED_MAX, STEPS_MAX, check_count, load_yaml

#: Agent backends (who trains): Stable-Baselines3 or the JAX one. Not the simulator an
#: evaluation runs on (``analytic`` / ``mujoco``: :mod:`flexdisassembly.envs.simulators`).
BACKENDS = ("sb3", "jax")
__all__ = ["ALGOS", "BACKENDS", "CURVE_COLUMNS", "CURVE_FILE", "RESULT_FILE", "RUN_FILE", "RunConfig",
           "agent_config_dir", "agent_config_path", "default_hyperparameters", "is_finished", "shipped_agent_configs",
           "shipped_config_algo"]


def agent_config_dir() -> Path:
    """The shipped agent configs: package data (``flexdisassembly/data/agents``), so an
    installed wheel finds them as a checkout does."""
    return Path(str(resources.files("flexdisassembly") / "data" / "agents"))


def shipped_agent_configs() -> list[str]:
    """Names of the shipped agent configs (``ppo``, ``ppo_memory``, ...)."""
    return sorted(f.stem for f in agent_config_dir().glob("*.yaml"))


def agent_config_path(text: str | Path) -> Path:
    """An agent config given as a file path or as a shipped config's name (``ppo_memory``).

    A file that exists wins; otherwise a bare name (no ``/``, no ``.yaml``) is looked up
    among the shipped configs. Raises FileNotFoundError naming both, and the shipped names."""
    path = Path(text)
    if path.is_file():
        return path
    name = str(text)
    if "/" not in name and not name.endswith((".yaml", ".yml")):
        shipped = agent_config_dir() / f"{name}.yaml"
        if shipped.is_file():
            return shipped
    raise FileNotFoundError(
        f"--config: {name!r} is neither a file nor a shipped agent config; shipped: {', '.join(shipped_agent_configs())}"
    )


def shipped_config_algo(text: str | Path) -> str | None:
    """The algorithm a shipped config's name starts with (``ppo_memory`` -> ``ppo``), else None."""
    name = str(text)
    if Path(name).is_file() or "/" in name:
        return None
    head = name.split("_", 1)[0]
    return head if head in ALGOS else None


def default_hyperparameters(algo: str) -> dict[str, Any]:
    """The shipped config of ``algo`` (the paper's Table 1 plus documented choices)."""
    if algo not in ALGOS:
        raise ValueError(f"algo: unknown algorithm {algo!r}; allowed: {', '.join(ALGOS)}")
    return load_yaml(agent_config_dir() / f"{algo}.yaml", "agent config") or {}


@dataclass
class RunConfig:
    """One training run.

    Args:
        algo: ``sac``, ``ddpg`` or ``ppo``.
        scenario: training scenario: any form :func:`flexdisassembly.scenarios.parse` takes
            (a :class:`~flexdisassembly.scenarios.Scenario`, ``SS``, ``k=200:700,phi=-30:30``,
            a scenario file). Resolved once here: the field then holds the canonical text
            (what ``run.yaml`` stores), :attr:`scenario_obj` the parsed scenario.
        steps: environment steps to train (all parallel envs together).
        seed: training seed.
        backend: the agent backend, ``sb3`` or ``jax`` (not the simulator: training runs on
            the analytic task; evaluations pick a simulator with ``--sim``).
        hyperparameters: the agent config (see ``src/flexdisassembly/data/agents/<algo>.yaml``).
        task: :class:`~flexdisassembly.task.TaskConfig` settings that differ from the defaults
            (the reward mode and ``R_min`` strategy live here).
    """

    algo: str
    scenario: str = "SS"
    steps: int = 300_000
    seed: int = 0
    backend: str = "sb3"
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    task: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo: unknown algorithm {self.algo!r}; allowed: {', '.join(ALGOS)}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: unknown agent backend {self.backend!r}; allowed: {', '.join(BACKENDS)}")
        check_count("steps", self.steps, 1, STEPS_MAX)
        check_count("seed", self.seed, 0, SEED_MAX)
        for name in ("hyperparameters", "task"):
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"{name}: must be a mapping, got {type(getattr(self, name)).__name__}")
        if not isinstance(self.scenario, (str, scenarios.Scenario)):
            raise ValueError(f"scenario: must be scenario text such as 'SS', got {type(self.scenario).__name__}")
        self._scenario = scenarios.parse(self.scenario)
        self.scenario = self._scenario.canonical()
        TaskConfig.from_kwargs(**self.task)  # validates
        merged = default_hyperparameters(self.algo)
        merged.update(copy.deepcopy(self.hyperparameters))
        hyperparams.check(self.algo, merged, self.backend)  # keys this backend reads, value ranges
        self.hyperparameters = merged

    @property
    def task_config(self) -> TaskConfig:
        return TaskConfig.from_kwargs(**self.task)

    @property
    def scenario_obj(self) -> scenarios.Scenario:
        """The parsed scenario (parsed once, in ``__post_init__``; again only if ``scenario``
        was reassigned since)."""
        if self._scenario.canonical() != self.scenario:
            self._scenario = scenarios.parse(self.scenario)
        return self._scenario

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def save(self, run_dir: str | Path) -> Path:
        return atomic_write_text(Path(run_dir) / RUN_FILE, yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def load(cls, path: str | Path) -> "RunConfig":
        """From a run folder or a YAML file (unknown keys refused by name)."""
        path = Path(path)
        if path.is_dir():
            path = path / RUN_FILE
        if not path.is_file():
            raise FileNotFoundError(f"run config: {str(path)!r} does not exist")
        data = load_yaml(path, "run config") or {}
        if not isinstance(data, dict):
            raise ValueError(f"run config: {str(path)!r} must hold a mapping of run settings")
        known = {f.name for f in fields(cls)}
        for key in data:
            if key not in known:
                raise ValueError(f"run config: unknown key {str(key)[:40]!r} in {path}; allowed: {', '.join(sorted(known))}")
        if "algo" not in data:
            raise ValueError(f"run config: {str(path)!r} lacks algo; allowed: {', '.join(ALGOS)}")
        return cls(**data)

    def same_run(self, other: "RunConfig") -> bool:
        """Whether two configs describe the same training (for resuming safely)."""
        return self.to_dict() == other.to_dict()

