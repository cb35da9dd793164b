"""Figure defects that were: error bars past [0, 1], five colours for one curve."""

from __future__ import annotations

import numpy as np


def test_fig2_error_bars_stay_in_range():
    from flexdisassembly.experiments.targets.fig2 import bar_errors as _bar_errors

    vals = [{"success_rate": {"mean": 0.34, "std": 0.48, "ci95": (0.0, 0.68)},
             "mean_reward": {"mean": 0.9, "std": 0.4, "ci95": (-2.0, 3.0)}},
            None,
            {"success_rate": {"mean": 1.0, "std": 0.0, "ci95": (1.0, 1.0)},
             "mean_reward": {"mean": -0.8, "std": 0.5, "ci95": (-3.0, 1.0)}}]
    for metric, (lo_lim, hi_lim) in (("success_rate", (0.0, 1.0)), ("mean_reward", (-1.0, 1.0))):
        means = np.array([v[metric]["mean"] if v else np.nan for v in vals])
        err = _bar_errors(vals, metric, means)
        ok = np.isfinite(means)
        assert (err >= 0).all()
        assert (means[ok] - err[0][ok] >= lo_lim - 1e-12).all() and (means[ok] + err[1][ok] <= hi_lim + 1e-12).all()
    s = _bar_errors(vals, "success_rate", np.array([0.34, np.nan, 1.0]))
    assert np.allclose(s[:, 0], [0.34, 0.34])  # the interval, not ± std (0.48 would reach -0.14)


def test_reward_field_draws_coinciding_curves_once(monkeypatch, tmp_path):
    from flexdisassembly.figures import fields

    figs = []
    monkeypatch.setattr(fields, "save_figure", lambda fig, path: figs.append(fig) or path)
    fields.plot_fields(tmp_path)
    ax2 = figs[1].axes[1]  # [left panel, right panel, colour bar]
    labels = [ln.get_label() for ln in ax2.get_lines() if not ln.get_label().startswith("_")]
    assert len(labels) == 3 and labels[0].startswith("adaptive reward, k = 10 to 1000 N/m"), labels
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def _captured(monkeypatch, module):
    figs = []
    monkeypatch.setattr(module, "save_figure", lambda fig, path: figs.append(fig) or path)
    return figs


def _caption(fig) -> str:
    return getattr(fig, "_flexdis_caption", "")


def test_seed_band_is_a_spread_only_with_enough_seeds():
    from flexdisassembly.figures.style import seed_band

    lo, hi, what = seed_band(np.array([[0.0, 1.0], [1.0, 0.0]]))
    assert np.allclose(lo, 0.0) and np.allclose(hi, 1.0) and what.startswith("range of the 2 seeds")
    v = np.array([[1.0], [2.0], [3.0], [4.0], [5.0]])
    lo, hi, what = seed_band(v)
    assert np.allclose(lo, 3 - np.std(v)) and np.allclose(hi, 3 + np.std(v)) and what == "mean ± 1 std over 5 seeds"


def _fig2_data(seeds: int):
    from flexdisassembly.evaluation.runs import aggregate
    from flexdisassembly.experiments.plan import FIG2_TESTS
    from flexdisassembly.experiments.targets.fig2 import PANELS, REWARDS, Fig2Data

    rng = np.random.default_rng(0)
    data = Fig2Data([])
    for panel, _ in PANELS:
        for reward in REWARDS:
            for t in FIG2_TESTS:
                ms = [{"episodes": 20, "success_rate": float(rng.integers(0, 2)), "mean_reward": float(rng.uniform(-1, 1))}
                      for _ in range(seeds)]
                data.table[("ppo", f"fig2-{panel}-{reward}", t)] = aggregate(ms)
                data.per_seed[("ppo", f"fig2-{panel}-{reward}", t)] = ms
    return data


def test_fig2_says_what_its_error_bars_are_and_shows_two_seeds_as_dots(monkeypatch, tmp_path):
    from flexdisassembly.experiments.targets import fig2
    from flexdisassembly.figures.style import setup_matplotlib

    plt = setup_matplotlib()
    figs = _captured(monkeypatch, fig2)
    fig2.plot_bars(plt, _fig2_data(2), "ppo", tmp_path / "a.png")
    fig2.plot_bars(plt, _fig2_data(5), "ppo", tmp_path / "b.png")
    two, five = figs
    assert "Dots: the seeds themselves (2 seeds: range" in _caption(two)
    assert not any(c.has_yerr for ax in two.axes for c in ax.containers if hasattr(c, "has_yerr"))
    dots = [ln for ax in two.axes for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert sum(len(ln.get_xdata()) for ln in dots) == 4 * 2 * 4 * 2  # panels x rewards x tests x seeds
    assert "95 % bootstrap interval over the seeds" in _caption(five) and "mean over 5 seeds" in _caption(five)
    assert any(c.has_yerr for ax in five.axes for c in ax.containers if hasattr(c, "has_yerr"))
    for f in figs:
        plt.close(f)


def test_learning_curves_and_episodes_say_what_their_bands_are(monkeypatch, tmp_path):
    from flexdisassembly.experiments.targets import curves
    from flexdisassembly.figures.style import setup_matplotlib

    plt = setup_matplotlib()
    figs = _captured(monkeypatch, curves)
    grid = np.linspace(0, 100, 5)
    data = curves.CurvesData(grid)
    ys = {k: np.random.default_rng(1).uniform(0, 1, (5, 5)) for k in curves.CURVE_KEYS}
    data.curves = {"SS": [("ppo", 5, ys)], "OO": [("sac", 5, ys)]}
    data.traces[("SS", "SS")] = [("ppo", [{"reward": np.zeros((3, 50))}, {"reward": np.ones((3, 50))}])]
    curves.plot_learning_curves(plt, data, tmp_path / "c.png")
    curves.plot_test_episodes(plt, data, "t", [("SS", "SS")], tmp_path / "e.png")
    assert "Bands: mean ± 1 std over 5 seeds" in _caption(figs[0])
    assert "± 1 std over 6 test episodes of 2 seeds" in _caption(figs[1])
    for f in figs:
        plt.close(f)
