"""Figure 2: the fixed against the adaptive reward, trained on k = 50 N/m and across
k in [10, 200] N/m (``fig2.csv``, ``fig2.md``, ``fig2_<algo>.png``,
``fig2_<algo>_episodes.png``).

:func:`collect` gathers the aggregates and traces, :func:`plot_bars` /
:func:`plot_episodes` draw, :func:`write` writes the tables; :func:`build` does all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.evaluation.runs import aggregate
from flexdisassembly.experiments import results
from flexdisassembly.experiments.plan import FIG2_TESTS
from flexdisassembly.experiments.tables import fmt, md_table, pm, write_csv
from flexdisassembly.figures.style import MIN_SEEDS_FOR_SPREAD, caption, save_figure, setup_matplotlib
from flexdisassembly.io import atomic_write_text
from flexdisassembly.task import TaskConfig

HEADER = ["algo", "training", "test k (N/m)", "seeds", "success", "mean reward", "final d (m)", "peak force (N)"]
PANELS = (("k50", "trained on k = 50 N/m"), ("k10to200", "trained on k in [10, 200] N/m"))
REWARDS = ("fixed", "adaptive")


def stiffness_of(test: str) -> str:
    """The stiffness of a Figure 2 test (``k=50,phi=0`` -> ``50``)."""
    return test.split(",")[0].split("=")[1]


@dataclass
class Fig2Data:
    """Aggregates by (algo, group, test), in the order of the specs, and the kept traces
    of the k = 50 runs by (algo, reward, test)."""

    specs: list[Any]
    table: dict[tuple[str, str, str], dict[str, Any]] = field(default_factory=dict)
    per_seed: dict[tuple[str, str, str], list[dict[str, Any]]] = field(default_factory=dict)
    traces: dict[tuple[str, str, str], list[dict[str, np.ndarray]]] = field(default_factory=dict)


def collect(proto: Any) -> Fig2Data:
    data = Fig2Data(proto.specs(("fig2",)))
    for spec in data.specs:
        for test in FIG2_TESTS:
            ms = results.metrics(proto, spec, test)
            if ms:
                data.table[(spec.algo, spec.group, test)] = aggregate(ms)
                data.per_seed[(spec.algo, spec.group, test)] = ms
    for algo in proto.fig2_algos:
        for reward in REWARDS:
            spec = next((s for s in data.specs if s.algo == algo and s.group == f"fig2-k50-{reward}"), None)
            for test in FIG2_TESTS:
                data.traces[(algo, reward, test)] = results.rollouts(proto, spec, test) if spec else []
    return data


def bar_errors(vals: list[Any], metric: str, means: np.ndarray) -> np.ndarray:
    """Asymmetric error bars inside the metric's range: a success rate's 95 % interval
    (bootstrap over seeds, evaluation/intervals.py), the mean reward's ± std clipped to [-1, 1]."""
    lo_hi = []
    for v, m in zip(vals, means):
        if not v or not np.isfinite(m):
            lo_hi.append((0.0, 0.0))
        elif metric == "success_rate":
            lo, hi = v[metric]["ci95"]
            lo_hi.append((m - lo, hi - m) if np.isfinite(lo) and np.isfinite(hi) else (0.0, 0.0))
        else:
            s = v[metric]["std"]
            lo_hi.append((m - max(m - s, -1.0), min(m + s, 1.0) - m))
    return np.clip(np.array(lo_hi).T, 0.0, None)


