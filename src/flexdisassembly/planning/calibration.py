"""Calibrating the deformable seal: the pull test and the element fitted to it.

The effective element a grasp point presents is not exactly its attachment spring: the
seal ahead is still attached and the rod is inextensible, so lifting a point also drags
its neighbour. :func:`pull_test` measures it (quasi-static straight pulls from the grasp
point with a kinematic probe, in several directions) and :func:`fit_element` fits the
task force model to the measurements; :func:`calibrate` sets ``SealConfig.k_scale`` /
``phi_offset_deg`` so that the fitted element matches the configured one
(``python studies/door_calibration.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexdisassembly.physics.force import force_components
from flexdisassembly.planning.door_config import DoorConfig
from flexdisassembly.planning.grasp import grasp_points
from flexdisassembly.planning.scene import compile_scene
from flexdisassembly.planning.seal import SealState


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
    import mujoco  # lazy: MuJoCo is the optional `mujoco` extra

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
    import mujoco  # lazy: the optional `mujoco` extra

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
        spec_k, spec_phi_deg, spec_rel_rms: the task's force model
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


__all__ = ["ElementFit", "PullTest", "calibrate", "fit_element", "pull_test", "reference_points"]
