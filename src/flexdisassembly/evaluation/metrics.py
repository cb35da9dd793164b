"""The paper's evaluation metrics (section 4.2.3) computed from a :class:`Rollout`.

Definitions (also in docs/evaluation.md):

* **success rate**: fraction of episodes whose last step has ``|d - d_s| <= 0.10 m``
  and angle to ``p`` ``<= 15 deg`` (and no damage termination).
* **mean reward**: the mean over episodes of the mean per-step normalised reward. An
  episode ended by damage (``force_limit``) is scored over the full horizon, the steps
  it did not take at the minimum reward -1, so ending on damage never pays.
* **extraction step**: the first step whose position is in the success window
  (``|d - d_s| <= tol``); *up to extraction* means steps 1..that step, or the whole
  episode if it never gets there.
* **mean / peak force to extraction**: mean / max of the true ``F_ee`` over steps up
  to extraction, averaged over episodes.
* **force ratio to a reference path** (``force_ratio_ideal``, ``force_ratio_deg45``):
  over the steps up to extraction, ``sum F_ee / sum F_ref(d)`` where ``F_ref(d)`` is
  the model force of the reference straight path *at the same distances* on the
  same element (``k d`` for ``ideal``, ``(1 + sin 45) k d`` for ``deg45``), averaged
  over episodes. Comparing at equal distance keeps a slow policy (little force
  because it has not pulled far yet) from looking better than the ideal path.
* **success vs direction threshold**: the success rate recomputed with direction
  thresholds 5, 10, ..., 45 deg (position criterion unchanged).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.evaluation.rollout import Rollout
from flexdisassembly.physics.force import off_axis_force

THRESHOLDS_DEG = tuple(range(5, 50, 5))


def extraction_step(ro: Rollout) -> np.ndarray:
    """First step (1-based) in the position window per episode; 0 where never reached."""
    cfg = ro.config
    inside = (np.abs(ro.distance[:, 1:] - cfg.extraction_distance) <= cfg.success_distance_tol) & ro.active
    first = np.argmax(inside, axis=1) + 1
    return np.where(inside.any(axis=1), first, 0)


def force_to_extraction(ro: Rollout) -> tuple[np.ndarray, np.ndarray]:
    """Per-episode (mean, peak) true force over the steps up to extraction."""
    t_x = extraction_step(ro)
    end = np.where(t_x > 0, t_x, ro.length)
    steps = np.arange(1, ro.force.shape[1])[None, :]
    window = (steps <= end[:, None]) & ro.active
    f = ro.force[:, 1:]
    count = np.maximum(window.sum(axis=1), 1)
    mean = np.where(window, f, 0.0).sum(axis=1) / count
    peak = np.where(window, f, -np.inf).max(axis=1)
    return mean, np.where(np.isfinite(peak), peak, 0.0)


def force_ratio(ro: Rollout, reference_deg: float) -> np.ndarray:
    """Per-episode force relative to a straight path ``reference_deg`` off ``p``, at
    equal distances, over the steps up to extraction (see module docstring)."""
    t_x = extraction_step(ro)
    end = np.where(t_x > 0, t_x, ro.length)
    steps = np.arange(1, ro.force.shape[1])[None, :]
    window = (steps <= end[:, None]) & ro.active
    d = ro.distance[:, 1:]
    ref = off_axis_force(d, ro.k[:, None], np.radians(reference_deg), ro.config.constraint_force)
    num = np.where(window, ro.force[:, 1:], 0.0).sum(axis=1)
    den = np.where(window, ref, 0.0).sum(axis=1)
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def success_at_threshold(ro: Rollout, threshold_deg: float) -> np.ndarray:
    """Per-episode success with the direction threshold replaced by ``threshold_deg``."""
    cfg = ro.config
    d = ro.final("distance")
    theta = ro.final("theta_deg")
    position = np.abs(d - cfg.extraction_distance) <= cfg.success_distance_tol
    return position & (theta <= threshold_deg) & ~damaged(ro)


#: The normalised reward's minimum: what an untaken step of a damaged episode scores.
MIN_REWARD = -1.0


def damaged(ro: Rollout) -> np.ndarray:
    """Episodes ended by the damage termination: stopped before a tick over ``force_limit``
    (the env's ``info["damaged"]``), or with a force over it in their traces."""
    if ro.config.force_limit is None:
        return np.zeros(ro.episodes, dtype=bool)
    return ro.damaged | (np.where(ro.active, ro.force[:, 1:], 0.0) > ro.config.force_limit).any(axis=1)


def per_episode_reward(ro: Rollout) -> np.ndarray:
    """Mean normalised reward of each episode over its own steps; a damaged episode over
    the full horizon, its untaken steps at :data:`MIN_REWARD`."""
    taken = ro.active.sum(axis=1)
    total = (ro.reward * ro.active).sum(axis=1)
    horizon = ro.config.horizon
    dmg = damaged(ro)
    total = np.where(dmg, total + MIN_REWARD * (horizon - taken), total)
    return total / np.maximum(np.where(dmg, horizon, taken), 1)


def summarize(ro: Rollout, thresholds: tuple[int, ...] = THRESHOLDS_DEG) -> dict[str, Any]:
    """The metrics of one rollout, as plain floats (JSON-ready)."""
    mean_f, peak_f = force_to_extraction(ro)
    t_x = extraction_step(ro)
    reached = t_x > 0
    return {
        "episodes": ro.episodes,
        "success_rate": float(ro.success.mean()),
        "mean_reward": float(per_episode_reward(ro).mean()),
        "mean_force": float(mean_f.mean()),
        "peak_force": float(peak_f.mean()),
        "max_peak_force": float(peak_f.max()),
        "force_ratio_ideal": float(np.nanmean(force_ratio(ro, 0.0))),
        "force_ratio_deg45": float(np.nanmean(force_ratio(ro, 45.0))),
        "extraction_rate": float(reached.mean()),
        "steps_to_extraction": float(t_x[reached].mean()) if reached.any() else float("nan"),
        "final_distance": float(ro.final("distance").mean()),
        "final_theta_deg": float(ro.final("theta_deg").mean()),
        "success_vs_threshold": {str(t): float(success_at_threshold(ro, t).mean()) for t in thresholds},
    }
