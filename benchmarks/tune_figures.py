"""Optuna's figures of a tuning study: optimisation history and parameter importances (PNG).

    python benchmarks/tune_figures.py STUDY_DB --out docs/figures --prefix tune-ppo-OO

Uses Optuna's matplotlib visualisation module; prints Table 1's (trial 0's) rank in the study.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("db", help="the study's SQLite file")
    ap.add_argument("--out", required=True)
    ap.add_argument("--prefix", default="tune")
    a = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna
    from optuna.visualization import matplotlib as ovm

    study = optuna.load_study(study_name=None, storage=f"sqlite:///{Path(a.db).resolve()}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, fn in (("history", ovm.plot_optimization_history), ("importances", ovm.plot_param_importances)):
        ax = fn(study)
        ax.figure.set_size_inches(8, 5)
        ax.figure.tight_layout()
        ax.figure.savefig(out / f"{a.prefix}-{name}.png", dpi=100)
        plt.close(ax.figure)
    done = sorted((t for t in study.trials if t.state.name == "COMPLETE"), key=lambda t: -t.value)
    rank = next((i + 1 for i, t in enumerate(done) if t.number == 0), None)
    best = done[0]
    states = [t.state.name for t in study.trials]
    print(f"{len(done)} completed, {states.count('PRUNED')} pruned, of {len(study.trials)}; best trial {best.number} {best.value:.3f}; "
          f"trial 0 (Table 1) rank {rank}" + (f", {study.trials[0].value:.3f}" if rank else " (not completed)"))
    t0 = study.trials[0]
    if t0.intermediate_values:  # its standing at each report, among the trials that made that report
        for k, step in enumerate(sorted(t0.intermediate_values)):
            peers = [t.intermediate_values[sorted(t.intermediate_values)[k]] for t in study.trials
                     if len(t.intermediate_values) > k]
            v = t0.intermediate_values[step]
            print(f"  report {k + 1} (step {step:,}): trial 0 {v:.3f}, rank {1 + sum(p > v for p in peers)} of {len(peers)}")


if __name__ == "__main__":
    main()
