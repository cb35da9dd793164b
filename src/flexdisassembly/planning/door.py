"""The refrigerator door: its configuration, its grasp points and the MJCF scene built from it.

Cell design (why the door lies flat). A fridge door is 0.6 m x 1.5 m; with its tool at a
fixed orientation the iiwa 14 reaches a shell only about 0.4 m thick (docs/robot.md), so
no single base pose covers the seal of a whole door. As in recycling cells, the door lies
flat on a table, inner side (gasket) up, and the robot stands on a mobile base (an AMR or
a linear axis; modelled as a kinematic base that positions but does not comply) which the
global planner parks at a few *stations* around the door. The tool points down at the
seal (along minus the door normal) and pulls away from the door, so the seal trails from
the fingertips instead of running through the gripper; its yaw follows the seal so the
fingers close across it.

Each grasp point has its own local frame, the frame the local planner works in:
``x`` = the door normal (up, away from the door surface), ``y`` = the seal tangent in the
direction the peel advances, ``z = x cross y`` (in the door plane, toward the door's
interior). The element's preferred direction is ``p = (cos phi, sin phi, 0)`` in that
frame, as in SPEC.md: ``phi > 0`` leans the pull forward over the seal still attached,
``phi < 0`` back over the part already peeled. Corners get their own ``k`` and ``phi``
(the seal's mitred corner is stiffer and leans differently); the tangent of a corner is
the bisector of its two edges.

World frame: z up, the door centred on the z axis, its width along x and its length along
y; the seal runs counter-clockwise seen from above, starting at the corner
``(-x, -y)`` where its free end is.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

SEAL_MODELS = ("analytic", "deformable")
POINT_KINDS = ("straight", "corner")


class DoorConfigError(ValueError):
    """A door configuration has a value outside what is allowed (the message names it)."""


def _number(where: str, value: Any, lo: float, hi: float, *, lo_open: bool = False, integer: bool = False) -> None:
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        kind = "an integer" if integer else "a finite number"
        raise DoorConfigError(f"{where}: must be {kind}, got {value!r}")
    below = value <= lo if lo_open else value < lo
    if below or value > hi:
        left = "(" if lo_open else "["
        raise DoorConfigError(f"{where}: {value!r} is out of range; allowed: {left}{lo:g}, {hi:g}]")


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
        _number(f"{where}.k", self.k, 10.0, 5000.0)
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
    test (``python experiments/door_calibration.py``) and correct for the pull of the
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
        count = sum(_edge_spans(self.door, self.seal.spacing))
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


def door_config_dir() -> Path:
    """The shipped door configs: package data (``flexdisassembly/data/doors``)."""
    return Path(str(resources.files("flexdisassembly") / "data" / "doors"))


DEFAULT_DOOR = "refrigerator"


def load_door(source: str | Path | Mapping[str, Any] | DoorConfig | None = None) -> DoorConfig:
    """A door config from a YAML path, a shipped name (``refrigerator``, ``small``), a
    mapping, or None (the shipped refrigerator door)."""
    if isinstance(source, DoorConfig):
        return source
    if isinstance(source, Mapping):
        return DoorConfig.from_dict(source)
    source = DEFAULT_DOOR if source is None else str(source)
    path = Path(source)
    if not path.is_file():
        shipped = door_config_dir() / f"{source}.yaml"
        if not shipped.is_file():
            names = sorted(p.stem for p in door_config_dir().glob("*.yaml"))
            raise FileNotFoundError(f"--door: {source!r} is neither a file nor a shipped door ({', '.join(names)})")
        path = shipped
    from flexdisassembly.validation import load_yaml

    data = load_yaml(path, "door config") or {}
    try:
        return DoorConfig.from_dict(data)
    except DoorConfigError as exc:
        raise DoorConfigError(f"{path}: {exc}") from None


# -- geometry ----------------------------------------------------------------------------

NORMAL = np.array([0.0, 0.0, 1.0])


def seal_height(door: DoorGeometry, seal: SealConfig) -> float:
    """z of the seal's centreline: on the door's top face (1 mm clear of it)."""
    return door.table_height + door.thickness + seal.radius + 0.001


def seal_path_corners(door: DoorGeometry) -> np.ndarray:
    """The seal's four corners (x, y), counter-clockwise from the free end's corner."""
    a = door.width / 2 - door.seal_inset
    b = door.length / 2 - door.seal_inset
    return np.array([[-a, -b], [a, -b], [a, b], [-a, b]])


def _edge_spans(door: DoorGeometry, spacing: float) -> list[int]:
    c = seal_path_corners(door)
    return [max(1, math.ceil(np.linalg.norm(c[(j + 1) % 4] - c[j]) / spacing - 1e-9)) for j in range(4)]


@dataclass(frozen=True)
class GraspPoint:
    """One grasp point of the seal.

    Attributes:
        index: position in the seal's order (0 at the free end).
        kind: ``"straight"`` or ``"corner"``.
        edge: the door edge it lies on (a corner belongs to the edge it starts).
        position: world position of the seal's centreline there (m).
        frame: 3x3 rotation, columns = the local x (door normal), y (seal tangent),
            z (in-plane, toward the door interior) in world axes.
        element: the configured (effective) element parameters.
        span: length of seal from this point to the next (m).
    """

    index: int
    kind: str
    edge: int
    position: np.ndarray
    frame: np.ndarray
    element: Element
    span: float

    @property
    def normal(self) -> np.ndarray:
        return self.frame[:, 0]

    @property
    def tangent(self) -> np.ndarray:
        return self.frame[:, 1]

    @property
    def inward(self) -> np.ndarray:
        return self.frame[:, 2]

    def preferred_direction(self) -> np.ndarray:
        """The element's preferred direction in world axes."""
        phi = math.radians(self.element.phi_deg)
        return math.cos(phi) * self.normal + math.sin(phi) * self.tangent

    def to_local(self, v: np.ndarray) -> np.ndarray:
        return self.frame.T @ np.asarray(v, dtype=np.float64)

    def to_world(self, v: np.ndarray) -> np.ndarray:
        return self.frame @ np.asarray(v, dtype=np.float64)

    def tool_quat(self) -> np.ndarray:
        """Tool orientation (w, x, y, z) at this point: tool axis down at the seal, fingers
        opening across it (tool x = minus the in-plane normal, tool y = minus the tangent:
        of the two yaws a parallel gripper can take, the one that leaves the iiwa's joint 7
        near mid-range over the extraction envelope, about 45 deg, instead of -135 deg)."""
        import mujoco

        R = np.column_stack([-self.inward, -self.tangent, -self.normal])
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        return q


