"""Film one episode of a batched policy on the analytic env or the MuJoCo robot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def film_episode(policy: Any, scenario: Any, out: str | Path, *, env: str = "mujoco", seed: int = 0,
                 camera: str = "overview", width: int = 640, height: int = 480, substeps: int = 4,
                 **task_settings: Any) -> dict[str, Any]:
    """Run one episode of ``policy`` (``reset(n)``, ``__call__(obs, info)``) and write
    its frames to ``out`` (``.mp4`` via imageio-ffmpeg, ``.gif`` via Pillow).

    On the robot, ``substeps`` frames are taken per control step (evenly spaced in the
    step's simulated time), so the video plays at ``substeps / control_dt`` frames per
    second, in real time. Returns a summary of the episode.
    """
    out = Path(out)
    if env == "mujoco":
        from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

        sim = FlexibleExtractionMujocoEnv(scenario, render_mode="rgb_array", camera=camera, width=width,
                                          height=height, frames_per_step=substeps, **task_settings)
        fps = substeps / sim.robot.control_dt
    elif env == "analytic":
        from flexdisassembly.envs.extraction import FlexibleExtractionEnv

        sim = FlexibleExtractionEnv(scenario, render_mode="rgb_array", **task_settings)
        fps = float(sim.metadata["render_fps"])
    else:
        raise ValueError(f"env: unknown simulator {env!r}; allowed: analytic, mujoco")
    from flexdisassembly.progress import Progress
    from flexdisassembly.task import TaskConfig

    bar = Progress(f"render {env}", TaskConfig(**task_settings).horizon)
    try:
        obs, info = sim.reset(seed=seed)
        frames = [sim.render()]
        policy.reset(1)
        forces, steps, done = [], 0, False
        while not done:
            batch_info = {key: np.asarray([v]) for key, v in info.items() if np.isscalar(v)}
            action = policy(obs[None, :], batch_info)[0]
            obs, _, term, trunc, info = sim.step(action)
            steps += 1
            forces.append(info["force"])
            frames.extend(getattr(sim, "step_frames", None) or [sim.render()])
            done = term or trunc
            bar.update(steps)
    finally:
        bar.close()
        sim.close()
    write_video(out, frames, fps)
    return {
        "frames": len(frames),
        "steps": steps,
        "success": bool(info.get("success", False)),
        "final_distance": float(info["distance"]),
        "final_theta_deg": float(info["theta_deg"]),
        "mean_force": float(np.mean(forces)) if forces else 0.0,
    }


def write_video(out: str | Path, frames: list[np.ndarray], fps: float) -> Path:
    """Write RGB frames to ``.gif`` (Pillow) or ``.mp4`` (imageio + imageio-ffmpeg)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
        images[0].save(out, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)
    elif suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise ImportError("--out .mp4 needs imageio and imageio-ffmpeg: pip install -e '.[mujoco]'") from exc
        with imageio.get_writer(out, fps=fps, codec="libx264", quality=7, macro_block_size=8) as writer:
            for f in frames:
                writer.append_data(np.asarray(f, dtype=np.uint8))
    else:
        raise ValueError(f"out: {str(out)!r} has suffix {out.suffix!r}; allowed: .mp4, .gif")
    return out
