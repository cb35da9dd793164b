"""Intervals of rates stay in [0, 1]; IQM and the stratified bootstrap match rliable's."""

from __future__ import annotations

import numpy as np
import pytest

from flexdisassembly.evaluation.intervals import bootstrap_ci, iqm, rate_interval, stratified_bootstrap_ci, wilson
from flexdisassembly.evaluation.runs import aggregate


def test_wilson_known_values():
    # 0/10 and 10/10: the textbook Wilson bounds (z = 1.96)
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    lo, hi = wilson(7, 20)
    assert lo == pytest.approx(0.1812, abs=1e-4) and hi == pytest.approx(0.5671, abs=1e-4)
    with pytest.raises(ValueError, match="successes: 11 is out of range"):
        wilson(11, 10)


def test_two_seed_success_interval_stays_in_unit_range():
    # the case: two seeds far apart gave the t interval [-1.947, 2.627]
    per_seed = [{"episodes": 20, "success_rate": 0.0, "mean_reward": 0.1},
                {"episodes": 20, "success_rate": 0.68, "mean_reward": 0.3}]
    s = aggregate(per_seed)["success_rate"]
    lo, hi = s["ci95"]
    assert 0.0 <= lo <= s["mean"] <= hi <= 1.0
    assert (lo, hi) == pytest.approx((0.0, 0.68))
    one = aggregate(per_seed[:1])["success_rate"]["ci95"]
    assert one == pytest.approx(wilson(0, 20))  # one seed: Wilson over its episodes


def test_aggregate_takes_nan_back_from_a_json_cache():
    # the cache writes NaN as null; the first seed's None once dropped the metric (KeyError in evaluate)
    per_seed = [{"episodes": 5, "success_rate": 0.0, "steps_to_extraction": None},
                {"episodes": 5, "success_rate": 0.2, "steps_to_extraction": 7.0}]
    assert aggregate(per_seed)["steps_to_extraction"]["mean"] == 7.0


def test_bootstrap_is_seeded_and_bounded():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, 50)
    a, b = bootstrap_ci(x), bootstrap_ci(x)
    assert a == b and x.min() <= a[0] < x.mean() < a[1] <= x.max()
    assert np.isnan(rate_interval([], [])).all()


def test_iqm_is_the_25_percent_trimmed_mean():
    scipy_stats = pytest.importorskip("scipy.stats")
    x = np.random.default_rng(2).normal(size=(7, 40))
    assert np.allclose(iqm(x, axis=1), scipy_stats.trim_mean(x, 0.25, axis=1))
    assert iqm(x) == pytest.approx(scipy_stats.trim_mean(x.ravel(), 0.25))


def test_stratified_bootstrap_resamples_within_tests():
    # seeds of test "a" all 0, of test "b" all 1: every resample's IQM is 0.5 exactly
    lo, hi = stratified_bootstrap_ci({"a": [0.0] * 10, "b": [1.0] * 10})
    assert lo == hi == 0.5
    with pytest.raises(ValueError, match="same number of seeds"):
        stratified_bootstrap_ci({"a": [0.0, 1.0], "b": [1.0]})


def test_matches_rliable_where_installed():
    rly = pytest.importorskip("rliable")
    from rliable import library as rl
    from rliable import metrics

    scores = np.random.default_rng(3).uniform(0, 1, size=(50, 4))
    ours = stratified_bootstrap_ci(scores, resamples=4000)
    point, cis = rl.get_interval_estimates({"x": scores}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=4000)
    assert iqm(scores) == pytest.approx(point["x"][0])
    assert ours == pytest.approx(tuple(cis["x"][:, 0]), abs=0.02), rly.__name__


@pytest.mark.parametrize("level", [0.5, 0.9, 0.95, 0.99])
def test_t_quantile_matches_scipy(level):
    stats = pytest.importorskip("scipy.stats")
    from flexdisassembly.evaluation.intervals import t_quantile

    for df in list(range(1, 60)) + [99, 250, 1000]:
        assert t_quantile(level, df) == pytest.approx(stats.t.ppf(0.5 + level / 2, df), rel=1e-9), df
    assert t_quantile(0.95, 1) == pytest.approx(12.7062047, rel=1e-7)  # the textbook value


def test_t_quantile_refuses_bad_arguments():
    from flexdisassembly.evaluation.intervals import t_quantile

    with pytest.raises(ValueError, match=r"^level: 1.0 is out of range; allowed: \(0, 1\)$"):
        t_quantile(1.0, 3)
    with pytest.raises(ValueError, match=r"^df: 0 is out of range; allowed: an integer >= 1$"):
        t_quantile(0.95, 0)


def test_intervals_over_seeds_need_no_scipy(monkeypatch):
    # the core install has no scipy: aggregating several seeds must not import it
    import builtins
    import sys

    real_import = builtins.__import__

    def no_scipy(name, *args, **kwargs):
        if name == "scipy" or name.startswith("scipy."):
            raise ModuleNotFoundError("No module named 'scipy'", name="scipy")
        return real_import(name, *args, **kwargs)

    for mod in [m for m in sys.modules if m == "scipy" or m.startswith("scipy.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setattr(builtins, "__import__", no_scipy)
    per_seed = [{"episodes": 20, "success_rate": r, "mean_reward": m} for r, m in ((0.2, 0.1), (0.5, 0.3), (0.4, 0.2))]
    lo, hi = aggregate(per_seed)["mean_reward"]["ci95"]
    half = 4.302652729911275 * np.std([0.1, 0.3, 0.2], ddof=1) / np.sqrt(3)  # t(0.975, 2)
    assert (lo, hi) == pytest.approx((0.2 - half, 0.2 + half))
