"""Search spaces: which hyperparameters a study samples, and how.

A search space is a YAML file (shipped: ``src/flexdisassembly/data/tuning/<algo>.yaml``; any other with
``flexdis tune --space FILE``)::

    params:                      # sampled; only keys the study's backend reads for the algo (agents/hyperparams.py)
      learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
      n_epochs:      {type: int, low: 3, high: 20}
      batch_size:    {type: categorical, choices: [32, 64, 128, 256]}
    fixed: {n_steps: 256}        # optional: set, not sampled (the rest: flexdisassembly/data/agents/<algo>.yaml)
    sampler: {n_startup_trials: 5}                       # TPE: random trials before modelling
    pruner:  {type: successive_halving, reduction_factor: 2, n_warmup_evaluations: 2}

Pruners (``pruner.type``, :data:`PRUNER_TYPES`): ``median`` (Optuna's median pruner: a trial
below the median of the *completed* trials at the same step; ``n_startup_trials`` completed
trials first, never at the first ``n_warmup_evaluations`` evaluations), ``successive_halving``
(asynchronous successive halving: rungs at ``n_warmup_evaluations`` (at least 1) evaluations
times ``reduction_factor`` to the k; a trial goes on only if in the top ``1 / reduction_factor``
of all trials that reached the rung, running ones included) and ``hyperband`` (Optuna's
Hyperband over such brackets). A file without ``type`` gets ``median`` (what spaces meant
before the key existed).

The algorithm's shipped config (the paper's Table 1) must lie inside the space: a
study's first trial is that config, so every study measures the baseline on its own
budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from flexdisassembly.agents.hyperparams import accepted_keys
from flexdisassembly.agents.hyperparams import check as check_hyperparameters
from flexdisassembly.agents.hyperparams import ALGOS
from flexdisassembly.agents.run_config import default_hyperparameters
from flexdisassembly.validation import load_yaml

#: The agent backend of the one-trial-per-process path (:mod:`flexdisassembly.tuning.objective`);
#: ``--backend jax`` trains populations (:mod:`flexdisassembly.tuning.population`).
TUNING_BACKEND = "sb3"
TUNING_BACKENDS = ("jax", "sb3")
PARAM_TYPES = ("float", "int", "categorical")
SECTIONS = ("params", "fixed", "sampler", "pruner")
SAMPLER_KEYS = {"n_startup_trials": 5}
PRUNER_KEYS = {"n_startup_trials": 3, "n_warmup_evaluations": 1}
PRUNER_TYPES = ("median", "successive_halving", "hyperband")
#: The keys beside the legacy ones, with the values a file without them means.
PRUNER_EXTRA = {"type": "median", "reduction_factor": 3}


def tuning_config_dir() -> Path:
    """The shipped search spaces: package data (``flexdisassembly/data/tuning``)."""
    return Path(str(resources.files("flexdisassembly") / "data" / "tuning"))


@dataclass(frozen=True)
class Param:
    """One sampled hyperparameter."""

    name: str
    type: str
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    choices: tuple[Any, ...] = ()

    def suggest(self, trial: Any) -> Any:
        if self.type == "float":
            return trial.suggest_float(self.name, self.low, self.high, log=self.log)
        if self.type == "int":
            return trial.suggest_int(self.name, self.low, self.high, log=self.log)
        return trial.suggest_categorical(self.name, list(self.choices))

    def contains(self, value: Any) -> bool:
        if self.type == "categorical":
            return value in self.choices
        try:
            return self.low <= value <= self.high
        except TypeError:
            return False

    def describe(self) -> str:
        if self.type == "categorical":
            return f"one of {list(self.choices)}"
        return f"[{self.low}, {self.high}]" + (" (log)" if self.log else "")


@dataclass(frozen=True)
class SearchSpace:
    algo: str
    params: tuple[Param, ...]
    fixed: dict[str, Any] = field(default_factory=dict)
    sampler: dict[str, int] = field(default_factory=lambda: dict(SAMPLER_KEYS))
    pruner: dict[str, int] = field(default_factory=lambda: dict(PRUNER_KEYS))
    source: str = ""

    def suggest(self, trial: Any) -> dict[str, Any]:
        """The trial's hyperparameters: ``fixed`` plus one sampled value per param."""
        hp = dict(self.fixed)
        for p in self.params:
            hp[p.name] = p.suggest(trial)
        return hp

    def baseline(self) -> dict[str, Any]:
        """The shipped config's value of every sampled param (the study's trial 0)."""
        defaults = default_hyperparameters(self.algo)
        return {p.name: defaults[p.name] for p in self.params}

    def to_dict(self) -> dict[str, Any]:
        """The space as plain data (travels to workers, stored with the study)."""
        params = {}
        for p in self.params:
            d: dict[str, Any] = {"type": p.type}
            if p.type == "categorical":
                d["choices"] = list(p.choices)
            else:
                d.update(low=p.low, high=p.high, log=p.log)
            params[p.name] = d
        # a pruner of the legacy defaults is written without the newer keys (studies made before them resume)
        pruner = {k: v for k, v in self.pruner.items() if k in PRUNER_KEYS or v != PRUNER_EXTRA[k]}
        return {"params": params, "fixed": dict(self.fixed), "sampler": dict(self.sampler), "pruner": pruner}

    @classmethod
    def from_dict(cls, algo: str, data: Any, source: str = "<dict>", backend: str = TUNING_BACKEND) -> "SearchSpace":
        return _parse(algo, data, source, backend)


