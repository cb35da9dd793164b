"""The door configuration: geometry, seal, cell and process settings, validated.

The sections of a door YAML (``src/flexdisassembly/data/doors/*.yaml``) as frozen
dataclasses; every value is checked on construction and a bad one raises
:class:`DoorConfigError` naming the setting and its allowed range. Reading the files is
:mod:`~flexdisassembly.planning.door_files`; the grasp points built from a config,
:mod:`~flexdisassembly.planning.grasp`. The door's frames and cell design:
:mod:`flexdisassembly.planning.grasp`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from flexdisassembly.scenarios import K_MAX
from flexdisassembly.validation import brief

SEAL_MODELS = ("analytic", "deformable")
POINT_KINDS = ("straight", "corner")


class DoorConfigError(ValueError):
    """A door configuration has a value outside what is allowed (the message names it)."""


def _number(where: str, value: Any, lo: float, hi: float, *, lo_open: bool = False, integer: bool = False) -> None:
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        kind = "an integer" if integer else "a finite number"
        raise DoorConfigError(f"{where}: must be {kind}, got {brief(value)}")
    below = value <= lo if lo_open else value < lo
    if below or value > hi:
        left = "(" if lo_open else "["
        raise DoorConfigError(f"{where}: {brief(value)} is out of range; allowed: {left}{lo:g}, {hi:g}]")


def _build(cls, data: Any, where: str):
    """Construct dataclass ``cls`` from a mapping, naming unknown keys."""
    if data is None:
        return cls()
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise DoorConfigError(f"{where}: must be a mapping, got {type(data).__name__}")
    known = {f.name for f in fields(cls)}
    for key in data:
        if key not in known:
            raise DoorConfigError(f"{where}.{key}: unknown setting; allowed: {', '.join(sorted(known))}")
    return cls(**{k: v for k, v in data.items()})


@dataclass(frozen=True)
class Element:
    """Element parameters of a grasp point, in the paper's terms: stiffness ``k`` (N/m)
    and preferred direction ``phi_deg`` in the point's local frame."""

    k: float = 300.0
    phi_deg: float = 0.0

    def check(self, where: str) -> None:
        _number(f"{where}.k", self.k, 10.0, K_MAX)  # the task's admitted range
        _number(f"{where}.phi_deg", self.phi_deg, -60.0, 60.0)


@dataclass(frozen=True)
class PointOverride:
    """Element parameters of one grasp point by index (counted from the seal's free end)."""

    index: int
    k: float | None = None
    phi_deg: float | None = None


@dataclass(frozen=True)
class DoorGeometry:
    """The door slab and the table under it (m).

    Args:
        width, length: door size (x, y); default a typical refrigerator door.
        thickness: door slab thickness.
        seal_inset: distance from the door edge to the seal's centreline.
        table_height: height of the table top the door lies on.
    """

    width: float = 0.60
    length: float = 1.50
    thickness: float = 0.06
    seal_inset: float = 0.03
    table_height: float = 0.72

    def check(self) -> None:
        _number("door.width", self.width, 0.1, 2.0)
        _number("door.length", self.length, 0.1, 3.0)
        _number("door.thickness", self.thickness, 0.005, 0.2)
        _number("door.table_height", self.table_height, 0.2, 1.5)
        limit = 0.4 * min(self.width, self.length)
        _number("door.seal_inset", self.seal_inset, 0.0, limit, lo_open=True)

    def seal_corners(self) -> np.ndarray:
        """The seal's four corners (x, y), counter-clockwise from the free end's corner."""
        a = self.width / 2 - self.seal_inset
        b = self.length / 2 - self.seal_inset
        return np.array([[-a, -b], [a, -b], [a, b], [-a, b]])

    def edge_spans(self, spacing: float) -> list[int]:
        """Grasp spans per edge: each edge divided evenly into the fewest spans no longer than ``spacing``."""
        c = self.seal_corners()
        return [max(1, math.ceil(np.linalg.norm(c[(j + 1) % 4] - c[j]) / spacing - 1e-9)) for j in range(4)]


