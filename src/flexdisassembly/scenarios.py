"""Scenarios: which elements (elastic constant ``k``, extraction angle ``phi``) an
episode draws (paper section 4.2.1).

Presets: ``S`` structured (k 200, phi 0), ``O`` operation range (k U[200, 700], phi
U[-30, 30]), ``U`` unexplored (k 1000, phi 60). Two letters mix them, k-letter first:
``UO`` takes k from U and the direction from O. These forms are accepted everywhere::

    S        SS   OO   UO   OU   UU         presets (S = SS, O = OO, U = UU)
    k=450,phi=-20                           fixed values
    k=200:700,phi=-30:30                    uniform ranges lo:hi
    k=U,phi=O                               a preset letter per field
    path/to/scenario.yaml | .toml           a file {k: 450 | [lo, hi] | "U", phi: ..., name: ...}

Every form is resolved once, by :func:`parse`, into a :class:`Scenario` (a frozen
value: two scenarios are equal when they draw the same elements). It has one text for
machines, :meth:`Scenario.canonical` (the preset letters when the values are a preset's,
else ``k=...,phi=...``): what a run folder's ``run.yaml`` stores, what evaluation cache
keys and file names are made of, and what a command hands to another;
``parse(s.canonical()) == s`` for every scenario. People read :meth:`Scenario.describe`;
``name`` is the label a table shows (the text or file it was given as).

The task admits ``phi`` in [-90, 90] deg: the half-space in front of the door (beyond,
``p`` would point into the door; docs/task.md). Invalid input raises
:class:`ScenarioError` naming the field, the value and what is allowed. Named sets of
test scenarios (:data:`SCENARIO_SETS`: ``table2``, ``heldout``) expand with
:func:`expand`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from flexdisassembly.validation import brief, load_toml, load_yaml

#: Admitted extraction directions: |phi| <= 90 deg, the half-space in front of the door
#: (p = (cos phi, sin phi, 0) with cos phi >= 0); beyond it p points into the door.
PHI_LIMIT_DEG = 90.0


class ScenarioError(ValueError):
    """A scenario was given a value outside what is allowed."""


@dataclass(frozen=True)
class Range:
    """A closed interval ``[lo, hi]``, sampled uniformly; ``lo == hi`` is a fixed value."""

    lo: float
    hi: float

    @property
    def fixed(self) -> bool:
        return self.lo == self.hi

    def sample(self, u: Any) -> Any:
        """Map uniforms ``u`` in [0, 1) into the interval."""
        return uniform(self.lo, self.hi - self.lo, u)

    def contains(self, x: Any) -> Any:
        return (np.asarray(x) >= self.lo) & (np.asarray(x) <= self.hi)

    def text(self) -> str:
        return _fmt(self.lo) if self.fixed else f"{_fmt(self.lo)}:{_fmt(self.hi)}"


def uniform(lo: Any, span: Any, u: Any) -> Any:
    """``lo + span u``: uniforms ``u`` in [0, 1) mapped into ``[lo, lo + span]``. One formula
    for :meth:`Range.sample` and for the JAX env, where ``lo`` and ``span`` are data (so one
    compiled program serves every scenario)."""
    return lo + span * u


def _fmt(x: float) -> str:
    """Shortest text that reads back as the same float (``200``, ``12.5``; ``123.4567``,
    which ``%g`` alone would round to ``123.457``)."""
    x = float(x) + 0.0  # -0.0 -> 0.0: one text for equal values
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


@dataclass(frozen=True)
class Scenario:
    """Distribution of elements: ``k`` (N/m) and ``phi`` (deg), each fixed or a range.

    ``name`` labels it in tables and logs (the text it was given as, a file's ``name`` key
    or stem); it takes no part in equality: ``parse("S") == parse("k=200,phi=0")``."""

    k: Range
    phi_deg: Range
    name: str = dataclasses.field(default="", compare=False)

    def __post_init__(self) -> None:
        _check_range("k", self.k, low=0.0, low_open=True, high=K_MAX, allowed=f"k in (0, {K_MAX:g}] (N/m)")
        _check_range(
            "phi",
            self.phi_deg,
            low=-PHI_LIMIT_DEG,
            low_open=False,
            high=PHI_LIMIT_DEG,
            allowed=f"phi in [-{PHI_LIMIT_DEG:g}, {PHI_LIMIT_DEG:g}] (deg, the half-space in front of the door)",
        )
        if not self.name:
            object.__setattr__(self, "name", self.canonical())

    @property
    def k_max(self) -> float:
        return self.k.hi

    def sample(self, u_k: Any, u_phi: Any) -> tuple[Any, Any]:
        """Elements ``(k, phi_deg)`` from uniforms in [0, 1)."""
        return self.k.sample(u_k), self.phi_deg.sample(u_phi)

    def canonical(self) -> str:
        """The scenario's one text for files and keys: a preset's letters (``SS``, ``UO``)
        when its values are a preset's, else ``k=...,phi=...``. Equal scenarios give the
        same text, and ``parse(s.canonical()) == s``; ``run.yaml`` stores it, evaluation
        cache keys and file names are made of it."""
        for a, k in PRESET_K.items():
            for b, phi in PRESET_PHI.items():
                if (self.k, self.phi_deg) == (k, phi):
                    return a + b
        return f"k={self.k.text()},phi={self.phi_deg.text()}"

    def describe(self) -> str:
        """For people: the label and the values with their units."""
        return f"{self.name}: k {self.k.text()} N/m, phi {self.phi_deg.text()} deg"

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "k": [self.k.lo, self.k.hi],
            "phi": [self.phi_deg.lo, self.phi_deg.hi],
        }


def _check_range(field: str, r: Range, *, low: float, low_open: bool, high: float, allowed: str) -> None:
    for end, v in (("lo", r.lo), ("hi", r.hi)):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ScenarioError(f"{field}: {brief(v)} is not a finite number; allowed: {allowed}")
        if (v <= low if low_open else v < low) or v > high:
            where = "" if r.lo == r.hi else f" (the {end} end of range {r.lo:g}:{r.hi:g})"
            raise ScenarioError(f"{field}: {v:g}{where} is out of range; allowed: {allowed}")
    if r.lo > r.hi:
        raise ScenarioError(f"{field}: range {r.lo:g}:{r.hi:g} has lo > hi; allowed: lo <= hi")


#: Largest element stiffness accepted (N/m): the physical range the task is documented
#: for (docs/task.md: the presets span 200-1,000, the held-out set and the universal
#: policy's training range 10-1,500). Beyond it nothing was validated: the MuJoCo arm
#: goes unstable from about 5,000 N/m, and k = 1e5 starts the analytic task at 1,582 N.
K_MAX = 1500.0

#: Per-field preset values, by letter (paper section 4.2.1).
PRESET_K = {"S": Range(200.0, 200.0), "O": Range(200.0, 700.0), "U": Range(1000.0, 1000.0)}
PRESET_PHI = {"S": Range(0.0, 0.0), "O": Range(-30.0, 30.0), "U": Range(60.0, 60.0)}
PRESET_NAMES = {"S": "structured", "O": "operation range", "U": "unexplored"}
#: The Table 2 combinations: training in {SS, OO}, testing in {SS, OO, UO, OU, UU}.
TABLE2_TRAIN = ("SS", "OO")
TABLE2_TEST = ("SS", "OO", "UO", "OU", "UU")
#: Named sets of test scenarios, accepted wherever several test scenarios are
#: (``flexdis evaluate --test heldout``, ``flexdis baseline NAME --scenario table2``).
#: ``heldout``: fixed elements spanning k in [10, 1500] N/m and the admitted directions,
#: none of them in a training preset (docs/generalisation.md).
SCENARIO_SETS: dict[str, tuple[str, ...]] = {
    "table2": TABLE2_TEST,
    "heldout": (
        "k=10,phi=0", "k=50,phi=-60", "k=150,phi=75", "k=300,phi=-90", "k=600,phi=90",
        "k=800,phi=45", "k=1200,phi=-45", "k=1500,phi=-85", "k=1500,phi=10",
    ),
}

_LETTERS = "".join(PRESET_K)
_FIELDS = {"k": PRESET_K, "phi": PRESET_PHI}
_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"


def preset(name: str) -> Scenario:
    """A preset by letters: ``S``, ``O``, ``U`` or a k-letter + direction-letter pair."""
    if name.strip().lower() in SCENARIO_SETS:
        raise ScenarioError(f"scenario: {name.strip()!r} is a scenario set ({len(SCENARIO_SETS[name.strip().lower()])} "
                            "scenarios); allowed here: one scenario (sets are taken by evaluate --test, baseline --scenario)")
    key = name.strip().upper()
    if len(key) == 1:
        key = key * 2
    if len(key) != 2 or any(c not in _LETTERS for c in key):
        raise ScenarioError(
            f"scenario: unknown preset {name!r}; allowed: one of {', '.join(_LETTERS)} or two of them "
            f"(k-letter then direction-letter, e.g. SS, OO, UO, OU, UU)"
        )
    return Scenario(PRESET_K[key[0]], PRESET_PHI[key[1]], name=key)


def _parse_value(field: str, raw: Any) -> Range:
    allowed = f"a number, lo:hi, [lo, hi] or a preset letter ({', '.join(_LETTERS)})"
    if isinstance(raw, bool):
        raise ScenarioError(f"{field}: {brief(raw)} is not a number; allowed: {allowed}")
    if isinstance(raw, (int, float)):
        return Range(float(raw), float(raw))
    if isinstance(raw, (list, tuple)):
        if len(raw) == 1:
            raw = [raw[0], raw[0]]
        if len(raw) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw):
            raise ScenarioError(f"{field}: {brief(raw)} is not [lo, hi]; allowed: {allowed}")
        return Range(float(raw[0]), float(raw[1]))
    if isinstance(raw, str):
        text = raw.strip()
        if text.upper() in _FIELDS[field]:
            return _FIELDS[field][text.upper()]
        if re.fullmatch(_NUMBER, text):
            return Range(float(text), float(text))
        m = re.fullmatch(rf"({_NUMBER})\s*:\s*({_NUMBER})", text)
        if m:
            return Range(float(m.group(1)), float(m.group(2)))
    raise ScenarioError(f"{field}: {brief(raw)} is not understood; allowed: {allowed}")


def from_mapping(data: Mapping[str, Any], name: str = "") -> Scenario:
    """A scenario from ``{"k": ..., "phi": ..., "name": ...}`` (file or CLI fields)."""
    unknown = sorted(set(data) - {"k", "phi", "name"})
    if unknown:
        raise ScenarioError(f"scenario: unknown key {brief(unknown[0])}; allowed keys: k, phi, name")
    given = {"k": "200", "phi": "0", **{f: data[f] for f in ("k", "phi") if f in data}}
    Scenario(_parse_value("k", given["k"]), _parse_value("phi", given["phi"]))  # a bad given value is named first
    for field in ("k", "phi"):
        if field not in data:
            raise ScenarioError(f"scenario: missing key {field!r}; both k and phi are required")
    return Scenario(_parse_value("k", data["k"]), _parse_value("phi", data["phi"]), name=str(data.get("name", name)))


def load(path: str | Path) -> Scenario:
    """A scenario from a YAML or TOML file."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"scenario: file {str(path)!r} does not exist")
    try:  # the checked loader: size, alias and depth caps, one-line errors
        data = load_toml(path, "scenario") if path.suffix.lower() == ".toml" else load_yaml(path, "scenario")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario: file {str(path)!r} must hold a mapping with keys k and phi")
    return from_mapping(data, name=path.stem)