def load_space(algo: str, path: str | Path | None = None, backend: str = TUNING_BACKEND) -> SearchSpace:
    """The search space of ``algo``: ``path``, or the shipped ``src/flexdisassembly/data/tuning/<algo>.yaml``;
    every key must be one ``backend`` reads (a key it cannot vary is refused by name)."""
    if algo not in ALGOS:
        raise ValueError(f"algo: unknown algorithm {algo!r}; allowed: {', '.join(ALGOS)}")
    file = Path(path) if path is not None else tuning_config_dir() / f"{algo}.yaml"
    if not file.is_file():
        raise FileNotFoundError(f"--space: {str(file)!r} does not exist")
    data = load_yaml(file, "--space")  # the checked loader: size, alias and depth caps, one-line errors
    return _parse(algo, data, str(file), backend)


def _number(value: Any, where: str, integer: bool) -> float | int:
    if isinstance(value, str):  # YAML 1.1 reads 1e-4 (no dot) as a string
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: {value!r} is not a finite number")
    if integer:
        if float(value) != int(value):
            raise ValueError(f"{where}: {value!r} is not an integer (type int)")
        return int(value)
    return float(value)


def _parse(algo: str, data: Any, source: str, backend: str = TUNING_BACKEND) -> SearchSpace:
    if not isinstance(data, dict):
        raise ValueError(f"search space {source}: must be a mapping with keys {', '.join(SECTIONS)}")
    for key in data:
        if key not in SECTIONS:
            raise ValueError(f"search space {source}: unknown section {key!r}; allowed: {', '.join(SECTIONS)}")
    raw = data.get("params") or {}
    if not isinstance(raw, dict) or not raw:
        raise ValueError(f"search space {source}: 'params' must map at least one hyperparameter to its range")
    if backend not in TUNING_BACKENDS:
        raise ValueError(f"--backend: {backend!r}; allowed: {', '.join(TUNING_BACKENDS)}")
    allowed = accepted_keys(algo, backend)
    params = []
    for name, spec in raw.items():
        where = f"search space {source}: params.{name}"
        if name not in allowed:
            raise ValueError(f"{where}: not a {algo} setting; allowed: {', '.join(allowed)} (what the {backend} backend "
                             "reads: --backend)")
        if not isinstance(spec, dict):
            raise ValueError(f"{where}: must be a mapping like {{type: float, low: 0.1, high: 1}}")
        kind = spec.get("type")
        if kind not in PARAM_TYPES:
            raise ValueError(f"{where}.type: {kind!r}; allowed: {', '.join(PARAM_TYPES)}")
        extra = set(spec) - ({"type", "choices"} if kind == "categorical" else {"type", "low", "high", "log"})
        if extra:
            raise ValueError(f"{where}: unknown key(s) {', '.join(sorted(extra))} for type {kind}")
        if kind == "categorical":
            choices = spec.get("choices")
            if not isinstance(choices, list) or not choices:
                raise ValueError(f"{where}.choices: must be a non-empty list")
            for c in choices:
                if c is not None and not isinstance(c, (bool, int, float, str)):
                    raise ValueError(f"{where}.choices: {c!r} is not a number, string, bool or null")
            params.append(Param(name, kind, choices=tuple(choices)))
            continue
        if "low" not in spec or "high" not in spec:
            raise ValueError(f"{where}: needs low and high")
        low = _number(spec["low"], f"{where}.low", kind == "int")
        high = _number(spec["high"], f"{where}.high", kind == "int")
        log = spec.get("log", False)
        if not isinstance(log, bool):
            raise ValueError(f"{where}.log: must be true or false, got {log!r}")
        if not low < high:
            raise ValueError(f"{where}: low ({low}) must be below high ({high})")
        if log and low <= 0:
            raise ValueError(f"{where}.low: {low} must be > 0 with log: true")
        params.append(Param(name, kind, low, high, log))
    fixed = data.get("fixed") or {}
    if not isinstance(fixed, dict):
        raise ValueError(f"search space {source}: 'fixed' must be a mapping of hyperparameters")
    both = set(fixed) & set(raw)
    if both:
        raise ValueError(f"search space {source}: {', '.join(sorted(both))} both fixed and sampled")
    try:
        check_hyperparameters(algo, fixed, backend)
    except ValueError as exc:
        raise ValueError(f"search space {source}: fixed: {exc}") from None
    sections = {section: _section(data, section, source) for section in ("sampler", "pruner")}
    space = SearchSpace(algo, tuple(params), dict(fixed), sections["sampler"], sections["pruner"], source)
    defaults = default_hyperparameters(algo)
    for p in space.params:
        if p.name not in defaults:
            raise ValueError(f"search space {source}: params.{p.name}: flexdisassembly/data/agents/{algo}.yaml has no value for it "
                             "(the study's first trial is the shipped config)")
        if not p.contains(defaults[p.name]):
            raise ValueError(f"search space {source}: params.{p.name}: the shipped value {defaults[p.name]!r} "
                             f"(Table 1 / flexdisassembly/data/agents/{algo}.yaml) is outside {p.describe()}")
    return space


def _section(data: dict[str, Any], section: str, source: str) -> dict[str, Any]:
    """The ``sampler`` or ``pruner`` settings of a space file, defaults filled in, each checked."""
    defaults = dict(SAMPLER_KEYS) if section == "sampler" else {**PRUNER_KEYS, **PRUNER_EXTRA}
    given = data.get(section) or {}
    if not isinstance(given, dict):
        raise ValueError(f"search space {source}: {section!r} must be a mapping")
    values = dict(defaults)
    for key, value in given.items():
        where = f"search space {source}: {section}.{key}"
        if key not in defaults:
            raise ValueError(f"{where}: unknown; allowed: {', '.join(defaults)}")
        low = 2 if key == "reduction_factor" else 0
        if key == "type":
            if value not in PRUNER_TYPES:
                raise ValueError(f"{where}: {value!r}; allowed: {', '.join(PRUNER_TYPES)}")
        elif isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{where}: must be an integer >= {low}, got {value!r}")
        values[key] = value
    return values
