"""The deformable seal: a MuJoCo rod held on the door by attachments that let go when
drawn out, its state at run time, and the calibration pull test.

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
SPEC force model to the measurements; ``SealConfig.k_scale`` / ``phi_offset_deg`` map
the configured element onto the attachment so the fitted one matches the configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexdisassembly.planning.door import DoorConfig, GraspPoint, grasp_points, seal_vertices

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


# -- calibration ------------------------------------------------------------------------

@dataclass(frozen=True)
class PullTest:
    """Straight quasi-static pulls from a grasp point.

    Attributes:
        point: the grasp point's index.
        angles_deg: pull directions, relative to the configured preferred direction, in
            the local x-y plane (one row of ``force`` each).
        distances: the stops along each pull (m, one column each).
        e_local: where the seal's vertex was at each stop, in the local frame (m),
            shape ``(angles, distances, 3)``.
        force: the force the probe needed there (N), shape ``(angles, distances)``.
    """

    point: int
    angles_deg: np.ndarray
    distances: np.ndarray
    e_local: np.ndarray
    force: np.ndarray


def pull_test(config: DoorConfig, point: int, *, angles_deg=(-30, -15, 0, 15, 30), distances=None,
              settle_steps: int = 60, released_before: bool = True) -> PullTest:
    """Pull the seal at grasp point ``point`` with a kinematic probe along straight lines
    at ``angles_deg`` from the configured preferred direction (in the local x-y plane)
    and record the force at each stop, out to 95 % of the release distance (so the
    attachment holds throughout).

    The seal before ``point`` is detached (``released_before``: the state the robot meets
    when the points are done in order); the seal after it holds. Quasi-static: each stop
    is reached in a smooth move and held ``settle_steps`` physics steps before the force
    (the probe's constraint force on the seal) is read.
    """
    import mujoco

    from flexdisassembly.planning.door import compile_scene

    m = compile_scene(config, "deformable", robot=False, probe=True)
    d = mujoco.MjData(m)
    st = SealState(m, d, config)
    p = st.points[point]
    if released_before:
        d.eq_active[st.attach_eq[:point]] = 0
    probe_eq = m.eq(f"probe{point}").id
    d.eq_active[probe_eq] = 1
    mocap = m.body("probe").mocapid[0]
    mujoco.mj_forward(m, d)
    G = st.vertex_position(point)
    d.mocap_pos[mocap] = G
    for _ in range(200):
        mujoco.mj_step(m, d)
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    state0 = np.zeros(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state0, kind)
    reach = 0.95 * config.seal.release_distance
    dists = np.linspace(reach / 8, reach, 8) if distances is None else np.asarray(distances, dtype=np.float64)
    angles = np.asarray(angles_deg, dtype=np.float64)
    e_all = np.zeros((len(angles), len(dists), 3))
    f_all = np.zeros((len(angles), len(dists)))
    for ia, ang in enumerate(angles):
        mujoco.mj_setState(m, d, state0, kind)
        a = math.radians(p.element.phi_deg + ang)
        u = p.to_world([math.cos(a), math.sin(a), 0.0])
        prev = G.copy()
        for jd, dist in enumerate(dists):
            target = G + dist * u
            for i in range(settle_steps):
                s = min(1.0, (i + 1) / (settle_steps / 2))
                d.mocap_pos[mocap] = prev + (target - prev) * (s * s * (3 - 2 * s))
                mujoco.mj_step(m, d)
            prev = target
            f = d.efc_force[_eq_rows(m, d, probe_eq)]
            e_all[ia, jd] = p.to_local(st.vertex_position(point) - G)
            f_all[ia, jd] = float(np.linalg.norm(f[:3]))
        if st.update():
            raise RuntimeError(f"pull_test: point {point} released during the pull at {ang:+g} deg "
                               f"(reach {reach:.3f} m); lower the distances")
    return PullTest(point, angles, dists, e_all, f_all)


def _eq_rows(m, d, eq_id: int) -> np.ndarray:
    import mujoco

    return np.flatnonzero((d.efc_type[:d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (d.efc_id[:d.nefc] == eq_id))


@dataclass(frozen=True)
class ElementFit:
    """The element a pull test shows.

    Attributes:
        k: effective stiffness (N/m): least-squares slope through the origin of the force
            against the distance, along the configured preferred direction.
        phi_deg: effective preferred direction (deg, local frame): the direction of least
            force, the minimum of a parabola through the summed force of each pull
            direction.
        spec_k, spec_phi_deg, spec_rel_rms: the SPEC force model
            ``F = k d (1 + sin theta)`` fitted to all the pulls at once (least squares over
            ``k`` and ``phi``) and its relative RMS error: how well the paper's model
            describes the simulated seal.
        linearity: the slope over the second half of the on-axis pull divided by the slope
            over the first half (1 = linear, above 1 = stiffening).
    """

    k: float
    phi_deg: float
    spec_k: float
    spec_phi_deg: float
    spec_rel_rms: float
    linearity: float


def fit_element(test: PullTest, configured_phi_deg: float) -> ElementFit:
    """Effective element of a pull test (see :class:`ElementFit`)."""
    from flexdisassembly.physics.force import force_components

    angles = test.angles_deg
    i0 = int(np.argmin(np.abs(angles)))
    dist = np.linalg.norm(test.e_local[i0], axis=-1)
    f0 = test.force[i0]
    k = float(dist @ f0 / (dist @ dist))
    half = len(dist) // 2
    lo = np.polyfit(dist[:half + 1], f0[:half + 1], 1)[0]
    hi = np.polyfit(dist[half:], f0[half:], 1)[0]
    total = test.force.sum(axis=1)
    c2, c1, _ = np.polyfit(angles, total, 2)
    rel = float(np.clip(-c1 / (2 * c2), angles.min(), angles.max())) if c2 > 0 else float(angles[np.argmin(total)])
    phi = configured_phi_deg + rel
    e = test.e_local.reshape(-1, 3)
    f = test.force.reshape(-1)
    best = None
    for cand in np.arange(-60.0, 60.01, 0.25):
        ph = math.radians(cand)
        basis = force_components(e[:, 0], e[:, 1], e[:, 2], math.cos(ph), math.sin(ph), 0.0, 1.0, 0.0).total
        kk = float(basis @ f / max(basis @ basis, 1e-12))
        cost = float(np.sum((f - kk * basis) ** 2))
        if best is None or cost < best[0]:
            best = (cost, kk, cand)
    cost, spec_k, spec_phi = best
    rms = math.sqrt(cost / len(f)) / max(float(np.sqrt(np.mean(f ** 2))), 1e-12)
    return ElementFit(k, float(phi), spec_k, float(spec_phi), rms, float(hi / lo) if lo > 0 else float("nan"))


def reference_points(config: DoorConfig) -> dict[str, int]:
    """The grasp point calibrated for each kind: the first of that kind after the seal's
    free end with the seal before it already off and the seal after it attached (a
    typical member: a straight run between straight points if there is one)."""
    pts = grasp_points(config)
    out = {}
    n = len(pts)
    for kind in ("straight", "corner"):
        cands = [p.index for p in pts if p.kind == kind and 0 < p.index < n - 1]
        typical = [i for i in cands if pts[i + 1].kind == "straight"]
        pool = typical or cands or [p.index for p in pts if p.kind == kind]
        if pool:
            out[kind] = pool[0]
    return out


def calibrate(config: DoorConfig, *, iterations: int = 3, log=None) -> DoorConfig:
    """Fixed-point calibration of ``seal.k_scale`` and ``seal.phi_offset_deg`` per point
    kind: pull-test the reference point of each kind (:func:`reference_points`), then
    scale the attachment stiffness by configured / effective ``k`` and turn its axis by
    configured - effective ``phi``; repeat. Returns the calibrated config."""
    refs = reference_points(config)
    for it in range(iterations):
        k_scale = dict(config.seal.k_scale)
        phi_off = dict(config.seal.phi_offset_deg)
        for kind, i in refs.items():
            el = grasp_points(config)[i].element
            fit = fit_element(pull_test(config, i), el.phi_deg)
            if log:
                log(f"iteration {it}: {kind} point {i}: k_scale {k_scale[kind]:.4f}, phi_offset "
                    f"{phi_off[kind]:+.2f} deg -> effective k {fit.k:.1f} N/m (configured {el.k:g}), "
                    f"phi {fit.phi_deg:+.2f} deg (configured {el.phi_deg:+g})")
            k_scale[kind] *= el.k / fit.k
            phi_off[kind] += el.phi_deg - fit.phi_deg
        config = config.replace(seal={"k_scale": {k: round(v, 4) for k, v in k_scale.items()},
                                      "phi_offset_deg": {k: round(v, 2) for k, v in phi_off.items()}})
    return config


__all__ = ["ElementFit", "PullTest", "SEAL_PREFIX", "SealState", "attachment_parameters", "calibrate",
           "fit_element", "pull_test", "reference_points", "seal_xml"]
