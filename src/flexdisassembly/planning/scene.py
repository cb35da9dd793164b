"""The door cell as a MuJoCo scene: table, door, seal (analytic or deformable), the iiwa
14 on its mobile base, cameras, and the constraints the gripper and the pull-test probe
switch on (MJCF built with ``mujoco.MjSpec``)."""

from __future__ import annotations

import math

import numpy as np

from flexdisassembly.planning.door_config import SEAL_MODELS, DoorConfig
from flexdisassembly.planning.grasp import grasp_points, seal_height, seal_vertices
from flexdisassembly.planning.seal import SEAL_PREFIX, TIE_SOLREF, seal_xml
from flexdisassembly.robot.model import add_backdrop, look_at, robot_spec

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
    import mujoco  # lazy: MuJoCo is the optional `mujoco` extra

    if seal not in SEAL_MODELS + ("none",):
        raise ValueError(f"seal: unknown seal model {seal!r}; allowed: {', '.join(SEAL_MODELS)}")
    spec = mujoco.MjSpec()
    spec.modelname = f"flexdisassembly_door_{config.name}"
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    add_backdrop(spec, headlight=(0.35, 0.4), floor_texrepeat=6)
    # the order of the elements is the model's order of ids: kept as it was in one function
    _add_table_and_door(mujoco, spec.worldbody, config, collision)
    pts = grasp_points(config)
    _add_sites_and_cameras(spec.worldbody, config, pts)
    _add_seal(mujoco, spec, config, seal)
    if robot:
        _add_robot(mujoco, spec, config, collision)
    if seal == "deformable" and robot:
        _add_ties(mujoco, spec, config, pts, name1=f"{ROBOT_PREFIX}tool", kind="grasp", anchor=(0.0, 0.0, 0.15))
    if probe:
        spec.worldbody.add_body(name="probe", mocap=True, pos=pts[0].position.tolist())
        if seal == "deformable":
            _add_ties(mujoco, spec, config, pts, name1="probe", kind="probe")
    return spec


def _add_table_and_door(mujoco, world, config: DoorConfig, collision: bool) -> None:
    """A key light, the floor, the table, the door and its liner (the obstacles of a
    collision-checking variant collide with the arm only)."""
    door = config.door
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


def _add_sites_and_cameras(world, config: DoorConfig, pts) -> None:
    """A site per grasp point (group 3) and the two cameras, framing the door and its stations."""
    for p in pts:
        world.add_site(name=f"grasp{p.index}", pos=p.position.tolist(), size=[0.006, 0, 0],
                       rgba=[0.1, 0.5, 0.9, 1], group=3)
    z_seal = seal_height(config.door, config.seal)
    look = np.array([0.0, 0.0, z_seal])
    scale = (config.door.length + 1.2) / 2.7  # frame the door and the stations around it
    eye = np.array([-1.75 * scale, -0.85 * scale, z_seal + 1.75 * scale])
    world.add_camera(name="overview", pos=eye.tolist(), xyaxes=look_at(eye, look))
    world.add_camera(name="top", pos=[0.0, 0.0, z_seal + 3.2 * scale], xyaxes=[0, 1, 0, -1, 0, 0])


def _add_seal(mujoco, spec, config: DoorConfig, seal: str) -> None:
    """The analytic seal drawn as static capsules, or the deformable rod attached (none: nothing)."""
    world = spec.worldbody
    if seal == "analytic":
        verts, _ = seal_vertices(config)
        for i in range(len(verts) - 1):
            world.add_geom(name=f"sealvis{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[config.seal.radius, 0, 0],
                           fromto=[*verts[i].tolist(), *verts[i + 1].tolist()], rgba=[0.15, 0.25, 0.55, 1],
                           contype=0, conaffinity=0)
    elif seal == "deformable":
        spec.attach(mujoco.MjSpec.from_string(seal_xml(config)), frame=world.add_frame(), prefix=SEAL_PREFIX)


def _add_robot(mujoco, spec, config: DoorConfig, collision: bool) -> None:
    """The iiwa 14 on its mobile base (mocap body ``base``: a platform and a column up to
    the flange); in a collision variant its geoms collide with the door and table only."""
    door, cell = config.door, config.cell
    z_seal = seal_height(door, config.seal)
    base = spec.worldbody.add_body(name="base", mocap=True,
                                   pos=[0.0, -door.length / 2 - cell.standoff, z_seal + cell.base_height])
    ped = z_seal + cell.base_height
    base.add_geom(name="platform", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.25, 0.08],
                  pos=[-0.12, 0, -ped + 0.08], rgba=[0.25, 0.27, 0.3, 1], contype=0, conaffinity=0)
    base.add_geom(name="column", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.09, ped / 2 - 0.08],
                  pos=[0, 0, -ped / 2 + 0.08], rgba=[0.4, 0.42, 0.46, 1], contype=0, conaffinity=0)
    spec.attach(robot_spec(), frame=base.add_frame(), prefix=ROBOT_PREFIX)
    if collision:
        for g in spec.geoms:
            if g.name not in ("floor", "table", "door") and g.parent.name.startswith(ROBOT_PREFIX):
                g.contype, g.conaffinity = 2, 0


def _add_ties(mujoco, spec, config: DoorConfig, pts, *, name1: str, kind: str, anchor=None) -> None:
    """A ``connect`` constraint (off) from body ``name1`` to each grasp point's seal vertex:
    the gripper's (``grasp<i>``, anchored at the TCP) or the pull-test probe's (``probe<i>``)."""
    _, at = seal_vertices(config)
    for p, v in zip(pts, at):
        eq = spec.add_equality(name=f"{kind}{p.index}", type=mujoco.mjtEq.mjEQ_CONNECT,
                               objtype=mujoco.mjtObj.mjOBJ_BODY, name1=name1,
                               name2=f"{SEAL_PREFIX}seal_{v}", active=False)
        if anchor is not None:
            eq.data[:3] = list(anchor)  # the TCP in the tool body's frame
        eq.solref = list(TIE_SOLREF)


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
