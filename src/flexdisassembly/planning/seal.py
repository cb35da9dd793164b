"""The deformable seal: a MuJoCo rod held on the door by attachments that let go when
drawn out, and its state at run time (the calibration pull test:
:mod:`~flexdisassembly.planning.calibration`).

Model (``--seal deformable``):

* **The rod.** MuJoCo 4 removed the ``mujoco.elasticity.cable`` plugin and the
  ``composite`` cable; their successor is a 1D ``flexcomp`` with ``<elasticity>`` (a
  discrete elastic rod: bending and twisting from ``young``, a circular section of the
  seal's radius). Edges are inextensible (``<edge equality="true"/>``: a gasket's
  stretch is far stiffer than its hold on the door). ``segments_per_span`` elements per
  grasp span keep it cheap. Rod elasticity is integrated implicitly only by MuJoCo's
  ``discrete`` integrator, so the whole cell runs on it (the arm's servos are as stable on
  it as on ``implicitfast``, see docs/planning.md).
* **The attachments.** At each grasp point a small *clip* body sits on the door with
  three slide joints along the point's preferred direction ``p``, the in-plane
  perpendicular ``q`` and the lateral axis, with springs ``k_a`` along ``p`` and
  ``stiffness_ratio * k_a`` across it; the ``p`` joint cannot go below its seat (a joint
  limit, stiff like ``seat_stiffness_ratio * k_a``: the seal cannot be pushed into the
  door). The seal's vertex is tied to the clip by a ``connect`` equality constraint. The
  clip lumps the seal's lip and dart in the door groove into one anisotropic spring: it
  is easiest to draw out along its exit direction ``p``, harder sideways, and blocked
  into the door, which is the shape of the paper's force model.
* **Peeling.** An attachment lets go when its pull-out load (the spring force along
  ``p``, ``k_a`` times the draw along ``p``) passes its peel threshold
  ``k_a * release_distance``: its equality constraint is switched off
  (``data.eq_active``). Lateral load does not release it (the groove's walls carry it),
  so a pull off the preferred direction costs more force before the seal comes out, as
  in the paper's premise. Checked every controller tick (20 ms).
* **Grasping.** The gripper holds the seal by another ``connect`` constraint from the
  tool centre point to the seal's vertex, switched on at the grasp and off at the
  release; the force the robot feels is what the simulation transmits through it
  (attachment springs, the rod, the seal still attached ahead, gravity, inertia), read
  by the F/T sensor.

The effective element a grasp point presents is not exactly its attachment spring: the
seal ahead is still attached and the rod is inextensible, so lifting a point also drags
its neighbour. :func:`pull_test` measures it (quasi-static straight pulls from the grasp
point with a kinematic probe, in several directions) and :func:`fit_element` fits the
task force model to the measurements; ``SealConfig.k_scale`` / ``phi_offset_deg`` map
the configured element onto the attachment so the fitted one matches the configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexdisassembly.planning.door_config import DoorConfig
from flexdisassembly.planning.grasp import GraspPoint, grasp_points, seal_vertices

SEAL_PREFIX = "seal/"
#: Solver reference of the constraints tying the seal (attachments, grasp, probe):
#: negative = direct stiffness (N/m) and damping (N s/m), stiff next to the element.
TIE_SOLREF = (-2.0e5, -400.0)


def attachment_parameters(config: DoorConfig, point: GraspPoint) -> tuple[float, float]:
    """(spring ``k_a`` along the attachment's axis (N/m), axis angle (deg) in the local
    frame) that present the point's configured element after calibration."""
    kind = point.kind
    return point.element.k * config.seal.k_scale[kind], point.element.phi_deg + config.seal.phi_offset_deg[kind]


