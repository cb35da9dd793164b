"""Where a controller's extra force comes from: force/ideal split by distance from G.

For each element, the excess ``sum(F - k d) / sum(k d)`` over the steps up to
extraction (the quantity ``force/ideal - 1`` of docs/evaluation.md), split into the
steps nearer than ``--split`` (probing) and the rest (pulling), and the mean angle to
``p`` during the pull, for a run folder and for ``force_feedback`` and ``estimate_line``
on the same episodes.

    python studies/force_breakdown.py RUN_DIR --tests "SS;OU;k=300,phi=-90"
"""

from __future__ import annotations

import argparse

import numpy as np

from flexdisassembly.agents import load_run_policy
from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation import evaluate_policy
from flexdisassembly.evaluation.evaluate import TEST_SEED
from flexdisassembly.evaluation.metrics import extraction_step
from flexdisassembly.task import TaskConfig


def breakdown(policy, test: str, episodes: int, split: float) -> tuple[float, float, float]:
    _, ro = evaluate_policy(policy, test, episodes, seed=TEST_SEED)
    t_x = extraction_step(ro)
    end = np.where(t_x > 0, t_x, ro.length)
    steps = np.arange(1, ro.force.shape[1])[None, :]
    window = (steps <= end[:, None]) & ro.active
    d, f = ro.distance[:, 1:], ro.force[:, 1:]
    ideal = ro.k[:, None] * d
    near = window & (d < split)
    far = window & (d >= split)
    den = np.where(window, ideal, 0).sum(axis=1)
    excess_near = np.where(near, f - ideal, 0).sum(axis=1) / den
    excess_far = np.where(far, f - ideal, 0).sum(axis=1) / den
    theta_far = np.nanmean(np.where(far, ro.theta_deg[:, 1:], np.nan))
    return float(excess_near.mean()), float(excess_far.mean()), float(theta_far)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--tests", default="SS;OU;k=300,phi=-90;k=1500,phi=-85")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--split", type=float, default=0.1, help="distance from G (m) between probing and pulling")
    args = ap.parse_args()
    print(f"| element | controller | excess d < {args.split:g} m | excess d >= {args.split:g} m | mean theta while pulling (deg) |")
    print("|---|---|---|---|---|")
    for test in args.tests.split(";"):
        for name, make in (("agent", lambda: load_run_policy(args.run_dir)),
                           ("force_feedback", lambda: make_controller("force_feedback", TaskConfig())),
                           ("estimate_line", lambda: make_controller("estimate_line", TaskConfig()))):
            near, far, theta = breakdown(make(), test, args.episodes, args.split)
            print(f"| {test} | {name} | {near:.3f} | {far:.3f} | {theta:.1f} |")


if __name__ == "__main__":
    main()
