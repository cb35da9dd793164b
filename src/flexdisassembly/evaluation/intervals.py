"""Confidence intervals that respect the range of what they bound.

A Student-t interval over 2 seeds of a success rate gave [-1.947, 2.627]: symmetric,
driven by a t quantile of 12.7, and outside [0, 1]. Here:

* :func:`t_quantile`: the Student-t quantile of a mean's interval, in closed form (no
  scipy on the core install).
* :func:`wilson`: a rate over Bernoulli episodes (one run, or episodes pooled);
  always inside [0, 1] and sensible at 0 or n successes.
* :func:`bootstrap_ci`: a statistic over seeds, percentile bootstrap; it never leaves
  the range of the data, so a rate's interval stays in [0, 1].
* :func:`iqm` and :func:`stratified_bootstrap_ci`: the interquartile mean over seeds (and
  tests) with a bootstrap that resamples seeds within each test, the many-seed summary
  of Agarwal et al. (2021), "Deep RL at the edge of the statistical precipice" (the
  ``rliable`` library). Written here in numpy because rliable pulls pandas, seaborn,
  arch and absl for these few lines; tests/test_intervals.py checks both against
  rliable where it is installed.
"""

from __future__ import annotations

import functools
import math
from typing import Callable, Mapping, Sequence

import numpy as np

DEFAULT_RESAMPLES = 2_000


def _z(level: float) -> float:
    from statistics import NormalDist

    if not 0 < level < 1:
        raise ValueError(f"level: {level} is out of range; allowed: (0, 1)")
    return NormalDist().inv_cdf(0.5 + level / 2)


def _t_central_probability(t: float, df: int) -> float:
    """``P(|T| <= t)`` for Student's t with integer ``df`` (Abramowitz and Stegun 26.7.3-4:
    a finite series in ``cos(theta)``, ``theta = atan(t / sqrt(df))``)."""
    theta = math.atan(t / math.sqrt(df))
    c2, s = math.cos(theta) ** 2, math.sin(theta)
    if df % 2 == 0:
        term = total = 1.0
        for k in range(2, df, 2):  # (1*3*...*(k-1)) / (2*4*...*k) cos^k
            term *= c2 * (k - 1) / k
            total += term
        return s * total
    if df == 1:
        return 2.0 * theta / math.pi
    term = total = math.cos(theta)
    for k in range(3, df - 1, 2):  # (2*4*...*(k-1)) / (1*3*...*k) cos^k
        term *= c2 * (k - 1) / k
        total += term
    return 2.0 / math.pi * (theta + s * total)


@functools.lru_cache(maxsize=256)
def t_quantile(level: float, df: int) -> float:
    """The two-sided Student-t quantile ``t`` with ``P(|T| <= t) = level`` (scipy's
    ``stats.t.ppf(0.5 + level / 2, df)``), for integer ``df >= 1``: bisection on the
    closed-form CDF, so an interval over seeds needs no scipy (tested against it)."""
    if not 0 < level < 1:
        raise ValueError(f"level: {level} is out of range; allowed: (0, 1)")
    if isinstance(df, bool) or int(df) != df or df < 1:
        raise ValueError(f"df: {df!r} is out of range; allowed: an integer >= 1")
    df = int(df)
    lo, hi = 0.0, 1.0
    while _t_central_probability(hi, df) < level:
        lo, hi = hi, hi * 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _t_central_probability(mid, df) < level:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13 * hi:
            break
    return 0.5 * (lo + hi)


def wilson(successes: float, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a rate of ``successes`` in ``n`` trials (NaN if n == 0)."""
    if n <= 0:
        return (float("nan"), float("nan"))
    if not 0 <= successes <= n:
        raise ValueError(f"successes: {successes} is out of range; allowed: [0, {n}]")
    z = _z(level)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def iqm(values: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean: the mean of the middle 50 % (25 % trimmed from each end),
    as ``scipy.stats.trim_mean(values, 0.25)`` and rliable's ``metrics.aggregate_iqm``."""
    x = np.asarray(values, dtype=float)
    if axis is None:
        x, axis = x.ravel(), 0
    x = np.sort(np.moveaxis(x, axis, -1), axis=-1)
    n = x.shape[-1]
    cut = int(0.25 * n)
    out = x[..., cut:n - cut].mean(axis=-1)
    return float(out) if np.ndim(out) == 0 else out


def bootstrap_ci(values: Sequence[float], statistic: Callable[[np.ndarray], np.ndarray] | None = None,
                 level: float = 0.95, resamples: int = DEFAULT_RESAMPLES, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` (default: the mean) over ``values``.

    ``statistic`` takes a ``(resamples, n)`` array and returns ``(resamples,)``. NaN with
    fewer than 2 finite values. Seeded: the same data gives the same interval.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return (float("nan"), float("nan"))
    stat = statistic or (lambda a: a.mean(axis=-1))
    rng = np.random.default_rng(seed)
    samples = x[rng.integers(0, len(x), size=(resamples, len(x)))]
    dist = np.asarray(stat(samples), dtype=float)
    lo, hi = np.quantile(dist, [0.5 - level / 2, 0.5 + level / 2])
    return (float(lo), float(hi))


def stratified_bootstrap_ci(scores: Mapping[str, Sequence[float]] | np.ndarray,
                            statistic: Callable[[np.ndarray], np.ndarray] | None = None, level: float = 0.95,
                            resamples: int = DEFAULT_RESAMPLES, seed: int = 0) -> tuple[float, float]:
    """Percentile interval of ``statistic`` (default: :func:`iqm`) over a ``(seeds, tests)``
    score matrix, resampling seeds with replacement independently within each test
    (rliable's ``StratifiedBootstrap``). ``scores``: the matrix or ``{test: per-seed scores}``
    (equal lengths). ``statistic`` maps ``(resamples, seeds, tests)`` to ``(resamples,)``."""
    if isinstance(scores, Mapping):
        cols = [np.asarray(v, dtype=float) for v in scores.values()]
        if len({len(c) for c in cols}) != 1:
            raise ValueError("scores: every test needs the same number of seeds")
        m = np.stack(cols, axis=1)
    else:
        m = np.asarray(scores, dtype=float)
        if m.ndim == 1:
            m = m[:, None]
    seeds, tests = m.shape
    if seeds < 2:
        return (float("nan"), float("nan"))
    stat = statistic or (lambda a: iqm(a.reshape(a.shape[0], -1), axis=1))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, seeds, size=(resamples, seeds, tests))
    samples = np.take_along_axis(np.broadcast_to(m, (resamples, seeds, tests)), idx, axis=1)
    dist = np.asarray(stat(samples), dtype=float)
    lo, hi = np.quantile(dist, [0.5 - level / 2, 0.5 + level / 2])
    return (float(lo), float(hi))


def rate_interval(rates: Sequence[float], episodes: Sequence[int], level: float = 0.95) -> tuple[float, float]:
    """The interval of a success rate's mean over seeds: a bootstrap over seeds with 2
    or more (the seed-to-seed spread dominates), Wilson over one seed's episodes."""
    r = np.asarray(rates, dtype=float)
    keep = np.isfinite(r)
    r, n = r[keep], np.asarray(episodes, dtype=float)[keep]
    if len(r) >= 2:
        return bootstrap_ci(r, level=level)
    if len(r) == 1:
        return wilson(round(float(r[0] * n[0])), int(n[0]), level)
    return (float("nan"), float("nan"))
