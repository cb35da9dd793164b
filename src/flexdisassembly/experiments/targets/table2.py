"""Table 2: every (algorithm, training scenario) on the test scenarios, against the
paper's numbers, with the scripted controllers below (``table2.csv``, ``table2.md``).

:func:`collect` gathers the numbers, :func:`csv_rows` / :func:`md_rows` format them,
:func:`write` writes the files; :func:`build` does all three.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from flexdisassembly import scenarios
from flexdisassembly.evaluation.runs import aggregate
from flexdisassembly.experiments import paper, results
from flexdisassembly.experiments.plan import BASELINES
from flexdisassembly.experiments.scripted import baseline_metrics
from flexdisassembly.experiments.tables import fmt, md_table, pm, write_csv
from flexdisassembly.io import atomic_write_text

HEADER = ["algo", "train", "test", "seeds", "mean reward", "paper", "Δ", "success", "paper", "Δ",
          "force/ideal", "force/deg45", "final θ (deg)"]


@dataclass(frozen=True)
class AgentRow:
    """Aggregated metrics (over seeds) of one (algorithm, training scenario) on one test."""

    algo: str
    backend: str
    train: str
    test: str
    agg: dict[str, Any]


@dataclass(frozen=True)
class ScriptedRow:
    """A scripted controller's metrics on one test."""

    name: str
    test: str
    metrics: dict[str, Any]


def collect(proto: Any) -> tuple[list[AgentRow], list[ScriptedRow]]:
    agents = []
    for spec in proto.specs(("table2",)):
        for test in spec.tests:
            ms = results.metrics(proto, spec, test)
            if ms:
                agents.append(AgentRow(spec.algo, proto.backend, spec.group, test, aggregate(ms)))
    scripted = [ScriptedRow(name, test, baseline_metrics(proto, name, test))
                for name in BASELINES for test in scenarios.TABLE2_TEST]
    return agents, scripted


def csv_rows(agents: list[AgentRow], scripted: list[ScriptedRow]) -> list[dict[str, Any]]:
    rows = []
    for a in agents:
        agg = a.agg
        pr, ps = paper.TABLE2.get((a.algo, a.train, a.test), (None, None))
        r, s = agg["mean_reward"], agg["success_rate"]
        rows.append({
            "algo": a.algo, "backend": a.backend, "train": a.train, "test": a.test, "seeds": agg["seeds"],
            "mean_reward": r["mean"], "mean_reward_std": r["std"], "success_rate": s["mean"], "success_std": s["std"],
            "success_ci95_lo": s["ci95"][0], "success_ci95_hi": s["ci95"][1],
            "success_iqm": s["iqm"], "success_iqm_ci95_lo": s["iqm_ci95"][0], "success_iqm_ci95_hi": s["iqm_ci95"][1],
            "force_ratio_ideal": agg["force_ratio_ideal"]["mean"], "force_ratio_deg45": agg["force_ratio_deg45"]["mean"],
            "final_theta_deg": agg["final_theta_deg"]["mean"], "final_distance": agg["final_distance"]["mean"],
            "paper_mean_reward": pr, "paper_success": ps,
            "diff_mean_reward": None if pr is None else r["mean"] - pr,
            "diff_success": None if ps is None else s["mean"] - ps,
        })
    for b in scripted:
        m = b.metrics
        rows.append({"algo": b.name, "backend": "scripted", "train": "-", "test": b.test, "seeds": 1,
                     "mean_reward": m["mean_reward"], "mean_reward_std": 0.0, "success_rate": m["success_rate"],
                     "success_std": 0.0, "success_ci95_lo": None, "success_ci95_hi": None,
                     "success_iqm": None, "success_iqm_ci95_lo": None, "success_iqm_ci95_hi": None,
                     "force_ratio_ideal": m["force_ratio_ideal"], "force_ratio_deg45": m["force_ratio_deg45"],
                     "final_theta_deg": m["final_theta_deg"], "final_distance": m["final_distance"],
                     "paper_mean_reward": None, "paper_success": None, "diff_mean_reward": None, "diff_success": None})
    return rows


def md_rows(agents: list[AgentRow], scripted: list[ScriptedRow]) -> list[list[Any]]:
    rows = []
    for a in agents:
        agg = a.agg
        pr, ps = paper.TABLE2.get((a.algo, a.train, a.test), (None, None))
        r, s = agg["mean_reward"], agg["success_rate"]
        rows.append([a.algo.upper(), a.train, a.test, agg["seeds"], pm(agg, "mean_reward"), fmt(pr),
                     fmt(None if pr is None else r["mean"] - pr, 2), pm(agg, "success_rate"), fmt(ps),
                     fmt(None if ps is None else s["mean"] - ps, 2), fmt(agg["force_ratio_ideal"]["mean"]),
                     fmt(agg["force_ratio_deg45"]["mean"]), fmt(agg["final_theta_deg"]["mean"], 1)])
    for b in scripted:
        m = b.metrics
        rows.append([b.name, "-", b.test, "-", fmt(m["mean_reward"]), "-", "-", fmt(m["success_rate"]), "-", "-",
                     fmt(m["force_ratio_ideal"]), fmt(m["force_ratio_deg45"]), fmt(m["final_theta_deg"], 1)])
    return rows


def write(proto: Any, agents: list[AgentRow], scripted: list[ScriptedRow]) -> str:
    write_csv(proto.out / "table2.csv", csv_rows(agents, scripted))
    md = (
        "## Table 2: training and test scenarios\n\n"
        f"{proto.describe()}. Mean reward is the mean per-step adaptive normalised reward; success needs "
        "|d - d_s| <= 0.10 m and θ <= 15 deg at the end; ± is the std over seeds. Force ratios are taken at equal "
        "distance against the ideal and 45-deg straight paths on the same elements. Scripted controllers at the bottom "
        "(force_feedback is non-privileged; ideal and deg45 know the true direction).\n\n"
        + md_table(HEADER, md_rows(agents, scripted)) + "\n"
    )
    atomic_write_text(proto.out / "table2.md", md)
    return md


def build(proto: Any) -> str:
    """Write Table 2 into ``proto.out``; returns its Markdown section."""
    return write(proto, *collect(proto))
