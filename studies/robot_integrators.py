"""The arm on MuJoCo's ``discrete`` integrator (which the door cell needs for the seal's rod
elasticity) against ``implicitfast`` (the robot env's): tracking and sensing of the
``ideal`` controller on S, O and U, 5 episodes each (seeds 1000000..1000004).

    python studies/robot_integrators.py
"""

from __future__ import annotations

import numpy as np


def main() -> None:
    import mujoco

    from flexdisassembly.baselines import make_controller
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    from flexdisassembly.task import TaskConfig

    print("| integrator | scenario | tracking max / p95 (mm) | abs(F_sensed - F) / F median / p95 | success |")
    print("| --- | --- | --- | --- | --- |")
    for integ in ("IMPLICITFAST", "DISCRETE"):
        for sc in ("S", "O", "U"):
            env = FlexibleExtractionMujocoEnv(sc)
            env.model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integ}")
            trk, df, succ = [], [], []
            for ep in range(5):
                ctl = make_controller("ideal", TaskConfig())
                obs, info = env.reset(seed=1_000_000 + ep)
                ctl.reset(1)
                done = False
                while not done:
                    a = ctl(obs[None], {k: np.asarray([v]) for k, v in info.items() if np.isscalar(v)})[0]
                    obs, _, term, trunc, info = env.step(a)
                    done = term or trunc
                    trk.append(info["tracking_error"])
                    df.append(abs(info["sensed_force"] - info["force"]) / max(info["force"], 1e-9))
                succ.append(info["success"])
            print(f"| {integ.lower()} | {sc} | {1000 * max(trk):.2f} / {1000 * np.percentile(trk, 95):.2f} | "
                  f"{np.median(df):.4f} / {np.percentile(df, 95):.4f} | {np.mean(succ):.2f} |", flush=True)


if __name__ == "__main__":
    main()