def _vec(v) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def seal_xml(config: DoorConfig) -> str:
    """MJCF of the seal (rod + attachments), in world coordinates, to attach at the origin."""
    seal = config.seal
    verts, at = seal_vertices(config)
    pts = grasp_points(config)
    length = float(np.sum(np.linalg.norm(np.diff(verts, axis=0), axis=1)))
    mass = seal.mass_per_length * length
    elements = " ".join(f"{i} {i + 1}" for i in range(len(verts) - 1))
    clips = []
    ties = []
    for p, v in zip(pts, at):
        k_a, phi = attachment_parameters(config, p)
        c, s = math.cos(math.radians(phi)), math.sin(math.radians(phi))
        axis_p = c * p.normal + s * p.tangent
        axis_q = -s * p.normal + c * p.tangent
        axis_l = p.inward
        k_q = seal.stiffness_ratio * k_a
        k_seat = seal.seat_stiffness_ratio * k_a
        dmp = seal.attachment_damping
        clips.append(f"""
    <body name="clip{p.index}" pos="{_vec(verts[v])}">
      <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      <joint name="clip{p.index}_p" type="slide" axis="{_vec(axis_p)}" stiffness="{k_a:.6g}" damping="{dmp:g}"
             range="-0.002 1" limited="true" solreflimit="{-k_seat:.6g} {-2 * dmp:.6g}"/>
      <joint name="clip{p.index}_q" type="slide" axis="{_vec(axis_q)}" stiffness="{k_q:.6g}" damping="{dmp:g}"/>
      <joint name="clip{p.index}_l" type="slide" axis="{_vec(axis_l)}" stiffness="{k_q:.6g}" damping="{dmp:g}"/>
      <geom name="clip{p.index}" type="box" size="0.008 0.008 0.003" rgba="0.1 0.7 0.2 1" contype="0" conaffinity="0"
            group="2"/>
    </body>""")
        ties.append(f'<connect name="attach{p.index}" body1="seal_{v}" body2="clip{p.index}" anchor="0 0 0" '
                    f'solref="{TIE_SOLREF[0]:g} {TIE_SOLREF[1]:g}"/>')
    edge_solref = ""
    if seal.stretch_stiffness > 0:
        ks = seal.stretch_stiffness / (length / (len(verts) - 1))
        edge_solref = f' solref="{-ks:.6g} {-0.05 * ks:.6g}"'
    return f"""<mujoco model="seal">
  <worldbody>{''.join(clips)}
    <flexcomp name="seal" type="direct" dim="1" point="{_vec(verts.ravel())}" element="{elements}"
              radius="{seal.radius:g}" mass="{mass:.6g}" rgba="0.15 0.25 0.55 1">
      <elasticity young="{seal.young:g}" section="circle" damping="{seal.rod_damping:g}"/>
      <edge equality="true"{edge_solref}/>
      <contact contype="1" conaffinity="1" selfcollide="none" condim="3" friction="0.8"/>
    </flexcomp>
  </worldbody>
  <equality>
    {chr(10).join('    ' + t for t in ties)}
  </equality>
</mujoco>"""


@dataclass
class SealState:
    """The deformable seal at run time: which attachments hold, their loads, the grasp.

    Args:
        model, data: the compiled cell and its data.
        config: the door config it was built from.
    """

    model: object
    data: object
    config: DoorConfig
    points: list = field(init=False)

    def __post_init__(self) -> None:
        m = self.model
        self.points = grasp_points(self.config)
        _, at = seal_vertices(self.config)
        self.vertex_body = np.array([m.body(f"{SEAL_PREFIX}seal_{v}").id for v in at])
        self.attach_eq = np.array([m.eq(f"{SEAL_PREFIX}attach{p.index}").id for p in self.points])
        jp = [m.joint(f"{SEAL_PREFIX}clip{p.index}_p").id for p in self.points]
        self._p_qadr = np.array([m.jnt_qposadr[j] for j in jp])
        self._k_a = np.array([m.jnt_stiffness[j] for j in jp])
        self.release_distance = float(self.config.seal.release_distance)
        self.clip_geom = np.array([m.geom(f"{SEAL_PREFIX}clip{p.index}").id for p in self.points])
        self.released_at = np.full(len(self.points), np.nan)

    @property
    def attached(self) -> np.ndarray:
        """Boolean per grasp point: its attachment still holds."""
        return self.data.eq_active[self.attach_eq].astype(bool)

    @property
    def attached_count(self) -> int:
        return int(np.sum(self.attached))

    def draw(self) -> np.ndarray:
        """How far each attachment is drawn out along its axis (m)."""
        return self.data.qpos[self._p_qadr].copy()

    def loads(self) -> np.ndarray:
        """Pull-out load of each attachment (N): its spring force along its axis."""
        return self._k_a * self.data.qpos[self._p_qadr]

    def update(self) -> list[int]:
        """Release every holding attachment whose pull-out load passed its threshold;
        returns the indices released now."""
        d = self.data
        act = d.eq_active
        draw = d.qpos[self._p_qadr]
        out = []
        for i in np.flatnonzero(draw >= self.release_distance):
            e = self.attach_eq[i]
            if act[e]:
                act[e] = 0
                self.released_at[i] = d.time
                self.model.geom_rgba[self.clip_geom[i]] = (0.8, 0.15, 0.1, 1.0)
                out.append(int(i))
        return out

    def vertex_position(self, i: int) -> np.ndarray:
        return self.data.xpos[self.vertex_body[i]].copy()


__all__ = ["SEAL_PREFIX", "TIE_SOLREF", "SealState", "attachment_parameters", "seal_xml"]
