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
