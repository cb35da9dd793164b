"""Sim-to-sim transfer table: each policy on the analytic env and on the MuJoCo robot.

    python studies/transfer.py [--baselines ideal,force_feedback,deg45] [--runs RUN_DIR ...]
                                   [--scenarios S,O,U] [--episodes 100] [--seed 1000000]
                                   [--out docs/results.md]

Every policy meets the same elements on both simulators (episode ``i`` is seed
``seed + i`` on both). Agents trained on the analytic env are loaded from their run
folders with ``flexdisassembly.agents.load_run_policy`` and run on the robot without
retraining. The Markdown table goes to stdout and, with ``--out``, replaces the section
"Sim-to-sim transfer (analytic -> MuJoCo)" of that file (other sections are kept).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from flexdisassembly.io import write_markdown_section

HEADING = "## Sim-to-sim transfer (analytic -> MuJoCo)"


def load(name: str, config):
    from flexdisassembly.baselines.controllers import CONTROLLERS, make_controller

    if name in CONTROLLERS:
        return name, make_controller(name, config)
    from flexdisassembly.agents import load_run_policy  # the training pipeline's loader

    return Path(name).name, load_run_policy(name)


def evaluate(names, scenarios, episodes, seed):
    from flexdisassembly.envs.simulators import simulator_factory
    from flexdisassembly.evaluation.evaluate import evaluate_policy
    from flexdisassembly.task import TaskConfig

    cfg = TaskConfig()
    rows = []
    for name in names:
        for scen in scenarios:
            row = {"policy": None, "scenario": scen}
            for env in ("analytic", "mujoco"):
                label, policy = load(name, cfg)
                t0 = time.perf_counter()
                m, _ = evaluate_policy(policy, scen, episodes, seed=seed, config=cfg, make_env=simulator_factory(env))
                row["policy"] = label
                row[env] = m
                print(f"  {label} {scen} {env}: success {m['success_rate']:.2f}, mean force {m['mean_force']:.1f} N "
                      f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
            rows.append(row)
    return rows


def table(rows, episodes: int, seed: int, command: str) -> str:
    lines = [
        HEADING,
        "",
        f"`{command}`",
        "",
        f"{episodes} test episodes per cell, seeds {seed}..{seed + episodes - 1}, the same elements on both "
        "simulators. Success: the task's (docs/task.md: |d - d_s| <= 0.10 m and theta <= 15 deg at the last step). Mean force: "
        "the model force F_ee at the measured end-effector position, averaged over the steps up to extraction "
        "(docs/evaluation.md); ratio to ideal: against the ideal straight path at the same distances. "
        "Why rows differ between the simulators: docs/robot.md, \"What differs from the analytic env\".",
        "",
        "| policy | test | success analytic | success MuJoCo | mean force analytic (N) | mean force MuJoCo (N) "
        "| force ratio to ideal analytic | force ratio to ideal MuJoCo | mean reward analytic | mean reward MuJoCo |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        a, m = r["analytic"], r["mujoco"]
        lines.append(
            f"| {r['policy']} | {r['scenario']} | {a['success_rate']:.2f} | {m['success_rate']:.2f} | "
            f"{a['mean_force']:.1f} | {m['mean_force']:.1f} | {a['force_ratio_ideal']:.3f} | "
            f"{m['force_ratio_ideal']:.3f} | {a['mean_reward']:.3f} | {m['mean_reward']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baselines", default="ideal,force_feedback,deg45", help="scripted controllers ('' for none)")
    ap.add_argument("--runs", nargs="*", default=[], help="run folders of trained agents")
    ap.add_argument("--scenarios", default="S,O,U")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--out", default=None, help="Markdown file whose transfer section is (re)written")
    args = ap.parse_args()
    names = [b for b in args.baselines.split(",") if b] + list(args.runs)
    if not names:
        ap.error("nothing to evaluate: give --baselines and/or --runs")
    rows = evaluate(names, args.scenarios.split(","), args.episodes, args.seed)
    command = "python studies/transfer.py " + " ".join(sys.argv[1:])
    section = table(rows, args.episodes, args.seed, command.strip())
    print(section)
    if args.out:
        write_markdown_section(args.out, HEADING, section)
        print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
