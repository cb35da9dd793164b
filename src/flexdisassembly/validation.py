"""Checks at the boundary: files, hyperparameters and actions refused with one line
naming the field and the allowed range, before they reach the physics or a library's
assert.

* :func:`load_yaml` reads a YAML file (scenario, agent config, run.yaml, door config):
  a syntax error is ``ValueError("<what>: 'FILE' is not valid YAML (line L, column C: ...)")``.
* :func:`check_hyperparameter_values`: physical and algorithmic ranges of the agent
  config (``gamma`` in (0, 1], batch sizes >= 1, ``learning_rate`` a positive number...).
* :func:`finite_actions`: a NaN or infinite action is refused
  (:class:`NonFiniteActionError`, a ``ValueError``) by every env, so it can never
  poison an episode's state.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


class NonFiniteActionError(ValueError):
    """An action with NaN or infinite components."""


def load_yaml(path: str | Path, what: str) -> Any:
    """``yaml.safe_load`` of a file, with a one-line error naming it."""

    path = Path(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ValueError(f"{what}: {str(path)!r} is not a text (YAML) file") from None
    return parse_yaml(text, what, str(path))


def parse_yaml(text: str, what: str, source: str = "") -> Any:
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        src = f"{source!r} " if source else ""
        raise ValueError(f"{what}: {src}is not valid YAML ({where}{problem})") from None


# -- hyperparameters ---------------------------------------------------------------------
def _number(key: str, v: Any) -> float:
    if isinstance(v, bool):
        raise ValueError(f"hyperparameters: {key} must be a number, got {v!r}")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"hyperparameters: {key} must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"hyperparameters: {key} must be a finite number, got {v!r}")
    return x


def _int(key: str, v: Any, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise ValueError(f"hyperparameters: {key} must be an integer >= {lo}, got {v!r}")
    return int(v)


def _interval(key: str, v: Any, lo: float, hi: float, lo_open: bool, text: str) -> None:
    x = _number(key, v)
    if (x <= lo if lo_open else x < lo) or x > hi:
        raise ValueError(f"hyperparameters: {key} must be in {text}, got {v!r}")


def check_hyperparameter_values(algo: str, hp: dict[str, Any]) -> None:
    """Value ranges of an agent config (the keys themselves are checked by the backends)."""
    inf = math.inf
    if "learning_rate" in hp:
        _interval("learning_rate", hp["learning_rate"], 0.0, inf, True, "(0, inf)")
    if "gamma" in hp:
        _interval("gamma", hp["gamma"], 0.0, 1.0, True, "(0, 1]")
    if "tau" in hp:
        _interval("tau", hp["tau"], 0.0, 1.0, True, "(0, 1]")
    if "gae_lambda" in hp:
        _interval("gae_lambda", hp["gae_lambda"], 0.0, 1.0, False, "[0, 1]")
    for key in ("clip_range", "max_grad_norm"):
        if key in hp:
            _interval(key, hp[key], 0.0, inf, True, "(0, inf)")
    for key in ("vf_coef", "action_noise_std"):
        if key in hp:
            _interval(key, hp[key], 0.0, inf, False, "[0, inf)")
    if "ent_coef" in hp and not (isinstance(hp["ent_coef"], str) and hp["ent_coef"].startswith("auto")):
        _interval("ent_coef", hp["ent_coef"], 0.0, inf, False, "[0, inf) or 'auto'")
    for key in ("buffer_size", "n_steps", "n_epochs", "n_envs"):
        if key in hp:
            _int(key, hp[key], 1)
    if "batch_size" in hp:
        # SB3's PPO normalises advantages per minibatch: it needs at least 2 samples
        _int("batch_size", hp["batch_size"], 2 if algo == "ppo" else 1)
    if "learning_starts" in hp:
        _int("learning_starts", hp["learning_starts"], 0)
    if "train_freq" in hp:
        tf = hp["train_freq"]
        if isinstance(tf, (list, tuple)):
            if len(tf) != 2 or tf[1] not in ("step", "episode"):
                raise ValueError(f"hyperparameters: train_freq must be an integer >= 1 or [n, 'step'|'episode'], got {tf!r}")
            _int("train_freq", tf[0], 1)
        else:
            _int("train_freq", tf, 1)
    if "gradient_steps" in hp and hp["gradient_steps"] != -1:
        _int("gradient_steps", hp["gradient_steps"], 1)
    if "net_arch" in hp:
        arch = hp["net_arch"]
        if not isinstance(arch, (list, tuple)) or not arch or any(
                isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in arch):
            raise ValueError(f"hyperparameters: net_arch must be a list of integers >= 1, got {arch!r}")
    if "normalize_observations" in hp and not isinstance(hp["normalize_observations"], bool):
        raise ValueError(f"hyperparameters: normalize_observations must be true or false, got {hp['normalize_observations']!r}")
    if algo == "ppo" and "n_steps" in hp and hp.get("n_steps", 1) * hp.get("n_envs", 1) < 2:
        raise ValueError("hyperparameters: n_steps * n_envs must be >= 2 for PPO")


# -- actions -------------------------------------------------------------------------------
def finite_actions(action: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``action`` as float64, refused if any component is NaN or infinite (or of the wrong size)."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action: {action!r} is not numeric; allowed: 3 numbers in [-1, 1] per episode") from None
    if shape is not None:
        if a.size != int(np.prod(shape)):
            raise ValueError(f"action: got {a.size} values, expected shape {shape}")
        a = a.reshape(shape)
    if not np.isfinite(a).all():
        raise NonFiniteActionError(
            "action: NaN or infinite components are refused; allowed: finite numbers (clipped to [-1, 1])"
        )
    return a
