"""``flexdis baseline NAME``: evaluate a scripted controller on a scenario."""

from __future__ import annotations

from flexdisassembly import scenarios
from flexdisassembly.baselines.controllers import CONTROLLERS, make_controller
from flexdisassembly.cli.options import (
    add_task_options,
    episodes_int,
    print_table,
    scenarios_arg,
    seed_int,
    task_settings,
)
from flexdisassembly.cli.shield_option import add_shield_option, apply_shield
from flexdisassembly.envs.simulators import add_simulator_option, simulator_factory
from flexdisassembly.evaluation.evaluate import TEST_SEED, evaluate_policy
from flexdisassembly.extras import require
from flexdisassembly.io import atomic_write_json
from flexdisassembly.robot.feasibility import shipped_map
from flexdisassembly.task import TaskConfig


def register(sub) -> None:
    p = sub.add_parser("baseline", help="evaluate a scripted controller (ideal, deg45, force_feedback)")
    p.add_argument("name", choices=CONTROLLERS, help="controller")
    p.add_argument("--scenario", type=scenarios_arg, action="extend", default=None,
                   help="test scenario text or set name (table2, heldout; repeatable; default S, O and U)")
    p.add_argument("--episodes", type=episodes_int(), default=100, help="test episodes (100)")
    p.add_argument("--seed", type=seed_int(), default=TEST_SEED, help=f"seed of the first episode ({TEST_SEED})")
    p.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    add_simulator_option(p, help="simulator: analytic (the paper's task) or mujoco (the simulated iiwa 14)")
    add_shield_option(p)
    add_task_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = TaskConfig(**task_settings(args))
    tests = args.scenario or [scenarios.preset(n) for n in ("S", "O", "U")]
    if args.sim == "mujoco":
        require("mujoco", "--sim mujoco")
    make_env = simulator_factory(args.sim)
    results = {}
    for scen in tests:
        policy = apply_shield(make_controller(args.name, cfg), args, cfg)
        metrics, ro = evaluate_policy(policy, scen, args.episodes, seed=args.seed, config=cfg, make_env=make_env)
        metrics["max_force"] = float(ro.force.max())
        if args.sim == "mujoco":  # the robot's limits: infeasible elements are not the controller's failures
            metrics.update(shipped_map().scored(scen, ro.k, ro.phi_deg, ro.success))
        results[scen.name] = metrics
    cols = ["scenario", "success_rate", "mean_reward", "mean_force (N)", "peak_force (N)", "max force (N)", "ratio to ideal",
            "ratio to deg45", "steps to extr."]
    rows = [[name, m["success_rate"], m["mean_reward"], m["mean_force"], m["peak_force"], m["max_force"], m["force_ratio_ideal"],
             m["force_ratio_deg45"], m["steps_to_extraction"]] for name, m in results.items()]
    if args.sim == "mujoco":
        cols += ["robot", "success (feasible)"]
        rows = [r + [m["robot"], "-" if m["success_rate_feasible"] is None else m["success_rate_feasible"]]
                for r, m in zip(rows, results.values())]
    shield = "" if args.shield is None else f", shield {args.shield:g} N"
    print_table(f"baseline {args.name}{shield} on {args.sim}, {args.episodes} episodes, seed {args.seed}", cols, rows)
    if args.json:
        atomic_write_json(args.json, {"controller": args.name, "shield": args.shield, "env": args.sim, "episodes": args.episodes, "seed": args.seed,
                                      "task": cfg.to_dict(), "scenarios": results})
        print(f"wrote {args.json}")
    return 0
