"""Control steps per second of the MuJoCo robot env beside the analytic env, one run.

    python benchmarks/mujoco_throughput.py [--rounds 5] [--seconds 1.0] [--ik-every 10] [--json FILE]

Both envs run random actions in [-1, 1] on the O scenario, in 50-step episodes (resets
included), in this one process on one core, alternating in ``rounds`` (so a change in
the machine's load hits both alike). Rates are reported per wall-clock second and per
CPU second of this process (``time.process_time``: what one core gives when other work
shares the machine), as the median over rounds, with their ratio, the 1-minute load
average, and for the robot the simulated time per step (physics steps of ``physics_dt``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np


def _time(env, actions, seconds: float) -> tuple[float, float]:
    steps, w0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - w0 < seconds:
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            steps += 1
            if term or trunc:
                env.reset()
    return steps / (time.perf_counter() - w0), steps / (time.process_time() - c0)


def breakdown(env, n: int = 2000) -> dict:
    """CPU microseconds per call of the pieces of one robot control step."""
    import mujoco

    m, d, ctl = env.model, env.data, env.controller
    ik_every = env.robot.ik_every
    target = env._target.copy()
    force = np.array([30.0, 10.0, 0.0])

    def cpu(f, calls):
        t = time.process_time()
        for _ in range(calls):
            f()
        return (time.process_time() - t) / calls * 1e6

    out = {
        f"physics, {ik_every} steps (mj_step)": cpu(lambda: mujoco.mj_step(m, d, ik_every), n),
        "differential IK tick (CartesianController.update)": cpu(lambda: ctl.update(target, (0.0, 0.0, 0.0)), n),
        "element force (force_components + wrench)": cpu(env._apply_element_force, n),
        "posture objective, once per step (plan_posture)": cpu(lambda: ctl.plan_posture(force), n // 4),
        "observation and info, once per step": cpu(env._observe, n),
    }
    env.reset(seed=0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0, help="per env per round")
    ap.add_argument("--ik-every", type=int, default=None, help="robot: physics steps per IK tick (env default)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    from flexdisassembly.envs.extraction import FlexibleExtractionEnv
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    robot_kw = {} if args.ik_every is None else {"ik_every": args.ik_every}
    robot = FlexibleExtractionMujocoEnv("O", **robot_kw)
    analytic = FlexibleExtractionEnv("O")
    rng = np.random.default_rng(0)
    actions = list(rng.uniform(-1, 1, (200, 3)).astype(np.float32))
    for env in (robot, analytic):
        env.reset(seed=0)
        _time(env, actions[:20], 0.0)  # warm-up
    res = {"robot_wall": [], "robot_cpu": [], "analytic_wall": [], "analytic_cpu": []}
    loads = []
    for _ in range(args.rounds):
        for name, env in (("robot", robot), ("analytic", analytic)):
            wall, cpu = _time(env, actions, args.seconds)
            res[f"{name}_wall"].append(wall)
            res[f"{name}_cpu"].append(cpu)
        loads.append(os.getloadavg()[0])
    med = {k: statistics.median(v) for k, v in res.items()}
    rc = robot.robot
    out = {
        "robot_steps_per_s_wall": med["robot_wall"],
        "robot_steps_per_s_cpu": med["robot_cpu"],
        "analytic_steps_per_s_wall": med["analytic_wall"],
        "analytic_steps_per_s_cpu": med["analytic_cpu"],
        "ratio_wall": med["analytic_wall"] / med["robot_wall"],
        "ratio_cpu": med["analytic_cpu"] / med["robot_cpu"],
        "load_avg_1min": statistics.median(loads),
        "cpus": os.cpu_count(),
        "robot": {"control_dt": rc.control_dt, "physics_dt": rc.physics_dt, "ik_every": rc.ik_every,
                  "physics_steps_per_control_step": int(round(rc.control_dt / rc.physics_dt)),
                  "ik_ticks_per_control_step": rc.ticks_per_step},
        "rounds": args.rounds, "seconds_per_round": args.seconds,
    }
    print(f"MuJoCo robot env: {out['robot_steps_per_s_wall']:8.0f} control steps/s wall, "
          f"{out['robot_steps_per_s_cpu']:8.0f} per CPU second "
          f"({out['robot']['physics_steps_per_control_step']} physics steps of {rc.physics_dt * 1e3:g} ms, "
          f"{rc.ticks_per_step} IK ticks, {rc.control_dt:g} s simulated per step)")
    print(f"analytic env:     {out['analytic_steps_per_s_wall']:8.0f} steps/s wall, "
          f"{out['analytic_steps_per_s_cpu']:8.0f} per CPU second")
    print(f"ratio analytic/robot: {out['ratio_wall']:.1f} (wall), {out['ratio_cpu']:.1f} (CPU); "
          f"load average {out['load_avg_1min']:.2f} on {out['cpus']} CPUs; "
          f"real-time factor of the robot {out['robot_steps_per_s_cpu'] * rc.control_dt:.0f}x")
    parts = breakdown(robot)
    out["breakdown_cpu_us"] = parts
    print("CPU microseconds per call:")
    for name, us in parts.items():
        print(f"  {us:7.1f}  {name}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