@dataclass(frozen=True)
class SealConfig:
    """The seal, its grasp points and the deformable model's parameters.

    Grasp points: every corner, and each edge divided evenly into the fewest spans no
    longer than ``spacing``.

    Deformable model (``--seal deformable``, see :mod:`~flexdisassembly.planning.seal`):
    a rod of ``segments_per_span`` elements per grasp span with bending and twisting
    stiffness (``young``), inextensible, held at each grasp point by an attachment: an
    anisotropic spring, ``k`` along the point's preferred direction and
    ``stiffness_ratio * k`` across it, which cannot be pushed into the door (a stiff stop,
    ``seat_stiffness_ratio * k``) and lets go once drawn out ``release_distance`` along the
    preferred direction. ``k_scale`` and ``phi_offset_deg`` map a point's configured
    (effective) element onto its attachment spring; they come from the calibration pull
    test (``python studies/door_calibration.py``) and correct for the pull of the
    seal still attached ahead.
    """

    spacing: float = 0.18
    radius: float = 0.006
    mass_per_length: float = 0.25
    young: float = 5.0e6
    rod_damping: float = 0.02
    stretch_stiffness: float = 50.0
    segments_per_span: int = 2
    stiffness_ratio: float = 2.0
    seat_stiffness_ratio: float = 10.0
    release_distance: float = 0.25
    attachment_damping: float = 4.0
    straight: Element = field(default_factory=lambda: Element(300.0, -10.0))
    corner: Element = field(default_factory=lambda: Element(550.0, 20.0))
    points: tuple[PointOverride, ...] = ()
    k_scale: dict = field(default_factory=lambda: {"straight": 1.0, "corner": 1.0})
    phi_offset_deg: dict = field(default_factory=lambda: {"straight": 0.0, "corner": 0.0})

    def __post_init__(self) -> None:
        for name in ("straight", "corner"):
            value = getattr(self, name)
            if not isinstance(value, Element):
                object.__setattr__(self, name, _build(Element, value, f"seal.{name}"))
        pts = []
        for i, p in enumerate(self.points or ()):
            pts.append(p if isinstance(p, PointOverride) else _build(PointOverride, p, f"seal.points[{i}]"))
        object.__setattr__(self, "points", tuple(pts))
        for name in ("k_scale", "phi_offset_deg"):
            value = dict(getattr(self, name) or {})
            for key in value:
                if key not in POINT_KINDS:
                    raise DoorConfigError(f"seal.{name}.{key}: unknown point kind; allowed: {', '.join(POINT_KINDS)}")
            default = 1.0 if name == "k_scale" else 0.0
            object.__setattr__(self, name, {kind: float(value.get(kind, default)) for kind in POINT_KINDS})

    def check(self) -> None:
        _number("seal.spacing", self.spacing, 0.05, 1.0)
        _number("seal.radius", self.radius, 0.001, 0.03)
        _number("seal.mass_per_length", self.mass_per_length, 0.01, 5.0)
        _number("seal.young", self.young, 1e4, 1e10)
        _number("seal.rod_damping", self.rod_damping, 0.0, 1.0)
        _number("seal.stretch_stiffness", self.stretch_stiffness, 0.0, 1e6)
        _number("seal.segments_per_span", self.segments_per_span, 1, 8, integer=True)
        _number("seal.stiffness_ratio", self.stiffness_ratio, 1.0, 20.0)
        _number("seal.seat_stiffness_ratio", self.seat_stiffness_ratio, 1.0, 100.0)
        _number("seal.release_distance", self.release_distance, 0.01, 0.5)
        _number("seal.attachment_damping", self.attachment_damping, 0.0, 100.0)
        self.straight.check("seal.straight")
        self.corner.check("seal.corner")
        for kind in POINT_KINDS:
            _number(f"seal.k_scale.{kind}", self.k_scale[kind], 0.2, 5.0)
            _number(f"seal.phi_offset_deg.{kind}", self.phi_offset_deg[kind], -45.0, 45.0)