def local_frame(tangent: np.ndarray) -> np.ndarray:
    t = np.array([tangent[0], tangent[1], 0.0])
    t /= np.linalg.norm(t)
    return np.column_stack([NORMAL, t, np.cross(NORMAL, t)])


def grasp_points(config: DoorConfig) -> list[GraspPoint]:
    """The grasp points in the seal's order, from its free end, counter-clockwise."""
    door, seal = config.door, config.seal
    corners = seal_path_corners(door)
    spans = _edge_spans(door, seal.spacing)
    z = seal_height(door, seal)
    dirs = [(corners[(j + 1) % 4] - corners[j]) / np.linalg.norm(corners[(j + 1) % 4] - corners[j]) for j in range(4)]
    overrides = {p.index: p for p in seal.points}
    out: list[GraspPoint] = []
    for j in range(4):
        length = float(np.linalg.norm(corners[(j + 1) % 4] - corners[j]))
        for m in range(spans[j]):
            xy = corners[j] + dirs[j] * length * m / spans[j]
            kind = "corner" if m == 0 else "straight"
            tangent = dirs[j] + dirs[j - 1] if kind == "corner" else dirs[j]
            base = seal.corner if kind == "corner" else seal.straight
            o = overrides.get(len(out))
            element = Element(base.k if o is None or o.k is None else float(o.k),
                              base.phi_deg if o is None or o.phi_deg is None else float(o.phi_deg))
            out.append(GraspPoint(index=len(out), kind=kind, edge=j, position=np.array([xy[0], xy[1], z]),
                                  frame=local_frame(tangent), element=element, span=length / spans[j]))
    return out


def seal_vertices(config: DoorConfig) -> tuple[np.ndarray, list[int]]:
    """Vertices of the seal's polyline (world, m) and the vertex index of each grasp point.

    ``segments_per_span`` elements per span; the seal ends 1 cm short of its free end
    (the two ends of the gasket meet there).
    """
    pts = grasp_points(config)
    s = config.seal.segments_per_span
    verts, at = [], []
    for i, p in enumerate(pts):
        nxt = pts[(i + 1) % len(pts)].position
        at.append(len(verts))
        for m in range(s):
            verts.append(p.position + (nxt - p.position) * m / s)
    end = pts[0].position - (pts[0].position - pts[-1].position) / np.linalg.norm(pts[0].position - pts[-1].position) * 0.01
    verts.append(end)
    return np.array(verts), at



