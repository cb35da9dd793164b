"""Film one episode of a batched policy on the analytic env or the MuJoCo robot.

Here, above both envs, rather than in :mod:`flexdisassembly.robot` (which the MuJoCo env
builds on): the video writer itself is :func:`flexdisassembly.robot.video.write_video`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.envs.extraction import FlexibleExtractionEnv
from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
from flexdisassembly.progress import Progress
from flexdisassembly.robot.video import write_video
from flexdisassembly.task import TaskConfig


def film_episode(policy: Any, scenario: Any, out: str | Path, *, sim: str = "mujoco", seed: int = 0,
                 camera: str = "overview", width: int = 640, height: int = 480, substeps: int = 4,
                 **task_settings: Any) -> dict[str, Any]:
    """Run one episode of ``policy`` (``reset(n)``, ``__call__(obs, info)``) and write
    its frames to ``out`` (``.mp4`` via imageio-ffmpeg, ``.gif`` via Pillow), on the
    simulator ``sim`` (``mujoco`` or ``analytic``).

    On the robot, ``substeps`` frames are taken per control step (evenly spaced in the
    step's simulated time), so the video plays at ``substeps / control_dt`` frames per
    second, in real time. Returns a summary of the episode.
    """
    out = Path(out)
    if sim == "mujoco":
        env = FlexibleExtractionMujocoEnv(scenario, render_mode="rgb_array", camera=camera, width=width,
                                          height=height, frames_per_step=substeps, **task_settings)
        fps = substeps / env.robot.control_dt
    elif sim == "analytic":
        env = FlexibleExtractionEnv(scenario, render_mode="rgb_array", **task_settings)
        env.render_size = (width, height)
        fps = float(env.metadata["render_fps"])
    else:
        raise ValueError(f"sim: unknown simulator {sim!r}; allowed: analytic, mujoco")
    bar = Progress(f"render {sim}", TaskConfig(**task_settings).horizon)
    try:
        obs, info = env.reset(seed=seed)
        frames = [env.render()]
        policy.reset(1)
        forces, steps, done = [], 0, False
        while not done:
            batch_info = {key: np.asarray([v]) for key, v in info.items() if np.isscalar(v)}
            action = policy(obs[None, :], batch_info)[0]
            obs, _, term, trunc, info = env.step(action)
            steps += 1
            forces.append(info["force"])
            frames.extend(getattr(env, "step_frames", None) or [env.render()])
            done = term or trunc
            bar.update(steps)
    finally:
        bar.close()
        env.close()
    write_video(out, frames, fps)
    return {
        "frames": len(frames),
        "steps": steps,
        "success": bool(info.get("success", False)),
        "final_distance": float(info["distance"]),
        "final_theta_deg": float(info["theta_deg"]),
        "mean_force": float(np.mean(forces)) if forces else 0.0,
    }


__all__ = ["film_episode"]