@dataclass(frozen=True)
class CellConfig:
    """Where the robot works from and how it moves between points.

    Args:
        standoff: horizontal distance from the robot base axis to the grasp points it
            serves, the base facing the seal (m). 0.5 m with ``base_height`` 0.15 m was
            picked by a reach study (docs/planning.md): from there the arm reaches the
            grasp pose, the approach pose and the extraction envelope (d up to
            ``d_s + 0.1`` within 30 deg of the preferred direction) over about 0.6 m of
            an edge.
        base_height: robot base above the seal plane (m); the base stands on a pedestal.
        approach_height: the gripper comes down onto the seal from this far above (m).
        retreat_height: after releasing, the gripper rises this far above its release
            point before the transfer (m).
        base_speed: speed of the mobile base between stations (m/s).
        joint_speed_scale: fraction of the joint speed limits used by transfers.
        cartesian_speed: speed of the straight approach and retreat moves (m/s).
        grasp_tolerance: the gripper closes only if the seal is within this distance of
            the planned grasp point (m); farther, the grasp fails.
    """

    standoff: float = 0.50
    base_height: float = 0.15
    approach_height: float = 0.10
    retreat_height: float = 0.15
    base_speed: float = 0.5
    joint_speed_scale: float = 0.5
    cartesian_speed: float = 0.2
    grasp_tolerance: float = 0.03

    def check(self) -> None:
        _number("cell.standoff", self.standoff, 0.3, 0.9)
        _number("cell.base_height", self.base_height, -0.5, 0.6)
        _number("cell.approach_height", self.approach_height, 0.02, 0.4)
        _number("cell.retreat_height", self.retreat_height, 0.02, 0.5)
        _number("cell.base_speed", self.base_speed, 0.05, 2.0)
        _number("cell.joint_speed_scale", self.joint_speed_scale, 0.05, 1.0)
        _number("cell.cartesian_speed", self.cartesian_speed, 0.01, 1.0)
        _number("cell.grasp_tolerance", self.grasp_tolerance, 0.001, 0.1)


@dataclass(frozen=True)
class ProcessConfig:
    """The planner manager's rules.

    Args:
        horizon: control steps the local planner gets per extraction attempt (0.2 s each).
        force_limit: an extraction attempt is aborted as soon as the sensed force exceeds
            this (N): the seal (or the door liner) would tear.
        retries: regrasps after a failed attempt before the point is skipped.
    """

    horizon: int = 50
    force_limit: float = 400.0
    retries: int = 1

    def check(self) -> None:
        _number("process.horizon", self.horizon, 1, 1000, integer=True)
        _number("process.force_limit", self.force_limit, 1.0, 1e5)
        _number("process.retries", self.retries, 0, 5, integer=True)


@dataclass(frozen=True)
class DoorConfig:
    """A whole door: geometry, seal, cell and process settings (``src/flexdisassembly/data/doors/*.yaml``)."""

    name: str = "refrigerator"
    door: DoorGeometry = field(default_factory=DoorGeometry)
    seal: SealConfig = field(default_factory=SealConfig)
    cell: CellConfig = field(default_factory=CellConfig)
    process: ProcessConfig = field(default_factory=ProcessConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise DoorConfigError(f"name: must be a non-empty string, got {self.name!r}")
        for fname, cls in (("door", DoorGeometry), ("seal", SealConfig), ("cell", CellConfig), ("process", ProcessConfig)):
            value = getattr(self, fname)
            if not isinstance(value, cls):
                object.__setattr__(self, fname, _build(cls, value, fname))
        self.door.check()
        self.seal.check()
        self.cell.check()
        self.process.check()
        count = sum(self.door.edge_spans(self.seal.spacing))
        for i, p in enumerate(self.seal.points):
            _number(f"seal.points[{i}].index", p.index, 0, count - 1, integer=True)
            Element(p.k if p.k is not None else 300.0, p.phi_deg if p.phi_deg is not None else 0.0).check(
                f"seal.points[{i}]")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "DoorConfig":
        if not isinstance(data, Mapping):
            raise DoorConfigError(f"door config: must be a mapping, got {type(data).__name__}")
        return _build(cls, data, "config")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["seal"]["points"] = [{k: v for k, v in p.items() if v is not None} for p in d["seal"]["points"]]
        return d

    def replace(self, **sections: Mapping[str, Any]) -> "DoorConfig":
        """A copy with some settings changed, e.g. ``replace(seal={"k_scale": {...}})``."""
        d = self.to_dict()
        for section, values in sections.items():
            if section not in d or not isinstance(d[section], dict):
                raise DoorConfigError(f"{section}: not a config section; allowed: door, seal, cell, process")
            d[section].update(values)
        return DoorConfig.from_dict(d)