# -- the MJCF scene ------------------------------------------------------------------------

#: Physics step (s) and integrator: MuJoCo's ``discrete`` integrator is the one that
#: integrates rod elasticity implicitly; the arm runs on it as well (docs/planning.md).
TIMESTEP = 0.002
ROBOT_PREFIX = "iiwa/"


def base_pose_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def build_spec(config: DoorConfig, seal: str = "analytic", *, robot: bool = True, probe: bool = False,
               collision: bool = False):
    """The door cell as an :class:`mujoco.MjSpec`.

    Args:
        seal: ``"analytic"`` (the seal drawn as static capsules; the element's force is
            injected at the gripper), ``"deformable"`` (the rod and its attachments), or
            ``"none"``.
        robot: the iiwa 14 on its mobile base (a mocap body named ``base``).
        probe: a kinematic probe (mocap body ``probe``) with a ``connect`` constraint to
            each grasp point's seal vertex (``probe<i>``, off), for the pull test.
        collision: a collision-checking variant: the arm's geoms collide with the door and
            table only (contype 2 against conaffinity 2), nothing else collides.
    """
    import mujoco

    from flexdisassembly.robot.model import add_backdrop

    if seal not in SEAL_MODELS + ("none",):
        raise ValueError(f"seal: unknown seal model {seal!r}; allowed: {', '.join(SEAL_MODELS)}")
    door, cell = config.door, config.cell
    spec = mujoco.MjSpec()
    spec.modelname = f"flexdisassembly_door_{config.name}"
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    add_backdrop(spec, headlight=(0.35, 0.4), floor_texrepeat=6)
    world = spec.worldbody
    world.add_light(name="key", pos=[1.2, -1.5, 3.0], dir=[-0.3, 0.4, -1.0], diffuse=[0.5, 0.5, 0.5], castshadow=False)
    obstacle = dict(contype=0, conaffinity=2) if collision else dict(contype=1, conaffinity=1)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05], material="floor",
                   contype=0 if collision else 1, conaffinity=0 if collision else 1)
    th = door.table_height
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[door.width / 2 + 0.02, door.length / 2 + 0.02, th / 2],
                   pos=[0, 0, th / 2], rgba=[0.45, 0.42, 0.38, 1], **obstacle)
    world.add_geom(name="door", type=mujoco.mjtGeom.mjGEOM_BOX, size=[door.width / 2, door.length / 2, door.thickness / 2],
                   pos=[0, 0, th + door.thickness / 2], rgba=[0.93, 0.93, 0.9, 1], **obstacle)
    # the door's inner liner (visual): a shallow panel inside the gasket
    inner = [door.width / 2 - door.seal_inset - 0.03, door.length / 2 - door.seal_inset - 0.03]
    world.add_geom(name="liner", type=mujoco.mjtGeom.mjGEOM_BOX, size=[inner[0], inner[1], 0.004],
                   pos=[0, 0, th + door.thickness + 0.004], rgba=[0.82, 0.84, 0.86, 1], contype=0, conaffinity=0)
    pts = grasp_points(config)
    for p in pts:
        world.add_site(name=f"grasp{p.index}", pos=p.position.tolist(), size=[0.006, 0, 0],
                       rgba=[0.1, 0.5, 0.9, 1], group=3)
    z_seal = seal_height(door, config.seal)
    look = np.array([0.0, 0.0, z_seal])
    scale = (door.length + 1.2) / 2.7  # frame the door and the stations around it
    eye = np.array([-1.75 * scale, -0.85 * scale, z_seal + 1.75 * scale])
    world.add_camera(name="overview", pos=eye.tolist(), xyaxes=_look_at(eye, look))
    world.add_camera(name="top", pos=[0.0, 0.0, z_seal + 3.2 * scale], xyaxes=[0, 1, 0, -1, 0, 0])
    if seal == "analytic":
        verts, _ = seal_vertices(config)
        for i in range(len(verts) - 1):
            world.add_geom(name=f"sealvis{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[config.seal.radius, 0, 0],
                           fromto=[*verts[i].tolist(), *verts[i + 1].tolist()], rgba=[0.15, 0.25, 0.55, 1],
                           contype=0, conaffinity=0)
    elif seal == "deformable":
        from flexdisassembly.planning.seal import SEAL_PREFIX, seal_xml

        spec.attach(mujoco.MjSpec.from_string(seal_xml(config)), frame=world.add_frame(), prefix=SEAL_PREFIX)
    if robot:
        from flexdisassembly.robot.model import robot_spec

        base = world.add_body(name="base", mocap=True, pos=[0.0, -door.length / 2 - cell.standoff, z_seal + cell.base_height])
        ped = z_seal + cell.base_height
        # the mobile base: a platform on the floor and a column up to the robot's flange
        base.add_geom(name="platform", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.25, 0.08],
                      pos=[-0.12, 0, -ped + 0.08], rgba=[0.25, 0.27, 0.3, 1], contype=0, conaffinity=0)
        base.add_geom(name="column", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.09, ped / 2 - 0.08],
                      pos=[0, 0, -ped / 2 + 0.08], rgba=[0.4, 0.42, 0.46, 1], contype=0, conaffinity=0)
        spec.attach(robot_spec(), frame=base.add_frame(), prefix=ROBOT_PREFIX)
        if collision:
            for g in spec.geoms:
                if g.name not in ("floor", "table", "door") and g.parent.name.startswith(ROBOT_PREFIX):
                    g.contype, g.conaffinity = 2, 0
    if seal == "deformable":
        from flexdisassembly.planning.seal import SEAL_PREFIX, TIE_SOLREF

        _, at = seal_vertices(config)
        for p, v in zip(pts, at):
            if robot:
                eq = spec.add_equality(name=f"grasp{p.index}", type=mujoco.mjtEq.mjEQ_CONNECT,
                                       objtype=mujoco.mjtObj.mjOBJ_BODY, name1=f"{ROBOT_PREFIX}tool",
                                       name2=f"{SEAL_PREFIX}seal_{v}", active=False)
                eq.data[:3] = [0.0, 0.0, 0.15]  # the TCP in the tool body's frame
                eq.solref = list(TIE_SOLREF)
    if probe:
        world.add_body(name="probe", mocap=True, pos=pts[0].position.tolist())
        if seal == "deformable":
            from flexdisassembly.planning.seal import SEAL_PREFIX, TIE_SOLREF

            _, at = seal_vertices(config)
            for p, v in zip(pts, at):
                eq = spec.add_equality(name=f"probe{p.index}", type=mujoco.mjtEq.mjEQ_CONNECT,
                                       objtype=mujoco.mjtObj.mjOBJ_BODY, name1="probe",
                                       name2=f"{SEAL_PREFIX}seal_{v}", active=False)
                eq.solref = list(TIE_SOLREF)
    return spec


