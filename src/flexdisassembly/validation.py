"""Checks at the boundary: files, hyperparameters and actions refused with one line
naming the field and the allowed range, before they reach the physics or a library's
assert.

* The one checked reader of every data file (scenario, agent config, ``run.yaml``,
  door config, search space, ``result.json``, checkpoint state): :func:`load_yaml`,
  :func:`load_toml`, :func:`load_json` (or :func:`load_data` by suffix). Before anything
  reads the value it caps the file's size (:data:`MAX_BYTES`), the YAML aliases
  (:data:`MAX_ALIASES`: an alias bomb is refused, never expanded), the nesting depth
  (:data:`MAX_DEPTH`) and the number of values once aliases are counted
  (:data:`MAX_VALUES`), so no error path can print an unbounded value. A syntax error
  is ``ValueError("<what>: 'FILE' is not valid YAML (line L, column C: ...)")``.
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

import json
import reprlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: Caps of every data file: bytes, YAML aliases, nesting depth, values (aliases expanded).
MAX_BYTES = 1024 * 1024
MAX_ALIASES = 64
MAX_DEPTH = 32
MAX_VALUES = 100_000


_REPR = reprlib.Repr()  # attributes, not keywords: Python < 3.12
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxtuple = 3, 8, 8, 8
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = 60, 60, 40


def brief(value: Any) -> str:
    """A bounded ``repr`` of a value from a file, for error lines (a long list stays short)."""
    return _REPR.repr(value)


class NonFiniteActionError(ValueError):
    """An action with NaN or infinite components."""


def _source(what: str, source: str) -> str:
    return f"{what}: {source!r} " if source else f"{what}: "


def read_text(path: str | Path, what: str, kind: str = "text") -> str:
    """The text of a data file, refused in one line if missing, over :data:`MAX_BYTES` or not UTF-8."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_BYTES + 1)
    except IsADirectoryError:
        raise ValueError(f"{what}: {str(path)!r} is a folder, not a {kind} file") from None
    except FileNotFoundError:
        raise FileNotFoundError(f"{what}: {str(path)!r} does not exist") from None
    if len(data) > MAX_BYTES:
        raise ValueError(f"{what}: {str(path)!r} is larger than {MAX_BYTES:,} bytes; allowed: at most {MAX_BYTES:,}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{what}: {str(path)!r} is not a text ({kind}) file") from None


def check_structure(value: Any, what: str, source: str = "") -> Any:
    """``value`` if it nests at most :data:`MAX_DEPTH` levels and holds at most
    :data:`MAX_VALUES` values, counting a shared (aliased) value each time it appears."""
    count = 0
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        count += 1
        if count > MAX_VALUES:
            raise ValueError(f"{_source(what, source)}holds more than {MAX_VALUES:,} values; allowed: at most {MAX_VALUES:,}")
        if isinstance(v, (dict, list, tuple)):
            if depth > MAX_DEPTH:
                raise ValueError(f"{_source(what, source)}nests deeper than {MAX_DEPTH} levels; allowed: at most {MAX_DEPTH}")
            items = list(v.keys()) + list(v.values()) if isinstance(v, dict) else v
            stack.extend((x, depth + 1) for x in items)
    return value


class _CappedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses, while composing, more than :data:`MAX_ALIASES`
    aliases or :data:`MAX_DEPTH` levels (before any Python value exists)."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._aliases = 0
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _Cap(f"uses more than {MAX_ALIASES} YAML aliases (*name); allowed: at most {MAX_ALIASES}")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Cap(f"nests deeper than {MAX_DEPTH} levels; allowed: at most {MAX_DEPTH}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _Cap(Exception):
    """A cap of :class:`_CappedLoader` (turned into a one-line ValueError)."""


def load_yaml(path: str | Path, what: str) -> Any:
    """A YAML file through :func:`parse_yaml`, with a one-line error naming it."""
    return parse_yaml(read_text(path, what, "YAML"), what, str(path))


def parse_yaml(text: str, what: str, source: str = "") -> Any:
    """``yaml.safe_load`` with the caps of this module; a one-line ValueError otherwise."""
    if len(text) > MAX_BYTES:
        raise ValueError(f"{_source(what, source)}is longer than {MAX_BYTES:,} characters; allowed: at most {MAX_BYTES:,}")
    loader = None
    try:
        loader = _CappedLoader(text)  # the reader already refuses non-printable characters
        value = loader.get_single_data()
    except _Cap as exc:
        raise ValueError(f"{_source(what, source)}{exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"{_source(what, source)}is not valid YAML ({where}{problem[:200]})") from None
    except (RecursionError, ValueError, TypeError, OverflowError) as exc:  # e.g. a timestamp out of range
        raise ValueError(f"{_source(what, source)}is not valid YAML ({type(exc).__name__}: {str(exc)[:120]})") from None
    finally:
        if loader is not None:
            loader.dispose()
    return check_structure(value, what, source)


def load_toml(path: str | Path, what: str) -> Any:
    return parse_toml(read_text(path, what, "TOML"), what, str(path))


def parse_toml(text: str, what: str, source: str = "") -> Any:
    """``tomllib.loads`` with the caps of this module; a one-line ValueError otherwise."""
    import tomllib

    return _parse_text(text, what, source, "TOML", tomllib.loads, tomllib.TOMLDecodeError,
                       lambda exc: str(exc).splitlines()[0][:200])


def load_json(path: str | Path, what: str) -> Any:
    return parse_json(read_text(path, what, "JSON"), what, str(path))


def parse_json(text: str, what: str, source: str = "") -> Any:
    """``json.loads`` with the caps of this module; a one-line ValueError otherwise."""
    return _parse_text(text, what, source, "JSON", json.loads, json.JSONDecodeError,
                       lambda exc: f"{exc.msg}, line {exc.lineno}, column {exc.colno}")


def _parse_text(text: str, what: str, source: str, kind: str, loads: Any, syntax_error: type, describe: Any) -> Any:
    """``loads(text)`` under the size cap, its syntax errors and deep nesting as one line."""
    if len(text) > MAX_BYTES:
        raise ValueError(f"{_source(what, source)}is longer than {MAX_BYTES:,} characters; allowed: at most {MAX_BYTES:,}")
    try:
        value = loads(text)
    except syntax_error as exc:
        raise ValueError(f"{_source(what, source)}is not valid {kind} ({describe(exc)})") from None
    except RecursionError:
        raise ValueError(f"{_source(what, source)}nests deeper than {MAX_DEPTH} levels; allowed: at most {MAX_DEPTH}") from None
    return check_structure(value, what, source)


def load_data(path: str | Path, what: str) -> Any:
    """A YAML, TOML (``.toml``) or JSON (``.json``) file, checked as above."""
    suffix = Path(path).suffix.lower()
    return {".toml": load_toml, ".json": load_json}.get(suffix, load_yaml)(path, what)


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
