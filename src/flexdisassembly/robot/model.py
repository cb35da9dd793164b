"""The robot cell in MuJoCo: the iiwa 14 model, where it stands, and the scene around it.

The robot is one MJCF file (``iiwa14.xml``, sources cited inside) loaded as an
:class:`mujoco.MjSpec`, so a bigger scene (the door of a later issue) can attach it
with its own prefix: ``scene.attach(robot_spec(), frame=..., prefix="iiwa/")``.
:func:`scene_spec` is the cell of the extraction task: floor, light, cameras, the
grasp point G, and the robot at the origin of the world.

World frame = robot base frame: z up, x the door normal (the direction ``phi = 0`` of
docs/task.md), so the task's coordinates ``e = TCP - G`` share the analytic env's axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import numpy as np

from flexdisassembly.robot.kinematics import JOINT_LIMITS, TORQUE_LIMITS

ROBOT_FILE = "iiwa14.xml"
JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 8))
ROBOT_PREFIX = "iiwa/"

#: Joint servo stiffness (N m/rad) and damping (N m s/rad). Stiff enough that the arm
#: holds a few hundred newtons at the TCP within a few millimetres before the Cartesian
#: loop removes the rest; damped near critically for link + armature inertia.
SERVO_KP = np.array([20000.0, 20000.0, 10000.0, 10000.0, 4000.0, 2000.0, 2000.0])
SERVO_KV = np.array([400.0, 400.0, 150.0, 150.0, 50.0, 30.0, 30.0])

#: Physics step (s).
DEFAULT_TIMESTEP = 0.002


@dataclass(frozen=True)
class RobotLayout:
    """Where the task sits relative to the robot.

    Args:
        grasp_point: G in the world (= robot base) frame, m. The default, 0.35 m in
            front of the base axis and 0.90 m above the floor, was picked by a
            reachability and joint-load study (``python studies/robot_workspace.py``,
            docs/robot.md): from there the TCP reaches, at fixed orientation and inside
            the joint limits, all of the horizontal sector within 0.5 m of G that the
            scenarios use (phi -60..105 deg), the whole extraction circle ``d = d_s``
            and 96 % of a 0.15 m ball around G, and holds U's pull (333 N) with every
            joint below 80 % of its torque limit.
        home_guess_deg: joint angles (deg) from which the home posture (TCP at G,
            tool along +x) is solved; it picks the IK branch, which decides how the
            joints share the element's pull.
    """

    grasp_point: tuple[float, float, float] = (0.35, 0.0, 0.90)
    home_guess_deg: tuple[float, ...] = (118.0, 43.0, 9.0, 97.0, -108.0, 59.0, -47.0)

    def __post_init__(self) -> None:
        g = np.asarray(self.grasp_point, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"grasp_point: must be 3 finite numbers (m), got {self.grasp_point!r}")
        h = np.radians(np.asarray(self.home_guess_deg, dtype=np.float64))
        if h.shape != (7,) or np.any(np.abs(h) > JOINT_LIMITS):
            raise ValueError(
                f"home_guess_deg: must be 7 joint angles within the joint limits "
                f"(+-{', +-'.join(f'{x:.0f}' for x in np.degrees(JOINT_LIMITS))} deg), got {self.home_guess_deg!r}"
            )


def robot_xml() -> str:
    """The robot's MJCF text (the packaged ``iiwa14.xml``)."""
    return resources.files("flexdisassembly.robot").joinpath(ROBOT_FILE).read_text()


def robot_spec():
    """The iiwa 14 + F/T sensor + gripper as an :class:`mujoco.MjSpec`, servo gains set."""
    import mujoco

    spec = mujoco.MjSpec.from_string(robot_xml())
    for i, name in enumerate(JOINT_NAMES):
        servo, damper = spec.actuator(f"servo{i + 1}"), spec.actuator(f"damper{i + 1}")
        for act in (servo, damper):
            if act.target != name:
                raise RuntimeError(f"iiwa14.xml: {act.name} drives {act.target!r}, expected {name!r}")
        servo.gainprm[0] = SERVO_KP[i]
        servo.biasprm[0:3] = [0.0, -SERVO_KP[i], 0.0]
        damper.gainprm[0] = SERVO_KV[i]
        damper.biasprm[0:3] = [0.0, 0.0, -SERVO_KV[i]]
    return spec


