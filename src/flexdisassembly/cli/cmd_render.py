"""``flexdis render RUN_DIR|BASELINE``: film one episode (MP4 or GIF)."""

from __future__ import annotations

from pathlib import Path

from flexdisassembly.baselines.controllers import CONTROLLERS
from flexdisassembly.cli.options import (
    add_quiet_option,
    add_task_options,
    out_path,
    pixels,
    positive_int,
    scenario_arg,
    seed_int,
    task_settings,
)
from flexdisassembly.cli.shield_option import add_shield_option, apply_shield
from flexdisassembly.deployment.policy import load_policy
from flexdisassembly.envs.film import film_episode
from flexdisassembly.envs.simulators import add_simulator_option
from flexdisassembly.extras import require, require_gl
from flexdisassembly.task import TaskConfig

VIDEO_SUFFIXES = (".mp4", ".gif")


def register(sub) -> None:
    p = sub.add_parser("render", help="film one episode of a trained agent or a scripted controller")
    p.add_argument("policy", help=f"a run folder (RUN_DIR), pretrained:NAME, a policy file (.npz, .onnx) or a scripted "
                                     f"controller ({', '.join(CONTROLLERS)})")
    p.add_argument("--scenario", type=scenario_arg, default=scenario_arg("S"), help="scenario text (S)")
    add_simulator_option(p, default="mujoco", help="simulator (mujoco: the robot; analytic: a top view)")
    p.add_argument("--out", type=out_path(), required=True, help="video file, .mp4 or .gif")
    p.add_argument("--seed", type=seed_int(), default=0, help="episode seed (0)")
    p.add_argument("--camera", choices=("overview", "top"), default="overview", help="MuJoCo camera (overview)")
    p.add_argument("--width", type=pixels("--width"), default=640, help="frame width, pixels (640)")
    p.add_argument("--height", type=pixels("--height"), default=480, help="frame height, pixels (480)")
    p.add_argument("--substeps", type=positive_int("--substeps", 10), default=4,
                   help="frames per control step on the robot, for smooth video, 1 to 10 (4)")
    add_shield_option(p)
    add_task_options(p)
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    out = Path(args.out)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--out: {args.out!r} has suffix {out.suffix!r}; allowed: {', '.join(VIDEO_SUFFIXES)}")

    require("video")
    if out.suffix.lower() == ".mp4":
        require("mp4")
    if args.sim == "mujoco":
        require_gl()  # before loading the policy or the robot

    settings = task_settings(args)
    policy = apply_shield(load_policy(args.policy, config=TaskConfig(**settings)), args, TaskConfig(**settings))
    summary = film_episode(policy, args.scenario, out, sim=args.sim, seed=args.seed, camera=args.camera,
                           width=args.width, height=args.height, substeps=args.substeps, **settings)
    print(f"wrote {out} ({summary['frames']} frames, {summary['steps']} steps, success {summary['success']}, "
          f"final d {summary['final_distance']:.3f} m, theta {summary['final_theta_deg']:.1f} deg, "
          f"mean force {summary['mean_force']:.1f} N)")
    return 0
