"""Identify the simulated iiwa 14's sensing and tracking from logged MuJoCo episodes, in the
task's sim-gap perturbation names (package data ``data/robot/identification.json``).

    python studies/robot_identification.py [--episodes 5] [--scenarios S,O,U]
        [--policies ideal,force_feedback,estimate_line,random] [--doc docs/robot.md]

Every step of ``episodes`` episodes per policy and scenario (test seeds from 1000000;
``random``: uniform actions in [-1, 1] from a seeded generator) logs the model force at
the measured TCP, the tared F/T reading (no added noise), the commanded displacement
(the step's target minus the measured TCP at its start) and the executed one.
``robot/identification.py`` fits the sensor model and the tracking gain per policy,
pooled over the scripted controllers (the parameters shipped: random actions run into
the joint stops) and over all, and regresses the sensed-minus-model force on the TCP's
speed and acceleration. ``--doc`` rewrites the table in docs/robot.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "flexdisassembly" / "data" / "robot" / "identification.json"
BEGIN, END = "<!-- identification:begin -->", "<!-- identification:end -->"


def log_episode(env, policy, seed: int, rng) -> dict:
    """One episode's per-step arrays (index 0 the reset for the forces)."""
    obs, info = env.reset(seed=seed)
    if policy is not None:
        policy.reset(1)
    tcp = lambda: env.data.site_xpos[env._tcp].copy()  # noqa: E731
    force, sensed, cmd, exe, pos = [info["force"]], [info["sensed_force"]], [], [], [tcp()]
    done = False
    while not done:
        if policy is None:
            a = rng.uniform(-1.0, 1.0, 3).astype(np.float32)
        else:
            a = policy(obs[None], {"phi_deg": np.array([info["phi_deg"]])})[0]
        x0 = pos[-1]
        obs, _, term, trunc, info = env.step(a)
        pos.append(tcp())
        cmd.append(env._target - x0)
        exe.append(pos[-1] - x0)
        force.append(info["force"])
        sensed.append(info["sensed_force"])
        done = term or trunc
    return {"force": np.array(force), "sensed": np.array(sensed), "commanded": np.array(cmd),
            "executed": np.array(exe), "position": np.array(pos)}


def motion(ep: dict, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per step 1..T: residual (N), TCP speed over the step (m/s), change of speed (m/s^2)."""
    v = ep["executed"] / dt
    speed = np.linalg.norm(v, axis=1)
    accel = np.linalg.norm(np.diff(np.vstack([np.zeros(3), v]), axis=0), axis=1) / dt
    return (ep["sensed"] - ep["force"])[1:], speed, accel


def identify(eps: list[dict], dt: float) -> dict:
    from flexdisassembly.robot.identification import fit_sensor, fit_tracking, motion_regression

    sensor = fit_sensor([e["force"] for e in eps], [e["sensed"] for e in eps])
    track = fit_tracking(np.vstack([e["commanded"] for e in eps]), np.vstack([e["executed"] for e in eps]))
    r, s, a = (np.concatenate(x) for x in zip(*(motion(e, dt) for e in eps)))
    return {"sensor": sensor.to_dict(), "tracking": track, "motion": motion_regression(r, s, a), "episodes": len(eps)}


def table(fits: dict) -> str:
    head = ("| episodes of | force_noise_std (N) | force_bias_std (N) | force_drift_std (N/step) | force_lag | "
            "force_delay (steps) | sensed - model mean / std (N) | N per m/s, per m/s^2 (R^2) | tracking_gain | "
            "tracking error median / p95 (mm) |\n|" + " --- |" * 10)
    rows = []
    for name, f in fits.items():
        s, t, m = f["sensor"], f["tracking"], f["motion"]
        rows.append(f"| {name} ({f['episodes']}) | {s['force_noise_std']:.3f} | {s['force_bias_std']:.3f} | "
                    f"{s['force_drift_std']:.3f} | {s['force_lag']:.2f} | {s['force_delay']} | "
                    f"{s['residual_mean']:.3f} / {s['residual_std']:.3f} | {m['per_speed_N_s_per_m']:.2f}, "
                    f"{m['per_accel_N_s2_per_m']:.3f} ({m['r2']:.2f}) | {t['tracking_gain']:.4f} | "
                    f"{1000 * t['error_median_m']:.2f} / {1000 * t['error_p95_m']:.2f} |")
    return head + "\n" + "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--scenarios", default="S,O,U")
    ap.add_argument("--policies", default="ideal,force_feedback,estimate_line,random")
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--out", type=Path, default=DATA)
    ap.add_argument("--doc", type=Path, default=None, help="rewrite the identification table in this Markdown file")
    args = ap.parse_args()

    from flexdisassembly.baselines.controllers import make_controller
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    from flexdisassembly.io import atomic_write_json, write_marked_block
    from flexdisassembly.robot.identification import SCHEMA

    t0 = time.perf_counter()
    scen = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    logs: dict[str, list[dict]] = {}
    for name in [p.strip() for p in args.policies.split(",") if p.strip()]:
        logs[name] = []
        for sc in scen:
            env = FlexibleExtractionMujocoEnv(sc)
            policy = None if name == "random" else make_controller(name, env.config)
            rng = np.random.default_rng(args.seed)
            logs[name] += [log_episode(env, policy, args.seed + i, rng) for i in range(args.episodes)]
            env.close()
    dt = FlexibleExtractionMujocoEnv("S").robot.control_dt
    fits = {name: identify(eps, dt) for name, eps in logs.items()}
    directed = [e for name, eps in logs.items() if name != "random" for e in eps]
    if directed:  # random actions leave the reachable set: stops and saturation, not sensing
        fits["controllers pooled"] = identify(directed, dt)
    fits["all pooled"] = identify([e for eps in logs.values() for e in eps], dt)
    pooled = fits["controllers pooled" if directed else "all pooled"]
    params = dict(pooled["sensor"])
    for k in ("residual_mean", "residual_std"):
        params.pop(k)
    params["tracking_gain"] = pooled["tracking"]["tracking_gain"]
    doc = {"schema": SCHEMA,
           "about": "the simulated iiwa 14's sensor and tracking in the task's perturbation names; "
                    "rebuilt by studies/robot_identification.py",
           "command": f"python studies/robot_identification.py --episodes {args.episodes} --scenarios {args.scenarios} "
                      f"--policies {args.policies}",
           "parameters_from": "controllers pooled" if directed else "all pooled",
           "parameters": params, "fits": fits}
    atomic_write_json(args.out, doc)
    text = table(fits)
    print(text)
    if args.doc:
        write_marked_block(args.doc, BEGIN, END, f"{BEGIN}\n{text}\n{END}")
    print(f"-> {args.out.name}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
