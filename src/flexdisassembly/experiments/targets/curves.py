"""Learning curves (Figure 6), test episodes (Figures 7, 9, 10) and the task's force and
reward fields (Figures 1, 4): ``curves.md`` and its PNGs.

:func:`collect` gathers curves and traces, the ``plot_*`` functions draw, :func:`write`
writes the section; :func:`build` does all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.experiments import results
from flexdisassembly.figures.fields import plot_fields
from flexdisassembly.figures.style import ALGO_COLORS, caption, save_figure, seed_band, setup_matplotlib
from flexdisassembly.io import atomic_write_text

TRAIN_GROUPS = ("SS", "OO")
CURVE_KEYS = ("mean_reward", "success_rate")
#: Test-episode figures: file -> (title, [(training group, test)]).
EPISODE_PANELS = {
    "fig7_test_episode_SS.png": ("Trained on S, tested on S", [("SS", "SS")]),
    "fig9_test_episode_OO.png": ("Trained on O, tested on O and S", [("OO", "OO"), ("OO", "SS")]),
    "fig10_test_episode_U.png": ("Trained on O, tested on unexplored U", [("OO", "UO"), ("OO", "OU"), ("OO", "UU")]),
}


@dataclass
class CurvesData:
    """Per training group, each algorithm's curves interpolated on ``grid`` (one row per
    seed) by key; per (group, test), each algorithm's kept test traces."""

    grid: np.ndarray
    curves: dict[str, list[tuple[str, int, dict[str, np.ndarray]]]] = field(default_factory=dict)
    traces: dict[tuple[str, str], list[tuple[str, list[dict[str, np.ndarray]]]]] = field(default_factory=dict)


def collect(proto: Any) -> CurvesData:
    specs = proto.specs(("curves",))
    data = CurvesData(np.linspace(0, proto.steps, 60))
    for train in TRAIN_GROUPS:
        data.curves[train] = []
        for spec in (s for s in specs if s.group == train):
            curves_ = [c for c in results.learning_curves(proto, spec) if c]
            if not curves_:
                continue
            ys = {key: np.array([np.interp(data.grid, [r["step"] for r in c], [r[key] for r in c]) for c in curves_])
                  for key in CURVE_KEYS}
            data.curves[train].append((spec.algo, len(curves_), ys))
    for _, pairs in EPISODE_PANELS.values():
        for train, test in pairs:
            data.traces[(train, test)] = [(spec.algo, results.rollouts(proto, spec, test))
                                          for spec in specs if spec.group == train]
    return data


def plot_learning_curves(plt: Any, data: CurvesData, path: Path) -> Path:
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    bands = set()
    for col, train in enumerate(TRAIN_GROUPS):
        for algo, seeds, ys in data.curves[train]:
            for row, key in enumerate(CURVE_KEYS):
                m = ys[key].mean(0)
                low, high, what = seed_band(ys[key])
                bands.add(what)
                color = ALGO_COLORS.get(algo)
                axes[row, col].plot(data.grid, m, color=color, label=f"{algo.upper()} ({seeds} seeds)")
                lo, hi = (0.0, 1.0) if key == "success_rate" else (-1.0, 1.0)  # the metric's range
                axes[row, col].fill_between(data.grid, np.clip(low, lo, hi), np.clip(high, lo, hi), color=color,
                                            alpha=0.2)
        axes[0, col].set_title(f"Learning curves, trained on {train}")
        axes[0, col].set_ylabel("mean normalised reward per step")
        axes[1, col].set_ylabel("training success rate")
        axes[1, col].set_xlabel("environment steps")
        for ax in axes[:, col]:
            ax.legend(fontsize=7)
    caption(fig, "Lines: mean over seeds. Bands: " + "; ".join(sorted(bands)) + " (clipped to the metric's range)."
            if bands else "No learning curves.")
    return save_figure(fig, path)


def plot_test_episodes(plt: Any, data: CurvesData, title: str, pairs: list[tuple[str, str]], path: Path) -> Path:
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.2 * len(pairs), 3.6), sharey=True, squeeze=False)
    bands = set()
    for ax, (train, test) in zip(axes[0], pairs):
        for algo, traces in data.traces[(train, test)]:
            if not traces:
                continue
            r = np.concatenate([t["reward"] for t in traces])
            bands.add(f"{r.shape[0]} test episodes of {len(traces)} seed{'s' if len(traces) != 1 else ''}")
            steps = np.arange(1, r.shape[1] + 1)
            color = ALGO_COLORS.get(algo)
            ax.plot(steps, r.mean(0), color=color, label=algo.upper())
            ax.fill_between(steps, np.clip(r.mean(0) - r.std(0), -1, 1), np.clip(r.mean(0) + r.std(0), -1, 1),
                            color=color, alpha=0.2)
        ax.set_title(f"test {test}")
        ax.set_xlabel("step")
        ax.set_ylim(-1.05, 1.05)
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel("normalised reward")
    fig.suptitle(title)
    caption(fig, "Lines: mean over the episodes. Bands: ± 1 std over " + " / ".join(sorted(bands)) + " pooled."
            if bands else "No test episodes kept.")
    return save_figure(fig, path)


def write(proto: Any, images: list[Path]) -> str:
    md = (
        "## Learning curves and test episodes (Figures 6, 7, 9, 10) and the task's fields (Figures 1, 4)\n\n"
        "Learning curves: mean ± std over seeds of the training episodes' mean per-step reward and success. "
        f"Test episodes: per-step reward, mean ± std over the test episodes of the first {proto.rollout_seeds} seeds.\n\n"
        + "\n\n".join(f"![{p.stem}]({p.name})" for p in images) + "\n"
    )
    atomic_write_text(proto.out / "curves.md", md)
    return md


def build(proto: Any) -> str:
    """Write the curves, test-episode and field figures into ``proto.out``; returns the Markdown section."""
    plt = setup_matplotlib()
    data = collect(proto)
    images = [plot_learning_curves(plt, data, proto.out / "fig6_learning_curves.png")]
    for fname, (title, pairs) in EPISODE_PANELS.items():
        images.append(plot_test_episodes(plt, data, title, pairs, proto.out / fname))
    images += plot_fields(proto.out, k=200.0, phi_deg=0.0)
    return write(proto, images)
