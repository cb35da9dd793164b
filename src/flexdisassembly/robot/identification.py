"""Identify the robot's sensing and tracking behaviour from logged episodes, in the terms of
the task's sim-gap perturbations, so robust training can randomise around what the robot does.

The sensor model fitted is the task's (``physics/perturbations.py``): from the model force
``F_t`` (``t = 0`` the reset) the sensor reads ``x_t = F_{t-D}`` (``D = force_delay`` whole
steps, 0 before the episode), lags it ``y_t = l y_{t-1} + (1 - l) x_t`` (``l = force_lag``,
``y_{-1} = 0``) and adds a per-episode bias (``force_bias_std``), a random walk
(``force_drift_std`` per step) and white noise (``force_noise_std``). The fit:

1. ``D`` and ``l`` minimise the within-episode residual ``S_t - y_t`` (episode means
   removed) over a grid (``D`` 0..``max_delay``, ``l`` 0..0.95 in steps of 0.01);
2. the residual's variogram splits noise from drift: ``V_j = mean (r_t - r_{t-j})^2 =
   2 s^2 + j q^2`` (``s`` noise, ``q`` drift), a straight line in ``j`` fitted over
   ``j = 1..10``;
3. the bias is the spread of the episode means, less what noise and drift explain.

Tracking: the executed displacement of a step against the commanded one (target minus
measured TCP at the step's start), ``tracking_gain`` by least squares through 0.

Pure numpy on plain arrays (the logging is the script's: ``studies/robot_identification.py``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Sequence

import numpy as np

from flexdisassembly.io import read_json

LAG_GRID = np.round(np.arange(0.0, 0.951, 0.01), 2)
SCHEMA = "flexdisassembly.robot_identification/1"
#: The identified parameters, task settings' names (ranges as the task checks them).
PARAMETERS = {"force_noise_std": (0.0, None), "force_bias_std": (0.0, None), "force_drift_std": (0.0, None),
              "force_lag": (0.0, 1.0), "force_delay": (0, None), "tracking_gain": (0.0, None)}


def identified_parameters(path: str | Path | None = None) -> dict:
    """The robot's identified sensor and tracking parameters (package data
    ``data/robot/identification.json``, rebuilt by ``studies/robot_identification.py``),
    as task settings: ``force_noise_std``, ``force_bias_std``, ``force_drift_std``,
    ``force_lag``, ``force_delay``, ``tracking_gain``."""
    if path is None:
        path = Path(str(resources.files("flexdisassembly").joinpath("data", "robot", "identification.json")))
    doc = read_json(path)
    name = Path(path).name
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ValueError(f"{name}: schema: must be {SCHEMA!r}")
    params = doc.get("parameters")
    if not isinstance(params, dict) or set(params) != set(PARAMETERS):
        raise ValueError(f"{name}: parameters: must hold exactly {', '.join(PARAMETERS)}")
    for key, (lo, hi) in PARAMETERS.items():
        v = params[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v < lo or (hi is not None and v >= hi):
            raise ValueError(f"{name}: parameters.{key}: must be a number >= {lo}" + (f" and < {hi}" if hi else "") +
                             f", got {v!r}")
    return dict(params)


@dataclass(frozen=True)
class SensorFit:
    """The sensor's identified parameters (the task settings' names and units)."""

    force_noise_std: float
    force_bias_std: float
    force_drift_std: float
    force_lag: float
    force_delay: int
    residual_mean: float
    """Mean of sensed minus model force over every step (N)."""
    residual_std: float
    """Its standard deviation (N)."""

    def to_dict(self) -> dict:
        return asdict(self)


def sensor_response(force: np.ndarray, lag: float, delay: int) -> np.ndarray:
    """The noiseless reading ``y`` of the model: delay ``delay`` steps, then first-order lag."""
    f = np.asarray(force, dtype=np.float64)
    x = np.zeros_like(f)
    if delay < len(f):
        x[delay:] = f[:len(f) - delay]
    y = np.empty_like(x)
    prev = 0.0
    for t, xt in enumerate(x):
        prev = lag * prev + (1.0 - lag) * xt
        y[t] = prev
    return y


def _residuals(forces, sensed, lag: float, delay: int) -> list[np.ndarray]:
    return [np.asarray(s, dtype=np.float64) - sensor_response(f, lag, delay) for f, s in zip(forces, sensed)]


def _within_sse(res: list[np.ndarray]) -> float:
    return float(sum(np.sum((r - r.mean()) ** 2) for r in res))


def _variogram(res: list[np.ndarray], lag: int) -> float:
    diffs = [r[lag:] - r[:-lag] for r in res if len(r) > lag]
    return float(np.mean(np.concatenate(diffs) ** 2)) if diffs else 0.0


def fit_sensor(forces: Sequence[np.ndarray], sensed: Sequence[np.ndarray], max_delay: int = 3) -> SensorFit:
    """Fit the task's sensor model to episodes of model force and sensed force (N per step)."""
    if len(forces) != len(sensed) or not forces:
        raise ValueError(f"episodes: need as many force as sensed series, at least one; got {len(forces)} and {len(sensed)}")
    for i, (f, s) in enumerate(zip(forces, sensed)):
        if np.shape(f) != np.shape(s) or np.ndim(f) != 1 or len(f) < 3:
            raise ValueError(f"episode {i}: force and sensed must be equal 1-D series of >= 3 steps")
    best = None
    for delay in range(max_delay + 1):
        for lag in LAG_GRID:
            sse = _within_sse(_residuals(forces, sensed, float(lag), delay))
            if best is None or sse < best[0] - 1e-12:
                best = (sse, float(lag), delay)
    _, lag, delay = best
    res = _residuals(forces, sensed, lag, delay)
    n = np.mean([len(r) for r in res])
    lags = np.arange(1, max(2, min(10, int(n) // 3)) + 1)
    slope, intercept = np.polyfit(lags, [_variogram(res, int(j)) for j in lags], 1)
    q2, s2 = max(float(slope), 0.0), max(float(intercept) / 2.0, 0.0)
    means = np.array([r.mean() for r in res])
    # variance of an episode mean from noise (s^2 / n) and from a random walk (~ q^2 n / 3)
    b2 = max(float(np.var(means)) - s2 / n - q2 * n / 3.0, 0.0) if len(res) > 1 else 0.0
    allres = np.concatenate(res)
    return SensorFit(float(np.sqrt(s2)), float(np.sqrt(b2)), float(np.sqrt(q2)), lag, delay,
                     float(allres.mean()), float(allres.std()))


def fit_tracking(commanded: np.ndarray, executed: np.ndarray) -> dict:
    """``tracking_gain`` (executed = gain x commanded, least squares) and the error's size.

    Args:
        commanded, executed: per-step displacements, shape ``(n, 3)`` (m).
    """
    c = np.asarray(commanded, dtype=np.float64).reshape(-1, 3)
    x = np.asarray(executed, dtype=np.float64).reshape(-1, 3)
    if c.shape != x.shape or len(c) == 0:
        raise ValueError(f"commanded, executed: must be equal (n, 3) arrays, got {c.shape} and {x.shape}")
    cc = float(np.sum(c * c))
    if cc == 0.0:
        raise ValueError("commanded: every displacement is zero; the gain is not identifiable")
    gain = float(np.sum(c * x) / cc)
    err = np.linalg.norm(x - c, axis=1)
    return {"tracking_gain": gain, "error_median_m": float(np.median(err)), "error_p95_m": float(np.percentile(err, 95)),
            "steps": int(len(c))}


def motion_regression(residual: np.ndarray, speed: np.ndarray, accel: np.ndarray) -> dict:
    """Sensed-minus-model force against the motion: ``r = c0 + c1 |v| + c2 |a|`` (least
    squares; speed in m/s, acceleration in m/s^2 per step), with the fit's R^2."""
    r = np.asarray(residual, dtype=np.float64)
    A = np.stack([np.ones_like(r), np.asarray(speed, dtype=np.float64), np.asarray(accel, dtype=np.float64)], axis=1)
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    pred = A @ coef
    ss = float(np.sum((r - r.mean()) ** 2))
    r2 = 1.0 - float(np.sum((r - pred) ** 2)) / ss if ss > 0 else 0.0
    return {"intercept_N": float(coef[0]), "per_speed_N_s_per_m": float(coef[1]), "per_accel_N_s2_per_m": float(coef[2]),
            "r2": r2}
