"""What a training run is: the resolved configuration written into its run folder.

``run.yaml`` holds this :class:`RunConfig`, fully resolved (what ``--config`` can load
back). The rest of the folder (its file names, the same-run guard, ``result.json``) is
:mod:`flexdisassembly.agents.run_folder`'s.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from flexdisassembly import scenarios
from flexdisassembly.agents import agent_config, hyperparams
from flexdisassembly.agents.agent_config import AgentConfig
from flexdisassembly.agents.hyperparams import ALGOS, BACKENDS
from flexdisassembly.agents.run_folder import RUN_FILE
from flexdisassembly.io import atomic_write_text
from flexdisassembly.task import TaskConfig
from flexdisassembly.validation import SEED_MAX, STEPS_MAX, check_count, load_yaml

__all__ = ["RunConfig", "agent_config_dir", "agent_config_path", "default_hyperparameters",
           "read_config", "shipped_agent_configs", "shipped_config_algo"]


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
    """The shipped config of ``algo`` (the paper's Table 1 plus documented choices): a fresh
    copy of the file's mapping, parsed once per process (:func:`read_config`)."""
    if algo not in ALGOS:
        raise ValueError(f"algo: unknown algorithm {algo!r}; allowed: {', '.join(ALGOS)}")
    return read_config(agent_config_dir() / f"{algo}.yaml", "agent config") or {}


#: Parsed config files: (resolved path, what) -> ((mtime_ns, size, inode), data).
_PARSED: dict[tuple[str, str], tuple[tuple[int, int, int], Any]] = {}


def read_config(path: str | Path, what: str) -> Any:
    """A YAML config file's data (a copy), parsed once per process while the file is
    unchanged (same mtime, size and inode): the quick preset builds 20 runs from 3 files,
    and every evaluation reads its run's ``run.yaml`` again."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return load_yaml(path, what)  # its one-line error
    stamp, key = (st.st_mtime_ns, st.st_size, st.st_ino), (str(path.resolve()), what)
    hit = _PARSED.get(key)
    if hit is None or hit[0] != stamp:
        hit = _PARSED[key] = (stamp, load_yaml(path, what))
    return copy.deepcopy(hit[1])


@dataclass(frozen=True)
class RunConfig:
    """One training run, parsed and checked once (here): every field is typed, and the
    rest of the code reads them as they are (``rc.scenario.k``, ``rc.task.horizon``,
    ``rc.hyperparameters.gamma``). Text and mappings exist only at the YAML edge
    (:meth:`to_dict` / :meth:`from_dict`).

    Args:
        algo: ``sac``, ``ddpg`` or ``ppo``.
        scenario: the training :class:`~flexdisassembly.scenarios.Scenario`; any form
            :func:`flexdisassembly.scenarios.parse` takes (``SS``, ``k=200:700,phi=-30:30``, a
            scenario file) is parsed once here. ``run.yaml`` stores its canonical text.
        steps: environment steps to train (all parallel envs together).
        seed: training seed.
        backend: the agent backend, ``sb3`` or ``jax`` (not the simulator: training runs on
            the analytic task; evaluations pick a simulator with ``--sim``).
        hyperparameters: given as a mapping of keys that differ from the shipped config
            (``src/flexdisassembly/data/agents/<algo>.yaml``), or as a typed config; held as
            the typed :class:`~flexdisassembly.agents.agent_config.AgentConfig` of ``algo``,
            checked against the key table for ``backend``.
        task: the :class:`~flexdisassembly.task.TaskConfig` (the reward mode and ``R_min``
            strategy live here); a mapping of settings that differ from the defaults is
            built into one here. ``run.yaml`` stores those differences
            (:meth:`TaskConfig.overrides`).
    """

    algo: str
    scenario: scenarios.Scenario = field(default_factory=lambda: scenarios.parse("SS"))
    steps: int = 300_000
    seed: int = 0
    backend: str = "sb3"
    hyperparameters: AgentConfig = field(default_factory=dict)
    task: TaskConfig = field(default_factory=TaskConfig)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo: unknown algorithm {self.algo!r}; allowed: {', '.join(ALGOS)}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: unknown agent backend {self.backend!r}; allowed: {', '.join(BACKENDS)}")
        check_count("steps", self.steps, 1, STEPS_MAX)
        check_count("seed", self.seed, 0, SEED_MAX)
        if not isinstance(self.hyperparameters, Mapping):
            raise ValueError(f"hyperparameters: must be a mapping, got {type(self.hyperparameters).__name__}")
        if not isinstance(self.task, (TaskConfig, Mapping)):
            raise ValueError(f"task: must be a TaskConfig or a mapping of its settings, got {type(self.task).__name__}")
        if not isinstance(self.scenario, (str, scenarios.Scenario)):
            raise ValueError(f"scenario: must be scenario text such as 'SS', got {type(self.scenario).__name__}")
        object.__setattr__(self, "scenario", scenarios.parse(self.scenario))
        if not isinstance(self.task, TaskConfig):
            object.__setattr__(self, "task", TaskConfig.from_kwargs(**copy.deepcopy(dict(self.task))))  # validates
        object.__setattr__(self, "hyperparameters", self._agent_config(self.hyperparameters))

    def _agent_config(self, hp: Mapping[str, Any]) -> AgentConfig:
        """``hp`` as the typed config of this run's algorithm and backend: a typed config as it
        is (its keys checked for the backend), a mapping merged over the shipped config."""
        if isinstance(hp, AgentConfig):
            if hp.algo != self.algo:
                raise ValueError(f"hyperparameters: a {hp.algo} config given for algo {self.algo!r}")
            hyperparams.check_keys(self.algo, hp, self.backend)
            return agent_config.parse(self.algo, hp, self.backend)
        merged = default_hyperparameters(self.algo)
        merged.update(copy.deepcopy(dict(hp)))
        return agent_config.parse(self.algo, merged, self.backend)

    def to_dict(self) -> dict[str, Any]:
        """The run as plain data: what ``run.yaml`` stores (the agent config's keys as written)."""
        return {"algo": self.algo, "scenario": self.scenario.canonical(), "steps": self.steps, "seed": self.seed,
                "backend": self.backend, "hyperparameters": self.hyperparameters.to_mapping(),
                "task": self.task.overrides()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "run config") -> "RunConfig":
        """From plain data (``run.yaml``'s, a ``--config`` file's): unknown keys refused by name;
        the scenario text and the task mapping become their typed objects."""
        if not isinstance(data, Mapping):
            raise ValueError(f"run config: {source} must hold a mapping of run settings")
        known = [f.name for f in fields(cls)]
        for key in data:
            if key not in known:
                raise ValueError(f"run config: unknown key {str(key)[:40]!r} in {source}; allowed: {', '.join(sorted(known))}")
        if "algo" not in data:
            raise ValueError(f"run config: {source} lacks algo; allowed: {', '.join(ALGOS)}")
        return cls(**data)

    def save(self, run_dir: str | Path) -> Path:
        return atomic_write_text(Path(run_dir) / RUN_FILE, yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def load(cls, path: str | Path) -> "RunConfig":
        """From a run folder or a YAML file (unknown keys refused by name); one parse per
        process while the file is unchanged (:func:`read_config`)."""
        path = Path(path)
        if path.is_dir():
            path = path / RUN_FILE
        if not path.is_file():
            raise FileNotFoundError(f"run config: {str(path)!r} does not exist")
        data = read_config(path, "run config") or {}
        if not isinstance(data, dict):
            raise ValueError(f"run config: {str(path)!r} must hold a mapping of run settings")
        return cls.from_dict(data, str(path))

    def same_run(self, other: "RunConfig") -> bool:
        """Whether two configs describe the same training (for resuming safely)."""
        return self.to_dict() == other.to_dict()