def parse(spec: str | Scenario | Mapping[str, Any]) -> Scenario:
    """Any accepted scenario form (text, file path, mapping or a Scenario) to a Scenario."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, Mapping):
        return from_mapping(spec)
    if not isinstance(spec, str):
        raise ScenarioError(f"scenario: {spec!r} is not a scenario; allowed: text such as 'SS' or 'k=450,phi=-20'")
    text = spec.strip()
    if text.lower().endswith((".yaml", ".yml", ".toml")):
        return load(text)
    if "=" not in text:
        return preset(text)
    fields: dict[str, str] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        key = key.strip().lower()
        if not sep:
            raise ScenarioError(f"scenario: {part.strip()!r} is not key=value; allowed keys: k, phi")
        if key not in ("k", "phi"):
            raise ScenarioError(f"scenario: unknown key {key!r}; allowed keys: k, phi")
        if key in fields:
            raise ScenarioError(f"scenario: key {key!r} given twice")
        fields[key] = value
    return from_mapping(fields, name=text.replace(" ", ""))


def canonical(spec: str | Scenario | Mapping[str, Any]) -> str:
    """The canonical text (:meth:`Scenario.canonical`) of any accepted scenario form."""
    return parse(spec).canonical()


def expand(spec: str | Scenario | Mapping[str, Any]) -> list[Scenario]:
    """The scenarios of a set name (:data:`SCENARIO_SETS`), or ``[parse(spec)]``."""
    if isinstance(spec, str) and spec.strip().lower() in SCENARIO_SETS:
        return [parse(text) for text in SCENARIO_SETS[spec.strip().lower()]]
    return [parse(spec)]


def presets() -> list[Scenario]:
    """The three base presets and the Table 2 mixes, for listing."""
    names = ["S", "O", "U"] + [n for n in TABLE2_TEST if n[0] != n[1]]
    return [preset(n) for n in names]