def compile_scene(config: DoorConfig, seal: str = "analytic", **kwargs):
    """Build and compile the cell (:func:`build_spec` arguments). The gripper's and the
    probe's ``connect`` constraints get their anchors set to coincide (the compiler would
    take the offset between the bodies at ``qpos0``): the gripper's at the TCP, the
    probe's at its centre, both on the seal vertex's centre."""
    spec = build_spec(config, seal, **kwargs)
    model = spec.compile()
    for i in range(model.neq):
        name = model.eq(i).name
        if name.startswith("grasp"):
            model.eq_data[i, :6] = [0.0, 0.0, 0.15, 0.0, 0.0, 0.0]
        elif name.startswith("probe"):
            model.eq_data[i, :6] = 0.0
    return model


def door_mjcf(config: DoorConfig, seal: str = "deformable") -> str:
    """The scene's MJCF text (for inspection or for loading elsewhere)."""
    spec = build_spec(config, seal)
    spec.compile()
    return spec.to_xml()


def _look_at(pos, target) -> list[float]:
    forward = np.asarray(target, dtype=np.float64) - np.asarray(pos, dtype=np.float64)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return [*right.tolist(), *up.tolist()]

__all__ = [
    "DEFAULT_DOOR",
    "CellConfig",
    "DoorConfig",
    "DoorConfigError",
    "DoorGeometry",
    "Element",
    "GraspPoint",
    "POINT_KINDS",
    "PointOverride",
    "ProcessConfig",
    "SEAL_MODELS",
    "SealConfig",
    "build_spec",
    "door_config_dir",
    "compile_scene",
    "door_mjcf",
    "grasp_points",
    "load_door",
    "seal_height",
    "seal_path_corners",
    "seal_vertices",
]
