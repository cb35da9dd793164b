"""Where the simulated iiwa 14 can put its TCP at the fixed tool orientation, and what it
costs its joints to hold the element there: the study behind ``RobotLayout``'s default.

    python studies/robot_workspace.py [--points 200] [--seed 0]

For the default layout (G 0.35 m in front of the base axis, 0.90 m up, tool along +x)
it solves the kinematic IK from the home posture (null space pulled toward it, joints
2 deg inside their limits) for random targets in sets around G and prints the fraction
reached within 0.1 mm and 0.1 deg; then, along straight pulls from G in the scenarios'
directions, the largest static joint torque ``|J^T F| / tau_max`` for the element's pull
``F = k d`` (k the scenario's largest), and the smallest singular value of the Jacobian.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    import mujoco

    from flexdisassembly.envs.mujoco_env import TOOL_QUAT, FlexibleExtractionMujocoEnv
    from flexdisassembly.robot.controller import solve_ik
    from flexdisassembly.robot.kinematics import TORQUE_LIMITS
    from flexdisassembly.robot.model import JOINT_NAMES, ROBOT_PREFIX

    env = FlexibleExtractionMujocoEnv("S")
    m, d, home = env.model, mujoco.MjData(env.model), env.home
    G = env._G
    joints = tuple(ROBOT_PREFIX + j for j in JOINT_NAMES)
    site = ROBOT_PREFIX + "tcp"
    sid = m.site(site).id
    quat = np.array(TOOL_QUAT)
    rng = np.random.default_rng(args.seed)
    n = args.points

    def ball(radius):
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        return v * radius * rng.uniform(0, 1, (n, 1)) ** (1 / 3)

    def sector(lo, hi, radius):
        phi = np.radians(rng.uniform(lo, hi, n))
        r = radius * np.sqrt(rng.uniform(0, 1, n))
        return np.stack([r * np.cos(phi), r * np.sin(phi), 0 * r], 1)

    circle = np.radians(np.linspace(-180, 180, 72, endpoint=False))
    sets = {
        "horizontal half-disc in front of G, r <= 0.5 m, phi -90..90 deg": sector(-90, 90, 0.5),
        "horizontal sector r <= 0.5 m, phi -60..105 deg (O, U, deg45 on U)": sector(-60, 105, 0.5),
        "extraction circle d = d_s, all phi (horizontal)": np.stack([np.cos(circle), np.sin(circle), 0 * circle], 1) / 3,
        "ball r <= 0.15 m": ball(0.15),
        "ball r <= 0.25 m": ball(0.25),
        "ball r <= 0.5 m (the workspace)": ball(0.5),
    }
    print(f"layout: G = {G.tolist()} m, home = {np.degrees(home).round(1).tolist()} deg")
    for name, pts in sets.items():
        ok = [solve_ik(m, d, site, joints, G + p, quat, home, home=home, iterations=200, tol=1e-4)[1] for p in pts]
        print(f"  reached {np.mean(ok):6.1%}  {name} ({len(pts)} points)")
    jac = np.zeros((6, m.nv))
    print("static joint load along straight pulls (d up to d_s), max |J^T F| / tau_max, and min singular value:")
    for label, phi, k in (("S", 0, 200), ("O, phi -30", -30, 700), ("O, phi +30", 30, 700), ("U", 60, 1000),
                          ("UO, phi -30", -30, 1000), ("UO, phi +30", 30, 1000)):
        p = np.array([np.cos(np.radians(phi)), np.sin(np.radians(phi)), 0.0])
        q, worst, smin, joint = home.copy(), 0.0, np.inf, 0
        for dist in np.linspace(0.02, 1 / 3, 17):
            q, _ = solve_ik(m, d, site, joints, G + dist * p, quat, q, home=home, iterations=200, tol=1e-4)
            mujoco.mj_jacSite(m, d, jac[:3], jac[3:], sid)
            ratio = np.abs(jac[:3].T @ (k * dist * p)) / TORQUE_LIMITS
            if ratio.max() > worst:
                worst, joint = ratio.max(), int(np.argmax(ratio)) + 1
            smin = min(smin, np.linalg.svd(jac, compute_uv=False)[-1])
        print(f"  {label:12s} k = {k:4d} N/m: {worst:.2f} (joint {joint}), sigma_min {smin:.3f}")


if __name__ == "__main__":
    main()