def add_backdrop(spec, headlight: tuple[float, float], floor_texrepeat: int) -> None:
    """Offscreen frame size, headlight, sky and the checkered ``floor`` material: the look
    shared by the extraction cell and the door cell (docs/robot.md, docs/planning.md)."""
    import mujoco

    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.visual.headlight.ambient = [headlight[0]] * 3
    spec.visual.headlight.diffuse = [headlight[1]] * 3
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.85, 0.9, 0.95], rgb2=[0.45, 0.5, 0.6], width=256, height=256)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.78, 0.78, 0.76], rgb2=[0.7, 0.7, 0.68], width=512, height=512)
    mat = spec.add_material(name="floor", texrepeat=[floor_texrepeat, floor_texrepeat], reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"


def scene_spec(layout: RobotLayout | None = None, timestep: float = DEFAULT_TIMESTEP):
    """The extraction cell: the robot at the world origin, G marked, floor, light, cameras."""
    import mujoco

    layout = layout or RobotLayout()
    if not (isinstance(timestep, (int, float)) and 0 < timestep <= 0.01):
        raise ValueError(f"timestep: must be in (0, 0.01] s, got {timestep!r}")
    spec = mujoco.MjSpec()
    spec.modelname = "flexdisassembly_iiwa14_cell"
    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    add_backdrop(spec, headlight=(0.3, 0.35), floor_texrepeat=8)
    world = spec.worldbody
    world.add_light(name="key", pos=[1.0, -1.5, 2.5], dir=[-0.3, 0.5, -1.0], diffuse=[0.55, 0.55, 0.55], castshadow=True)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.05], material="floor",
                   contype=0, conaffinity=0)
    g = np.asarray(layout.grasp_point, dtype=np.float64)
    world.add_site(name="grasp_point", pos=g.tolist(), size=[0.012, 0, 0], rgba=[0.1, 0.6, 0.2, 1], group=2)
    # Cameras: a three-quarter view of arm and element, and a top view of the
    # horizontal plane through G (where the extraction directions lie).
    look = g + np.array([0.0, 0.12, -0.28])
    eye = g + np.array([0.55, -1.0, 0.6])
    world.add_camera(name="overview", pos=eye.tolist(), xyaxes=look_at(eye, look))
    world.add_camera(name="top", pos=(g + [0.1, 0.1, 1.5]).tolist(), xyaxes=[0, -1, 0, 1, 0, 0])
    frame = world.add_frame(pos=[0, 0, 0])
    spec.attach(robot_spec(), frame=frame, prefix=ROBOT_PREFIX)
    return spec


def look_at(pos, target) -> list[float]:
    """``xyaxes`` of a camera at ``pos`` looking at ``target`` with the world z up."""
    forward = np.asarray(target, dtype=np.float64) - np.asarray(pos, dtype=np.float64)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return [*right.tolist(), *up.tolist()]


def check_model_limits(model) -> None:
    """The compiled model's joint limits must be docs/task.md's (guards edits of the XML)."""
    for i, name in enumerate(JOINT_NAMES):
        lo, hi = model.joint(ROBOT_PREFIX + name).range
        if not (abs(lo + JOINT_LIMITS[i]) < 1e-4 and abs(hi - JOINT_LIMITS[i]) < 1e-4):
            raise RuntimeError(f"{name}: range [{lo:.5f}, {hi:.5f}] rad differs from docs/task.md's +-{JOINT_LIMITS[i]:.5f}")
        frc = model.jnt_actfrcrange[model.joint(ROBOT_PREFIX + name).id]
        if not (abs(frc[0] + TORQUE_LIMITS[i]) < 1e-9 and abs(frc[1] - TORQUE_LIMITS[i]) < 1e-9):
            raise RuntimeError(f"{name}: torque limit {frc.tolist()} differs from the data sheet's +-{TORQUE_LIMITS[i]}")


__all__ = [
    "DEFAULT_TIMESTEP",
    "JOINT_NAMES",
    "ROBOT_PREFIX",
    "RobotLayout",
    "SERVO_KP",
    "SERVO_KV",
    "check_model_limits",
    "robot_spec",
    "robot_xml",
    "scene_spec",
]
