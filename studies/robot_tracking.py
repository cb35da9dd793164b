"""How well the simulated robot does what the analytic env assumes: tracking, orientation,
sensed vs model force, per control step, for scripted and random actions.

    python studies/robot_tracking.py [--episodes 3] [--ik-every N] [--physics-dt S] [--policies ideal,random]

Per scenario (S, O, U) it runs ``ideal`` episodes and random-action episodes on the
MuJoCo env and prints, over all control steps: the tracking error (measured TCP to the
step's target, mm), the tool orientation error (deg), the relative difference between
the sensed (F/T) and the model force where the model force is above 5 N, the smallest
joint-limit margin (deg), the success rate, and control steps per second (wall clock).
With ``--quasi-static``: F/T reading against the model force after slow pulls.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
from flexdisassembly.task import TaskConfig


def run(policy_name: str, scenario: str, episodes: int, seed: int, robot: dict) -> dict:
    env = FlexibleExtractionMujocoEnv(scenario, **robot)
    cfg = TaskConfig()
    rng = np.random.default_rng(seed)
    track, ori, frel, margin, succ = [], [], [], [], []
    steps, t0 = 0, time.perf_counter()
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        pol = make_controller(policy_name, cfg) if policy_name != "random" else None
        if pol is not None:
            pol.reset(1)
        done = False
        while not done:
            if pol is None:
                a = rng.uniform(-1, 1, 3)
            else:
                a = pol(obs[None, :], {k: np.asarray([v]) for k, v in info.items() if np.isscalar(v)})[0]
            obs, _, term, trunc, info = env.step(a)
            steps += 1
            done = term or trunc
            track.append(info["tracking_error"] * 1000)
            ori.append(info["orientation_error_deg"])
            margin.append(info["min_joint_margin_deg"])
            if info["force"] > 5.0:
                frel.append(abs(info["sensed_force"] - info["force"]) / info["force"])
        succ.append(bool(info["success"]))
    rate = steps / (time.perf_counter() - t0)
    track, ori, frel = np.array(track), np.array(ori), np.array(frel)
    return {
        "track_med": np.median(track), "track_p95": np.percentile(track, 95), "track_max": track.max(),
        "ori_max": ori.max(), "frel_med": np.median(frel) if frel.size else np.nan,
        "frel_p95": np.percentile(frel, 95) if frel.size else np.nan, "margin_min": min(margin),
        "success": np.mean(succ), "steps_per_s": rate,
    }


def quasi_static(robot: dict) -> None:
    """Slow pulls (1 cm per step) to fixed points, then two holding steps: F/T vs model."""
    print("quasi-static pulls: scenario, direction (deg), d (m): model force, sensed force, relative difference")
    cases = [("S", 0.0, (0.1, 0.2, 1 / 3)), ("k=450,phi=20", 20.0, (0.15, 0.3)), ("U", 60.0, (0.2, 1 / 3)),
             ("S", 180.0, (0.03,)), ("k=450,phi=20", 65.0, (0.2,))]
    for scen, deg, dists in cases:
        env = FlexibleExtractionMujocoEnv(scen, **robot)
        obs, info = env.reset(seed=1, options={"offset": [0.0, 0.0, 0.0]})
        u = np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0.0])
        for dist in dists:
            for _ in range(60):
                delta = dist * u - obs[:3].astype(np.float64)
                obs, _, _, _, info = env.step(np.clip(delta / 0.05, -0.2, 0.2).astype(np.float32))
                if np.linalg.norm(delta) < 1e-4:
                    break
            for _ in range(2):
                obs, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
            f, s = info["force"], info["sensed_force"]
            print(f"  {scen:13s} {deg:6.1f} {info['distance']:.3f}: {f:8.2f} N {s:8.2f} N {abs(s - f) / f:8.5f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--ik-every", type=int, default=None, help="physics steps per IK tick (env default)")
    ap.add_argument("--physics-dt", type=float, default=None, help="physics step, s (env default)")
    ap.add_argument("--policies", default="ideal,random", help="scripted controllers and/or 'random'")
    ap.add_argument("--quasi-static", action="store_true", help="also the quasi-static force table")
    args = ap.parse_args()
    robot = {k: v for k, v in (("ik_every", args.ik_every), ("physics_dt", args.physics_dt)) if v is not None}
    from flexdisassembly.envs.mujoco_env import RobotConfig

    rc = RobotConfig(**robot)
    print(f"robot: physics_dt {rc.physics_dt} s, ik_every {rc.ik_every}, control_dt {rc.control_dt} s; "
          f"{args.episodes} episodes each, seeds from {args.seed}")
    print("policy   scen  track mm (median/p95/max)  ori max deg  |F_sensed-F|/F (median/p95)  "
          "min joint margin deg  success  steps/s")
    for pol in args.policies.split(","):
        for scen in ("S", "O", "U"):
            r = run(pol, scen, args.episodes, args.seed, robot)
            print(f"{pol:8s} {scen:4s}  {r['track_med']:6.2f} {r['track_p95']:6.2f} {r['track_max']:7.2f}"
                  f"        {r['ori_max']:7.3f}      {r['frel_med']:7.4f} {r['frel_p95']:7.4f}"
                  f"              {r['margin_min']:6.1f}        {r['success']:.2f}   {r['steps_per_s']:6.0f}")


    if args.quasi_static:
        quasi_static(robot)


if __name__ == "__main__":
    main()
