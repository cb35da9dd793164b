"""Checks at the boundary: files, hyperparameters and actions refused with one line
naming the field and the allowed range, before they reach the physics or a library's
assert.

* :func:`load_yaml` reads a YAML file (scenario, agent config, run.yaml, door config):
  a syntax error is ``ValueError("<what>: 'FILE' is not valid YAML (line L, column C: ...)")``.
* the agent config's keys and value ranges are checked by the table of
  :mod:`flexdisassembly.agents.hyperparams`;
* :func:`finite_actions`: a NaN or infinite action is refused
  (:class:`NonFiniteActionError`, a ``ValueError``) by every env, so it can never
  poison an episode's state;
* the documented maxima of counts (:data:`SEED_MAX`, :data:`EPISODES_MAX`, ...) and
  :func:`check_count`: a count beyond what memory or an RNG can hold is one line, never
  a ``MemoryError`` or ``OverflowError`` from deep inside.
"""

from __future__ import annotations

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


# -- counts -------------------------------------------------------------------------------
#: Seeds, everywhere (``--seed``, ``run.yaml``): 2**30, so that every generator takes
#: them (SB3 wants < 2**32, JAX int32) with room for seed + episode or seed index.
SEED_MAX = 2**30
#: Test episodes of one evaluation, and steps of one episode (``horizon``).
EPISODES_MAX = 1_000_000
HORIZON_MAX = 10_000
#: ``episodes * (horizon + 1)`` of one rollout: its traces are kept per step (about 80
#: bytes each), so this caps them at about 1.6 GB.
ROLLOUT_STEPS_MAX = 20_000_000
#: Training steps of one run, and seeds of one configuration (``reproduce``, ``bench``).
STEPS_MAX = 10**9
SEEDS_MAX = 1_000


def check_count(name: str, value: Any, lo: int, hi: int) -> int:
    """``value`` as an int in ``[lo, hi]``, else ``ValueError("NAME: ... allowed: [lo, hi]")``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}: must be an integer in [{lo:,}, {hi:,}], got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{name}: {int(value):,} is out of range; allowed: [{lo:,}, {hi:,}]")
    return int(value)
