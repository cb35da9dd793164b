"""``fit_line`` on the arm: where its probe's state and its force go, robot against analytic.

    python studies/fit_line_arm.py diagnose [--episodes 10] [--set KEY=JSON ...]
    python studies/fit_line_arm.py score [--episodes 20] [--set KEY=JSON ...]
    python studies/fit_line_arm.py trace [--element k=50,phi=-60] [--episodes 1] [--task JSON] [--set KEY=JSON ...]
    python studies/fit_line_arm.py search [--trials 80] [--episodes 20] [--constrained] [--set KEY=JSON ...]
    python studies/fit_line_arm.py paired [--element k=50,phi=-60] [--episodes 200] [--seed 1000000]

``diagnose``: per feasible element, the same episodes (seed 1000000) on the analytic task
(its single env, so episode ``i`` is the robot's) and on the MuJoCo iiwa; prints success,
force / ideal, the noise sigma the fit shows, the threshold it sets, the arc's radius, the
steps before the pull and how often the quiet test passes (all at the pull's start), and
the force above ideal split by the phase whose action made the step (out, arc, pull), in
units of the episode's ideal force (the three add up to force / ideal - 1).

``score``: a variant of the base (``--set force_threshold_clean=4.0 --set sticky=true``) on
the robot's twelve feasible elements and on the analytic task clean, at 0.5 N and at 2 N
(the fourteen elements), ``--episodes`` each, seed 1000000: success / force-to-ideal means,
the elements under 1.00 success, and the robot elements where force / ideal is over the
best of ``force_feedback`` and ``estimate_line`` (docs/generalisation.md, robot table at 50
episodes). ``trace``: the last of ``--episodes`` episodes on one element, step by step, on
both (model and sensed force, the estimate, the probe's state; with ``--task`` on the analytic
task only, under those settings). ``search``: an Optuna TPE
search (seed 0, the shipped settings as trial 0) over seven probe settings for the least robot
force / ideal on k=50,phi=-60 with success 1.00 on both soft elements and k=10,phi=0 at most
1.08: how low the probe's settings can take the soft element (needs the ``tune`` extra);
``--constrained`` also asks 0.5 N success >= 0.95 on k=50,phi=-60 and 2 N >= 0.90 on
k=150,phi=75 and OU, analytic (``--also-05 ELEMENT`` adds elements to the 0.5 N one); ``--set`` fixes
settings outside the seven searched. ``paired``: ``fit_line`` and ``pretrained:robust`` against
``estimate_line`` on the robot, the same episodes (``--seed`` on), the mean per-episode difference in
force / ideal with its 95% interval: whether a margin at 50 episodes is more than the episodes' scatter.
docs/generalisation.md, "Fifth round" and "Sixth round", have the outputs.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.baselines.fit_line import FitLineController
from flexdisassembly.envs.extraction import FlexibleExtractionEnv
from flexdisassembly.envs.simulators import make_mujoco_env
from flexdisassembly.evaluation.metrics import extraction_step, force_ratio
from flexdisassembly.evaluation.rollout import rollout
from flexdisassembly.observation.line_fit import LineFitResidual
from flexdisassembly.physics.force import off_axis_force
from flexdisassembly.task import TaskConfig

ROBOT = ("k=10,phi=0", "k=50,phi=-60", "k=150,phi=75", "k=300,phi=-90", "k=600,phi=90", "k=800,phi=45",
         "k=1500,phi=10", "SS", "OO", "UO", "OU", "UU")
HELDOUT = ROBOT[:6] + ("k=1200,phi=-45", "k=1500,phi=-85") + ROBOT[6:]
#: The best of force_feedback and estimate_line on the robot, 50 episodes (docs/generalisation.md).
BEST_SCRIPTED = dict(zip(ROBOT, (1.10, 1.16, 1.17, 1.53, 1.11, 1.08, 1.03, 1.09, 1.06, 1.04, 1.10, 1.11)))
SEED = 1000000


class Logged:
    """``fit_line`` that keeps its scalars after every step (one episode at a time)."""

    def __init__(self, cfg: TaskConfig, **kwargs: Any):
        self.ctrl = FitLineController(cfg, **kwargs)
        self.log: list[list[dict[str, float]]] = []

    def reset(self, n: int) -> None:
        self.ctrl.reset(n)
        self.log.append([])

    def __call__(self, obs, info=None):
        action = self.ctrl(obs, info)
        f = self.ctrl.features
        self.log[-1].append({**{k: float(v[0]) for k, v in f.scalars(f.force).items()}, "psi": float(f.psi[0])})
        return action


def phase(s: dict[str, float]) -> str:
    return "out" if s["r_probe"] <= 0 else ("pull" if s["pull"] > 0 else "arc")


def excess_by_phase(ro, log) -> dict[str, float]:
    """Mean over episodes of ``sum (F - F_ideal) / sum F_ideal`` over the steps up to extraction, by phase."""
    end = np.where(extraction_step(ro) > 0, extraction_step(ro), ro.length)
    ref = off_axis_force(ro.distance[:, 1:], ro.k[:, None], 0.0, ro.config.constraint_force)
    per = []
    for i in range(ro.episodes):
        ex = {"out": 0.0, "arc": 0.0, "pull": 0.0}
        for t in range(int(end[i])):
            ex[phase(log[i][t])] += ro.force[i, t + 1] - ref[i, t]
        den = max(float(ref[i, :int(end[i])].sum()), 1e-9)
        per.append({k: v / den for k, v in ex.items()})
    return {k: float(np.mean([p[k] for p in per])) for k in ("out", "arc", "pull")}


def diagnose(episodes: int, kwargs: dict[str, Any]) -> None:
    analytic = lambda scen, **s: FlexibleExtractionEnv(scen, **s)  # noqa: E731  (episode i = the robot's)
    for name in ROBOT:
        for sim, make_env in (("analytic", analytic), ("mujoco", make_mujoco_env)):
            cfg = TaskConfig()
            pol = Logged(cfg, **kwargs)
            ro = rollout(pol, scenarios.parse(name), episodes, seed=SEED, config=cfg, make_env=make_env)
            feats = pol.ctrl.features
            last = [[s for s in ep if s["pull"] <= 0] or ep for ep in pol.log]
            at = [ep[-1] for ep in last]
            thr = [float(feats.probe_targets(np.array(s["sigma"]))[0]) for s in at]
            quiet = [any(ep[t]["held"] == 2 and ep[t - 1]["held"] in (1, 3) and ep[t]["r_probe"] > 0
                         and ep[t - 1]["r_probe"] <= 0 for t in range(1, len(ep))) for ep in pol.log]
            ex = excess_by_phase(ro, pol.log)
            print(f"{name:14s} {sim:8s} success {ro.success.mean():.2f} force/ideal {np.nanmean(force_ratio(ro, 0.0)):.3f}"
                  f" | sigma {np.mean([s['sigma'] for s in at]):.2f} N, threshold {np.mean(thr):.1f} N, arc radius "
                  f"{1000 * np.mean([s['r_probe'] for s in at]):.0f} mm, steps before the pull "
                  f"{np.mean([len(x) for x in last]):.1f}, quiet test {np.mean(quiet):.2f}"
                  f" | above ideal: out {ex['out']:+.3f} arc {ex['arc']:+.3f} pull {ex['pull']:+.3f}", flush=True)


def scored(element: str, kwargs: dict[str, Any], episodes: int, task: dict[str, Any], make_env) -> tuple[float, float]:
    """``fit_line`` with ``kwargs`` on ``element``: success rate and mean force / ideal over ``episodes`` (seed SEED);
    ``make_env`` None is the analytic task."""
    cfg = TaskConfig(**task)
    ro = rollout(FitLineController(cfg, **kwargs), scenarios.parse(element), episodes, seed=SEED, config=cfg,
                 make_env=make_env)
    return float(ro.success.mean()), float(np.nanmean(force_ratio(ro, 0.0)))


def score(episodes: int, kwargs: dict[str, Any]) -> None:
    def run(name: str, task: dict[str, Any], make_env) -> tuple[float, float]:
        return scored(name, kwargs, episodes, task, make_env)

    robot = {e: run(e, {}, make_mujoco_env) for e in ROBOT}
    miss = [f"{e} {robot[e][1]:.2f} > {BEST_SCRIPTED[e]:.2f}" for e in ROBOT if robot[e][1] > BEST_SCRIPTED[e]]
    print(f"{kwargs} robot {np.mean([v[0] for v in robot.values()]):.3f} / {np.mean([v[1] for v in robot.values()]):.3f}"
          f", over the best scripted force on {len(miss)}: {'; '.join(miss)}", flush=True)
    print("  " + " ".join(f"{e}: {s:.2f} / {f:.2f}" for e, (s, f) in robot.items()), flush=True)
    for cell, task in (("clean", {}), ("noise 0.5", {"force_noise_std": 0.5}), ("noise 2", {"force_noise_std": 2.0})):
        res = {e: run(e, task, None) for e in HELDOUT}
        low = ", ".join(f"{e} {s:.2f}" for e, (s, _) in res.items() if s < 1.0)
        print(f"{kwargs} {cell}: {np.mean([v[0] for v in res.values()]):.3f} / "
              f"{np.mean([v[1] for v in res.values()]):.3f}; under 1.00: {low or 'none'}", flush=True)


def trace(element: str, episodes: int, kwargs: dict[str, Any], task: dict[str, Any]) -> None:
    analytic = lambda scen, **s: FlexibleExtractionEnv(scen, **s)  # noqa: E731
    for sim, make_env in (("analytic", analytic), ("mujoco", make_mujoco_env))[:1 if task else 2]:
        cfg = TaskConfig(**task)
        pol = Logged(cfg, **kwargs)
        ro = rollout(pol, scenarios.parse(element), episodes, seed=SEED, config=cfg, make_env=make_env)
        i = episodes - 1
        print(f"{sim}: {element}, episode {i}, success {bool(ro.success[i])}")
        for t in range(int(ro.length[i])):
            s, p = pol.log[i][t], ro.position[i, t]
            print(f"  t {t:2d} {phase(s):4s} d {1000 * ro.distance[i, t]:5.1f} mm, azimuth "
                  f"{np.degrees(np.arctan2(p[1], p[0])):6.1f}, model {ro.force[i, t]:6.2f} N, sensed "
                  f"{ro.sensed_force[i, t]:6.2f} N | sigma {s['sigma']:.2f}, held {s['held']:.0f}, arc radius "
                  f"{1000 * s['r_probe']:.1f} mm, estimate {np.degrees(s['psi']):6.1f}")


#: search's space: (low, high) per LineFitResidual setting.
SPACE = {"force_threshold_clean": (2.0, 5.0), "noise_sigmas": (8.0, 15.0), "bracket_clean_deg": (5.0, 15.0),
         "arc_step_clean_deg": (15.0, 30.0), "confidence": (4.0, 12.0), "arc_turn_clean": (0.5, 2.0),
         "quiet_settled": (0.1, 0.5)}


def search(trials: int, episodes: int, constrained: bool = False, fixed: dict[str, Any] | None = None,
           also_05: tuple[str, ...] = ()) -> None:
    import optuna  # lazy: the tune extra, only this subcommand needs it

    def run(element: str, kwargs: dict[str, Any], noise: float | None = None) -> tuple[float, float]:
        """On the robot, or with ``noise`` (N) on the analytic task."""
        if noise is None:
            return scored(element, kwargs, episodes, {}, make_mujoco_env)
        return scored(element, kwargs, episodes, {"force_noise_std": noise}, None)

    def objective(trial) -> float:
        kwargs = {**(fixed or {}), **{key: trial.suggest_float(key, lo, hi) for key, (lo, hi) in SPACE.items()}}
        (s10, f10), (s50, f50) = run("k=10,phi=0", kwargs), run("k=50,phi=-60", kwargs)
        # the analytic targets it must keep: 0.5 N >= 0.95, 2 N >= 0.90
        s05 = min(run(e, kwargs, 0.5)[0] for e in ("k=50,phi=-60",) + tuple(also_05))
        s2 = min(run(e, kwargs, 2.0)[0] for e in ("k=150,phi=75", "OU"))
        print(f"trial {trial.number}: k=10,phi=0 {s10:.2f} / {f10:.3f}, k=50,phi=-60 {s50:.2f} / {f50:.3f}, 0.5 N "
              f"k=50,phi=-60{''.join(' and ' + e for e in also_05)} (least) {s05:.2f}, "
              f"2 N k=150,phi=75 and OU (least) {s2:.2f}, "
              + ", ".join(f"{k} {v:.2f}" for k, v in kwargs.items() if k in SPACE), flush=True)
        cost = f50 + 5.0 * (2.0 - s10 - s50) + 3.0 * max(0.0, f10 - 1.08)
        return cost + (5.0 * max(0.0, 0.95 - s05) + 5.0 * max(0.0, 0.90 - s2) if constrained else 0.0)

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=0, n_startup_trials=15))
    f = LineFitResidual(**(fixed or {}))  # trial 0: the shipped settings (with --set's)
    study.enqueue_trial({"force_threshold_clean": f.force_threshold_clean, "noise_sigmas": f.noise_sigmas,
                         "bracket_clean_deg": float(np.degrees(f.bracket_clean)),
                         "arc_step_clean_deg": float(np.degrees(f.arc_step_clean)), "confidence": f.confidence,
                         "arc_turn_clean": f.arc_turn_clean, "quiet_settled": f.quiet_settled})
    study.optimize(objective, n_trials=trials)
    print(f"best: trial {study.best_trial.number}, objective {study.best_value:.3f}: {study.best_params}")


def paired(element: str, episodes: int, seed: int) -> None:
    from flexdisassembly.agents import load_run_policy
    from flexdisassembly.baselines.estimate_line import EstimateLineController

    cfg = TaskConfig()
    ratio = {}
    for name, pol in (("estimate_line", EstimateLineController(cfg)), ("fit_line", FitLineController(cfg)),
                      ("pretrained:robust", load_run_policy("pretrained:robust"))):
        ro = rollout(pol, scenarios.parse(element), episodes, seed=seed, config=cfg, make_env=make_mujoco_env)
        ratio[name] = force_ratio(ro, 0.0)
    for name in ("fit_line", "pretrained:robust"):
        d = ratio[name] - ratio["estimate_line"]
        print(f"{element}, seed {seed}, {episodes} episodes: {name} {np.nanmean(ratio[name]):.4f} against "
              f"estimate_line {np.nanmean(ratio['estimate_line']):.4f}, paired difference {np.nanmean(d):+.4f} "
              f"+- {1.96 * np.nanstd(d) / np.sqrt(np.sum(np.isfinite(d))):.4f} (95%)", flush=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("diagnose", "score", "trace", "search", "paired"))
    ap.add_argument("--trials", type=int, default=80, help="search: trials")
    ap.add_argument("--constrained", action="store_true",
                    help="search: also keep 0.5 N success >= 0.95 on k=50,phi=-60 and 2 N >= 0.90 on "
                         "k=150,phi=75 and OU")
    ap.add_argument("--also-05", action="append", default=[], metavar="ELEMENT",
                    help="search --constrained: keep 0.5 N success >= 0.95 on this element too")
    ap.add_argument("--task", default="{}", metavar="JSON",
                    help='trace: task settings, analytic task only (e.g. \'{"force_lag": 0.5}\')')
    ap.add_argument("--element", default="k=50,phi=-60", help="trace, paired: the element")
    ap.add_argument("--seed", type=int, default=SEED, help="paired: the first episode's seed")
    ap.add_argument("--episodes", type=int, default=None, help="per element (diagnose 10, score 20, paired 200)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON", help="a LineFitResidual setting")
    args = ap.parse_args(argv)
    kwargs = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--set {item}: need KEY=JSON, e.g. force_threshold_clean=4.0")
        kwargs[key] = json.loads(value)
    if args.what == "search":
        search(args.trials, args.episodes or 20, args.constrained, kwargs, tuple(args.also_05))
    elif args.what == "trace":
        trace(args.element, args.episodes or 1, kwargs, json.loads(args.task))
    elif args.what == "paired":
        paired(args.element, args.episodes or 200, args.seed)
    elif args.what == "diagnose":
        diagnose(args.episodes or 10, kwargs)
    else:
        score(args.episodes or 20, kwargs)


if __name__ == "__main__":
    main()
