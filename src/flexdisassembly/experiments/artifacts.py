"""Tables and figures of each ``reproduce`` target, built from finished runs and the
evaluation cache. Each builder writes its files into the protocol's ``out`` folder
and returns the Markdown section the report embeds."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.agents.curve import Curve
from flexdisassembly.agents.run_config import is_finished
from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.runs import aggregate, cache_path, evaluate_run, load_rollout
from flexdisassembly.experiments import paper
from flexdisassembly.figures.style import save_figure, setup_matplotlib
from flexdisassembly.io import atomic_write_json, atomic_write_text, read_json
from flexdisassembly.physics.force import off_axis_force
from flexdisassembly.task import TaskConfig

ALGO_COLORS = {"sac": "tab:blue", "ddpg": "tab:orange", "ppo": "tab:green", "force_feedback": "tab:purple"}


# -- shared helpers ---------------------------------------------------------------------
def _finished_dirs(proto, spec) -> list[Path]:
    return [proto.run_dir(spec, s) for s in range(proto.seeds) if is_finished(proto.run_dir(spec, s))]


def _metrics(proto, spec, test: str) -> list[dict[str, Any]]:
    """Cached metrics of every finished seed of ``spec`` on ``test``."""
    out = []
    for d in _finished_dirs(proto, spec):
        out.append(evaluate_run(d, test, proto.episodes, seed=proto.test_seed))
    return out


def _rollouts(proto, spec, test: str) -> list[dict[str, np.ndarray]]:
    """Kept test traces of ``spec`` on ``test`` (the first ``rollout_seeds`` seeds)."""
    out = []
    for d in _finished_dirs(proto, spec):
        path = cache_path(d, test, proto.episodes, seed=proto.test_seed).with_suffix(".npz")
        if path.is_file():
            out.append(load_rollout(path))
    return out


def baseline_path(proto, name: str, test: str) -> Path:
    text = scenarios.parse(test).text().replace("=", "").replace(",", "_").replace(":", "to")
    return proto.out / "baselines" / f"{name}__{text}.json"


def baseline_metrics(proto, name: str, test: str) -> dict[str, Any]:
    """A scripted controller on the protocol's test elements (cached in ``baselines/``,
    traces beside it as ``.npz``)."""
    path = baseline_path(proto, name, test)
    key = {"episodes": proto.episodes, "seed": proto.test_seed, "test": scenarios.parse(test).text()}
    if path.is_file():
        data = read_json(path)
        if data.get("key") == key:
            return data["metrics"]
    metrics, ro = evaluate_policy(make_controller(name, TaskConfig()), test, proto.episodes, seed=proto.test_seed)
    atomic_write_json(path, {"key": key, "metrics": metrics})
    ro.save(str(path.with_suffix(".npz")))
    return metrics


def _pm(agg: dict[str, Any], key: str, digits: int = 2) -> str:
    v = agg.get(key)
    if not isinstance(v, dict) or not np.isfinite(v["mean"]):
        return "-"
    return f"{v['mean']:.{digits}f} ± {v['std']:.{digits}f}"


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def _md_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _fmt(x: Any, digits: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}f}"


# -- Table 2 ------------------------------------------------------------------------------
def table2(proto) -> str:
    rows_csv, rows_md = [], []
    for spec in proto.specs(("table2",)):
        for test in spec.tests:
            ms = _metrics(proto, spec, test)
            if not ms:
                continue
            agg = aggregate(ms)
            pr, ps = paper.TABLE2.get((spec.algo, spec.group, test), (None, None))
            r, s = agg["mean_reward"], agg["success_rate"]
            rows_csv.append({
                "algo": spec.algo, "backend": proto.backend, "train": spec.group, "test": test, "seeds": agg["seeds"],
                "mean_reward": r["mean"], "mean_reward_std": r["std"], "success_rate": s["mean"], "success_std": s["std"],
                "success_ci95_lo": s["ci95"][0], "success_ci95_hi": s["ci95"][1],
                "success_iqm": s["iqm"], "success_iqm_ci95_lo": s["iqm_ci95"][0], "success_iqm_ci95_hi": s["iqm_ci95"][1],
                "force_ratio_ideal": agg["force_ratio_ideal"]["mean"], "force_ratio_deg45": agg["force_ratio_deg45"]["mean"],
                "final_theta_deg": agg["final_theta_deg"]["mean"], "final_distance": agg["final_distance"]["mean"],
                "paper_mean_reward": pr, "paper_success": ps,
                "diff_mean_reward": None if pr is None else r["mean"] - pr,
                "diff_success": None if ps is None else s["mean"] - ps,
            })
            rows_md.append([spec.algo.upper(), spec.group, test, agg["seeds"], _pm(agg, "mean_reward"), _fmt(pr),
                            _fmt(None if pr is None else r["mean"] - pr, 2), _pm(agg, "success_rate"), _fmt(ps),
                            _fmt(None if ps is None else s["mean"] - ps, 2), _fmt(agg["force_ratio_ideal"]["mean"]),
                            _fmt(agg["force_ratio_deg45"]["mean"]), _fmt(agg["final_theta_deg"]["mean"], 1)])
    for name in ("force_feedback", "ideal", "deg45"):
        for test in scenarios.TABLE2_TEST:
            m = baseline_metrics(proto, name, test)
            rows_csv.append({"algo": name, "backend": "scripted", "train": "-", "test": test, "seeds": 1,
                             "mean_reward": m["mean_reward"], "mean_reward_std": 0.0, "success_rate": m["success_rate"],
                             "success_std": 0.0, "success_ci95_lo": None, "success_ci95_hi": None,
                             "success_iqm": None, "success_iqm_ci95_lo": None, "success_iqm_ci95_hi": None,
                             "force_ratio_ideal": m["force_ratio_ideal"], "force_ratio_deg45": m["force_ratio_deg45"],
                             "final_theta_deg": m["final_theta_deg"], "final_distance": m["final_distance"],
                             "paper_mean_reward": None, "paper_success": None, "diff_mean_reward": None, "diff_success": None})
            rows_md.append([name, "-", test, "-", _fmt(m["mean_reward"]), "-", "-", _fmt(m["success_rate"]), "-", "-",
                            _fmt(m["force_ratio_ideal"]), _fmt(m["force_ratio_deg45"]), _fmt(m["final_theta_deg"], 1)])
    _write_csv(proto.out / "table2.csv", rows_csv)
    header = ["algo", "train", "test", "seeds", "mean reward", "paper", "Δ", "success", "paper", "Δ",
              "force/ideal", "force/deg45", "final θ (deg)"]
    md = (
        "## Table 2: training and test scenarios\n\n"
        f"{proto.describe()}. Mean reward is the mean per-step adaptive normalised reward; success needs "
        "|d - d_s| <= 0.10 m and θ <= 15 deg at the end; ± is the std over seeds. Force ratios are taken at equal "
        "distance against the ideal and 45-deg straight paths on the same elements. Scripted controllers at the bottom "
        "(force_feedback is non-privileged; ideal and deg45 know the true direction).\n\n"
        + _md_table(header, rows_md) + "\n"
    )
    atomic_write_text(proto.out / "table2.md", md)
    return md


# -- Figure 2 -----------------------------------------------------------------------------
def _bar_errors(vals: list[Any], metric: str, means: np.ndarray) -> np.ndarray:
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


def fig2(proto) -> str:
    plt = setup_matplotlib()
    from flexdisassembly.experiments.protocol import FIG2_TESTS

    specs = proto.specs(("fig2",))
    rows_csv, rows_md = [], []
    table: dict[tuple[str, str, str], dict[str, Any]] = {}
    for spec in specs:
        for test in FIG2_TESTS:
            ms = _metrics(proto, spec, test)
            if not ms:
                continue
            agg = aggregate(ms)
            table[(spec.algo, spec.group, test)] = agg
            k = test.split(",")[0].split("=")[1]
            rows_csv.append({"algo": spec.algo, "group": spec.group, "train": spec.scenario, "test_k": k,
                             "seeds": agg["seeds"], "success_rate": agg["success_rate"]["mean"],
                             "success_std": agg["success_rate"]["std"], "mean_reward": agg["mean_reward"]["mean"],
                             "mean_reward_std": agg["mean_reward"]["std"], "final_distance": agg["final_distance"]["mean"],
                             "peak_force": agg["peak_force"]["mean"]})
            rows_md.append([spec.algo.upper(), spec.group.replace("fig2-", ""), k, agg["seeds"], _pm(agg, "success_rate"),
                            _pm(agg, "mean_reward"), _fmt(agg["final_distance"]["mean"], 3), _fmt(agg["peak_force"]["mean"], 1)])
    _write_csv(proto.out / "fig2.csv", rows_csv)
    images = []
    for algo in proto.fig2_algos:
        fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
        ks = [t.split(",")[0].split("=")[1] for t in FIG2_TESTS]
        x = np.arange(len(ks))
        for row, (panel, label) in enumerate((("k50", "trained on k = 50 N/m"), ("k10to200", "trained on k in [10, 200] N/m"))):
            for col, metric in enumerate(("success_rate", "mean_reward")):
                ax = axes[row, col]
                for j, reward in enumerate(("fixed", "adaptive")):
                    vals = [table.get((algo, f"fig2-{panel}-{reward}", t)) for t in FIG2_TESTS]
                    means = np.array([v[metric]["mean"] if v else np.nan for v in vals])
                    ax.bar(x + (j - 0.5) * 0.38, means, 0.38, yerr=_bar_errors(vals, metric, means), capsize=3,
                           label=f"{reward} reward", color=("0.6" if reward == "fixed" else "tab:green"))
                ax.set_title(f"{algo.upper()} {label}")
                ax.set_ylabel("success rate" if metric == "success_rate" else "mean normalised reward")
                # headroom above the [0, 1] / [-1, 1] range holds the legend, clear of the bars
                ax.set_ylim(0 if metric == "success_rate" else -1, 1.35)
                ax.set_yticks(np.linspace(0 if metric == "success_rate" else -1, 1, 5))
                ax.axhline(1.0, color="0.8", lw=0.6)
                ax.set_xticks(x, [f"k = {k}" for k in ks])
                if row == 1:
                    ax.set_xlabel("test element (N/m)")
                ax.legend(fontsize=7, loc="upper center", ncol=2, frameon=False)
        path = save_figure(fig, proto.out / f"fig2_{algo}.png")
        images.append(path)
        # the paper's view: what the agents do over a test episode
        fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
        for row, reward in enumerate(("fixed", "adaptive")):
            spec = next((s for s in specs if s.algo == algo and s.group == f"fig2-k50-{reward}"), None)
            for test in FIG2_TESTS:
                traces = _rollouts(proto, spec, test) if spec else []
                if not traces:
                    continue
                d = np.concatenate([t["distance"] for t in traces])
                f = np.concatenate([t["force"] for t in traces])
                k = test.split(",")[0].split("=")[1]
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
        images.append(save_figure(fig, proto.out / f"fig2_{algo}_episodes.png"))
    header = ["algo", "training", "test k (N/m)", "seeds", "success", "mean reward", "final d (m)", "peak force (N)"]
    md = (
        "## Figure 2: fixed against adaptive reward\n\n"
        "The paper's experiment (trained on k = 50 N/m, direction 0) and a second one trained across k in [10, 200] N/m, "
        "where a fixed reward gives each element a different optimum. All agents are scored with the adaptive reward. "
        "Trained on k = 50 N/m = k_ref, the fixed and the adaptive reward are the same function, so those two runs (same "
        "seeds) and their bars and episodes are identical; the rewards differ only when training spans several k. "
        "Error bars: success, its 95 % interval over seeds (bootstrap); mean reward, ± std over seeds.\n\n"
        + _md_table(header, rows_md) + "\n\n" + "\n\n".join(f"![{p.stem}]({p.name})" for p in images) + "\n"
    )
    atomic_write_text(proto.out / "fig2.md", md)
    return md


# -- Figure 8: force signatures ----------------------------------------------------------
def _binned(d: np.ndarray, f: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    idx = np.digitize(d, edges) - 1
    centers = 0.5 * (edges[1:] + edges[:-1])
    mean = np.full(len(centers), np.nan)
    std = np.full(len(centers), np.nan)
    for i in range(len(centers)):
        sel = f[idx == i]
        if len(sel) >= 3:
            mean[i], std[i] = sel.mean(), sel.std()
    return centers, mean, std


def _up_to_extraction(trace: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    cfg = TaskConfig()
    d, f, active = trace["distance"][:, 1:], trace["force"][:, 1:], trace["active"]
    inside = (np.abs(d - cfg.extraction_distance) <= cfg.success_distance_tol) & active
    first = np.where(inside.any(1), np.argmax(inside, 1) + 1, active.sum(1))
    keep = (np.arange(d.shape[1])[None, :] < first[:, None]) & active
    return d[keep], f[keep]


def forces(proto) -> str:
    plt = setup_matplotlib()
    specs = [s for s in proto.specs(("forces",)) if s.group == "SS"]
    edges = np.linspace(0.0, 0.30, 16)
    k = 200.0
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    dd = np.linspace(0, 0.30, 100)
    ax.plot(dd, off_axis_force(dd, k, 0.0), "k-", lw=1.2, label="ideal path (k d)")
    ax.plot(dd, off_axis_force(dd, k, np.radians(45)), "k--", lw=1.2, label="45° path ((1 + sin 45°) k d)")
    rows = []
    for spec in specs:
        traces = _rollouts(proto, spec, "SS")
        ms = _metrics(proto, spec, "SS")
        if not traces:
            continue
        d, f = zip(*(_up_to_extraction(t) for t in traces))
        c, m, s = _binned(np.concatenate(d), np.concatenate(f), edges)
        color = ALGO_COLORS.get(spec.algo)
        ax.plot(c, m, "o-", ms=3, color=color, label=f"{spec.algo.upper()} (trained and tested on S)")
        ax.fill_between(c, m - s, m + s, color=color, alpha=0.2)
        agg = aggregate(ms)
        rows.append([spec.algo.upper(), agg["seeds"], _pm(agg, "mean_force", 1), _pm(agg, "force_ratio_ideal"),
                     _pm(agg, "force_ratio_deg45"), _fmt(1 - agg["force_ratio_deg45"]["mean"], 2)])
    ff = baseline_metrics(proto, "force_feedback", "SS")
    ff_trace = load_rollout(baseline_path(proto, "force_feedback", "SS").with_suffix(".npz"))
    c, m, s = _binned(*_up_to_extraction(ff_trace), edges)
    ax.plot(c, m, "s:", ms=3, color=ALGO_COLORS["force_feedback"], label="force_feedback (scripted)")
    rows.append(["force_feedback", "-", _fmt(ff["mean_force"], 1), _fmt(ff["force_ratio_ideal"]), _fmt(ff["force_ratio_deg45"]),
                 _fmt(1 - ff["force_ratio_deg45"], 2)])
    ax.set_xlabel("distance from the grasp point d (m)")
    ax.set_ylabel("sensed force F_ee (N)")
    ax.set_title("Force signature up to extraction, S scenario (k = 200 N/m)")
    ax.legend(fontsize=7)
    path = save_figure(fig, proto.out / "fig8_forces.png")
    header = ["agent", "seeds", "mean force to extraction (N)", "force / ideal", "force / deg45", "reduction vs deg45"]
    md = (
        "## Figure 8: force signatures\n\n"
        "Force against distance up to extraction on S (mean ± std per distance bin over test episodes of the first "
        f"{proto.rollout_seeds} seeds), with the closed-form ideal and 45° paths. The paper claims at least 20 % less force "
        "than the 45° path (force/deg45 <= 0.80).\n\n" + _md_table(header, rows) + f"\n\n![forces]({path.name})\n"
    )
    atomic_write_text(proto.out / "forces.md", md)
    return md


# -- Figures 6, 7, 9, 10 (and 1, 4) ---------------------------------------------------------
def _curves_of(proto, spec) -> list[list[dict[str, float]]]:
    return [Curve.load_rows(d) for d in _finished_dirs(proto, spec)]


def curves(proto) -> str:
    plt = setup_matplotlib()
    from flexdisassembly.figures.fields import plot_fields

    specs = proto.specs(("curves",))
    images = []
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for col, train in enumerate(("SS", "OO")):
        for spec in (s for s in specs if s.group == train):
            curves_ = [c for c in _curves_of(proto, spec) if c]
            if not curves_:
                continue
            grid = np.linspace(0, proto.steps, 60)
            for row, key in enumerate(("mean_reward", "success_rate")):
                ys = np.array([np.interp(grid, [r["step"] for r in c], [r[key] for r in c]) for c in curves_])
                m, s = ys.mean(0), ys.std(0)
                color = ALGO_COLORS.get(spec.algo)
                axes[row, col].plot(grid, m, color=color, label=f"{spec.algo.upper()} ({len(curves_)} seeds)")
                lo, hi = (0.0, 1.0) if key == "success_rate" else (-1.0, 1.0)  # the metric's range
                axes[row, col].fill_between(grid, np.clip(m - s, lo, hi), np.clip(m + s, lo, hi), color=color, alpha=0.2)
        axes[0, col].set_title(f"Learning curves, trained on {train}")
        axes[0, col].set_ylabel("mean normalised reward per step")
        axes[1, col].set_ylabel("training success rate")
        axes[1, col].set_xlabel("environment steps")
        for ax in axes[:, col]:
            ax.legend(fontsize=7)
    images.append(save_figure(fig, proto.out / "fig6_learning_curves.png"))
    panels = {
        "fig7_test_episode_SS.png": ("Trained on S, tested on S", [("SS", "SS")]),
        "fig9_test_episode_OO.png": ("Trained on O, tested on O and S", [("OO", "OO"), ("OO", "SS")]),
        "fig10_test_episode_U.png": ("Trained on O, tested on unexplored U", [("OO", "UO"), ("OO", "OU"), ("OO", "UU")]),
    }
    for fname, (title, pairs) in panels.items():
        fig, axes = plt.subplots(1, len(pairs), figsize=(4.2 * len(pairs), 3.6), sharey=True, squeeze=False)
        for ax, (train, test) in zip(axes[0], pairs):
            for spec in (s for s in specs if s.group == train):
                traces = _rollouts(proto, spec, test)
                if not traces:
                    continue
                r = np.concatenate([t["reward"] for t in traces])
                steps = np.arange(1, r.shape[1] + 1)
                color = ALGO_COLORS.get(spec.algo)
                ax.plot(steps, r.mean(0), color=color, label=spec.algo.upper())
                ax.fill_between(steps, np.clip(r.mean(0) - r.std(0), -1, 1), np.clip(r.mean(0) + r.std(0), -1, 1),
                                color=color, alpha=0.2)
            ax.set_title(f"test {test}")
            ax.set_xlabel("step")
            ax.set_ylim(-1.05, 1.05)
            ax.legend(fontsize=7)
        axes[0, 0].set_ylabel("normalised reward")
        fig.suptitle(title)
        images.append(save_figure(fig, proto.out / fname))
    images += plot_fields(proto.out, k=200.0, phi_deg=0.0)
    md = (
        "## Learning curves and test episodes (Figures 6, 7, 9, 10) and the task's fields (Figures 1, 4)\n\n"
        "Learning curves: mean ± std over seeds of the training episodes' mean per-step reward and success. "
        f"Test episodes: per-step reward, mean ± std over the test episodes of the first {proto.rollout_seeds} seeds.\n\n"
        + "\n\n".join(f"![{p.stem}]({p.name})" for p in images) + "\n"
    )
    atomic_write_text(proto.out / "curves.md", md)
    return md
