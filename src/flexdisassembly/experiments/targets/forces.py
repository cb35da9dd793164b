"""Figure 8: force against distance up to extraction on S, the agents beside the
closed-form ideal and 45° paths and the scripted ``force_feedback``
(``forces.md``, ``fig8_forces.png``).

:func:`collect` bins the kept traces, :func:`plot` draws, :func:`write` writes the
table; :func:`build` does all three.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.evaluation.runs import aggregate
from flexdisassembly.experiments import results
from flexdisassembly.experiments.scripted import baseline_metrics, baseline_rollout
from flexdisassembly.experiments.tables import fmt, md_table, pm
from flexdisassembly.figures.style import ALGO_COLORS, caption, save_figure, setup_matplotlib
from flexdisassembly.io import atomic_write_text
from flexdisassembly.physics.force import off_axis_force
from flexdisassembly.task import TaskConfig

HEADER = ["agent", "seeds", "mean force to extraction (N)", "force / ideal", "force / deg45", "reduction vs deg45"]
EDGES = np.linspace(0.0, 0.30, 16)  # distance bins (m)
K = 200.0  # the S scenario's stiffness (N/m)


@dataclass(frozen=True)
class Signature:
    """Binned force up to extraction: bin centres, mean and std per bin."""

    centers: np.ndarray
    mean: np.ndarray
    std: np.ndarray


@dataclass(frozen=True)
class AgentForces:
    algo: str
    signature: Signature
    agg: dict[str, Any]


def binned(d: np.ndarray, f: np.ndarray, edges: np.ndarray) -> Signature:
    idx = np.digitize(d, edges) - 1
    centers = 0.5 * (edges[1:] + edges[:-1])
    mean = np.full(len(centers), np.nan)
    std = np.full(len(centers), np.nan)
    for i in range(len(centers)):
        sel = f[idx == i]
        if len(sel) >= 3:
            mean[i], std[i] = sel.mean(), sel.std()
    return Signature(centers, mean, std)


def up_to_extraction(trace: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(distance, force) of every active step before the element is first extracted."""
    cfg = TaskConfig()
    d, f, active = trace["distance"][:, 1:], trace["force"][:, 1:], trace["active"]
    inside = (np.abs(d - cfg.extraction_distance) <= cfg.success_distance_tol) & active
    first = np.where(inside.any(1), np.argmax(inside, 1) + 1, active.sum(1))
    keep = (np.arange(d.shape[1])[None, :] < first[:, None]) & active
    return d[keep], f[keep]


def collect(proto: Any) -> tuple[list[AgentForces], dict[str, Any], Signature]:
    """The agents trained on S (with kept traces), and ``force_feedback``'s metrics and signature."""
    agents = []
    for spec in (s for s in proto.specs(("forces",)) if s.group == "SS"):
        traces = results.rollouts(proto, spec, "SS")
        if not traces:
            continue
        d, f = zip(*(up_to_extraction(t) for t in traces))
        agents.append(AgentForces(spec.algo, binned(np.concatenate(d), np.concatenate(f), EDGES),
                                  aggregate(results.metrics(proto, spec, "SS"))))
    ff = baseline_metrics(proto, "force_feedback", "SS")
    ff_signature = binned(*up_to_extraction(baseline_rollout(proto, "force_feedback", "SS")), EDGES)
    return agents, ff, ff_signature


def plot(plt: Any, agents: list[AgentForces], ff_signature: Signature, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    dd = np.linspace(0, 0.30, 100)
    ax.plot(dd, off_axis_force(dd, K, 0.0), "k-", lw=1.2, label="ideal path (k d)")
    ax.plot(dd, off_axis_force(dd, K, np.radians(45)), "k--", lw=1.2, label="45° path ((1 + sin 45°) k d)")
    for a in agents:
        c, m, s = a.signature.centers, a.signature.mean, a.signature.std
        color = ALGO_COLORS.get(a.algo)
        ax.plot(c, m, "o-", ms=3, color=color, label=f"{a.algo.upper()} (trained and tested on S)")
        ax.fill_between(c, m - s, m + s, color=color, alpha=0.2)
    ax.plot(ff_signature.centers, ff_signature.mean, "s:", ms=3, color=ALGO_COLORS["force_feedback"],
            label="force_feedback (scripted)")
    ax.set_xlabel("distance from the grasp point d (m)")
    ax.set_ylabel("sensed force F_ee (N)")
    ax.set_title("Force signature up to extraction, S scenario (k = 200 N/m)")
    ax.legend(fontsize=7)
    seeds = sorted({a.agg["seeds"] for a in agents})
    caption(fig, "Markers: mean sensed force per distance bin. Bands: ± 1 std in each bin over every test step of "
            f"{'/'.join(map(str, seeds)) or 'no'} seeds pooled.")
    return save_figure(fig, path)


def md_rows(agents: list[AgentForces], ff: dict[str, Any]) -> list[list[Any]]:
    rows = [[a.algo.upper(), a.agg["seeds"], pm(a.agg, "mean_force", 1), pm(a.agg, "force_ratio_ideal"),
             pm(a.agg, "force_ratio_deg45"), fmt(1 - a.agg["force_ratio_deg45"]["mean"], 2)] for a in agents]
    rows.append(["force_feedback", "-", fmt(ff["mean_force"], 1), fmt(ff["force_ratio_ideal"]), fmt(ff["force_ratio_deg45"]),
                 fmt(1 - ff["force_ratio_deg45"], 2)])
    return rows


def write(proto: Any, agents: list[AgentForces], ff: dict[str, Any], image: Path) -> str:
    md = (
        "## Figure 8: force signatures\n\n"
        "Force against distance up to extraction on S (mean ± std per distance bin over test episodes of the first "
        f"{proto.rollout_seeds} seeds), with the closed-form ideal and 45° paths. The paper claims at least 20 % less force "
        "than the 45° path (force/deg45 <= 0.80).\n\n" + md_table(HEADER, md_rows(agents, ff)) + f"\n\n![forces]({image.name})\n"
    )
    atomic_write_text(proto.out / "forces.md", md)
    return md


def build(proto: Any) -> str:
    """Write Figure 8 into ``proto.out``; returns its Markdown section."""
    plt = setup_matplotlib()
    agents, ff, ff_signature = collect(proto)
    image = plot(plt, agents, ff_signature, proto.out / "fig8_forces.png")
    return write(proto, agents, ff, image)