def plot_bars(plt: Any, data: Fig2Data, algo: str, path: Path) -> Path:
    """Success and mean reward per test element, fixed and adaptive side by side: error
    bars over seeds, or with fewer than :data:`MIN_SEEDS_FOR_SPREAD` seeds the seeds as dots
    (an interval over 2 seeds spans 0 to 1 and hides the bars)."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    ks = [stiffness_of(t) for t in FIG2_TESTS]
    x = np.arange(len(ks))
    seeds = sorted({v["seeds"] for v in data.table.values() if v})
    dots = bool(seeds) and min(seeds) < MIN_SEEDS_FOR_SPREAD
    for row, (panel, label) in enumerate(PANELS):
        for col, metric in enumerate(("success_rate", "mean_reward")):
            ax = axes[row, col]
            for j, reward in enumerate(REWARDS):
                vals = [data.table.get((algo, f"fig2-{panel}-{reward}", t)) for t in FIG2_TESTS]
                means = np.array([v[metric]["mean"] if v else np.nan for v in vals])
                xs = x + (j - 0.5) * 0.38
                ax.bar(xs, means, 0.38, yerr=None if dots else bar_errors(vals, metric, means), capsize=3,
                       label=f"{reward} reward", color=("0.6" if reward == "fixed" else "tab:green"))
                if dots:
                    for xi, t in zip(xs, FIG2_TESTS):
                        ys = [m[metric] for m in data.per_seed.get((algo, f"fig2-{panel}-{reward}", t), [])]
                        ax.plot([xi] * len(ys), ys, "o", ms=3.5, color="k", zorder=3,
                                label="one seed" if j == 0 and t == FIG2_TESTS[0] else None)
            ax.set_title(f"{algo.upper()} {label}")
            ax.set_ylabel("success rate" if metric == "success_rate" else "mean normalised reward")
            # headroom above the [0, 1] / [-1, 1] range holds the legend, clear of the bars
            ax.set_ylim(0 if metric == "success_rate" else -1, 1.35)
            ax.set_yticks(np.linspace(0 if metric == "success_rate" else -1, 1, 5))
            ax.axhline(1.0, color="0.8", lw=0.6)
            ax.set_xticks(x, [f"k = {k}" for k in ks])
            if row == 1:
                ax.set_xlabel("test element (N/m)")
            ax.legend(fontsize=7, loc="upper center", ncol=3, frameon=False)
    n = "/".join(map(str, seeds)) or "no"
    if dots:
        bars = f"Dots: the seeds themselves ({n} seeds: range shown, no interval, which would span the whole axis)."
    else:
        bars = ("Error bars: success, 95 % bootstrap interval over the seeds; mean reward, ± 1 std over the seeds "
                "(both clipped to the metric's range).")
    caption(fig, f"Bars: mean over {n} seeds. {bars}")
    return save_figure(fig, path)


def plot_episodes(plt: Any, data: Fig2Data, algo: str, path: Path) -> Path:
    """The paper's view: distance and force over a test episode, trained on k = 50."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for row, reward in enumerate(REWARDS):
        for test in FIG2_TESTS:
            traces = data.traces.get((algo, reward, test), [])
            if not traces:
                continue
            d = np.concatenate([t["distance"] for t in traces])
            f = np.concatenate([t["force"] for t in traces])
            k = stiffness_of(test)
            steps = np.arange(d.shape[1])
            axes[row, 0].plot(steps, d.mean(0), label=f"k = {k}")
            axes[row, 1].plot(steps, f.mean(0), label=f"k = {k}")
        axes[row, 0].axhline(TaskConfig().extraction_distance, color="k", ls=":", lw=0.8)
        axes[row, 0].set_ylabel("distance d (m)")
        axes[row, 1].set_ylabel("force F_ee (N)")
        axes[row, 0].set_title(f"{algo.upper()}, {reward} reward, trained on k = 50: distance")
        axes[row, 1].set_title(f"{algo.upper()}, {reward} reward, trained on k = 50: force")
        for ax in axes[row]:
            ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("step")
    caption(fig, "Lines: mean over every kept test episode of every seed (no band).")
    return save_figure(fig, path)


def _measured(data: Fig2Data):
    """(spec, test, aggregate) for every trained family and Figure 2 test that was evaluated."""
    for spec in data.specs:
        for test in FIG2_TESTS:
            agg = data.table.get((spec.algo, spec.group, test))
            if agg is not None:
                yield spec, test, agg


def csv_rows(data: Fig2Data) -> list[dict[str, Any]]:
    return [{"algo": spec.algo, "group": spec.group, "train": spec.scenario, "test_k": stiffness_of(test),
             "seeds": agg["seeds"], "success_rate": agg["success_rate"]["mean"],
             "success_std": agg["success_rate"]["std"], "mean_reward": agg["mean_reward"]["mean"],
             "mean_reward_std": agg["mean_reward"]["std"], "final_distance": agg["final_distance"]["mean"],
             "peak_force": agg["peak_force"]["mean"]} for spec, test, agg in _measured(data)]


def md_rows(data: Fig2Data) -> list[list[Any]]:
    return [[spec.algo.upper(), spec.group.replace("fig2-", ""), stiffness_of(test), agg["seeds"],
             pm(agg, "success_rate"), pm(agg, "mean_reward"), fmt(agg["final_distance"]["mean"], 3),
             fmt(agg["peak_force"]["mean"], 1)] for spec, test, agg in _measured(data)]


def write(proto: Any, data: Fig2Data, images: list[Path]) -> str:
    write_csv(proto.out / "fig2.csv", csv_rows(data))
    md = (
        "## Figure 2: fixed against adaptive reward\n\n"
        "The paper's experiment (trained on k = 50 N/m, direction 0) and a second one trained across k in [10, 200] N/m, "
        "where a fixed reward gives each element a different optimum. All agents are scored with the adaptive reward. "
        "Trained on k = 50 N/m = k_ref, the fixed and the adaptive reward are the same function, so those two runs (same "
        "seeds) and their bars and episodes are identical; the rewards differ only when training spans several k. "
        "Error bars: success, its 95 % interval over seeds (bootstrap); mean reward, ± std over seeds.\n\n"
        + md_table(HEADER, md_rows(data)) + "\n\n" + "\n\n".join(f"![{p.stem}]({p.name})" for p in images) + "\n"
    )
    atomic_write_text(proto.out / "fig2.md", md)
    return md


def build(proto: Any) -> str:
    """Write Figure 2 into ``proto.out``; returns its Markdown section."""
    plt = setup_matplotlib()
    data = collect(proto)
    images = []
    for algo in proto.fig2_algos:
        images.append(plot_bars(plt, data, algo, proto.out / f"fig2_{algo}.png"))
        images.append(plot_episodes(plt, data, algo, proto.out / f"fig2_{algo}_episodes.png"))
    return write(proto, data, images)
