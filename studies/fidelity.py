"""Fidelity side note: at which success thresholds would the paper's Table 2 success
column be reproduced by the paper-observation agents?

The paper's agents trained on OO report success 1.00 on SS and OO; ours, with the same
memoryless observation, reach 0.1 to 0.2 on OO because they stop short of the
``|d - d_s| <= 0.10 m`` window (docs/results.md). This script trains SAC, DDPG and PPO
on OO (JAX backend, paper observation, the shipped agent configs), rolls each seed out
on the five Table 2 test scenarios, and recomputes success on a grid of distance
windows ``w`` (``|d - d_s| <= w``) and direction thresholds ``a`` (``theta <= a``) from
the final states. It then reads off which ``(w, a)`` reproduce the paper's success
column within ``--tol`` on every test scenario, per algorithm.

    python studies/fidelity.py --runs runs/fidelity --seeds 5 --steps 300000 \
        --figure docs/figures/fidelity_thresholds.png --doc docs/fidelity.md

Training is resumable (finished seeds are kept); the rollouts take seconds.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.experiments.paper import TABLE2

BEGIN, END = "<!-- fidelity:begin -->", "<!-- fidelity:end -->"
ALGOS = ("sac", "ddpg", "ppo")
TESTS = scenarios.SCENARIO_SETS["table2"] if hasattr(scenarios, "SCENARIO_SETS") else scenarios.TABLE2_TEST
WINDOWS = np.round(np.arange(0.0, 0.3401, 0.01), 2)  # m
ANGLES = np.arange(0.0, 90.01, 1.0)  # deg
PAPER_W, PAPER_A = 0.10, 15.0


def train(runs: Path, algo: str, seeds: int, steps: int) -> list[Path]:
    """Train (or reuse) ``seeds`` JAX runs of ``algo`` on OO, in one vmapped program."""
    from flexdisassembly.agents import RunConfig
    from flexdisassembly.agents.jax_backend import train_seeds
    from flexdisassembly.agents.jax_backend.trainer import stderr_progress

    rcs = [RunConfig(algo=algo, scenario="OO", steps=steps, seed=s, backend="jax") for s in range(seeds)]
    dirs = [runs / f"{algo}-OO-{s}" for s in range(seeds)]
    t0 = time.perf_counter()
    train_seeds(rcs, dirs, progress=stderr_progress)
    print(f"{algo}: {seeds} seeds ready ({time.perf_counter() - t0:.0f} s)", flush=True)
    return dirs


def final_states(run_dir: Path, test: str, episodes: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """Final distance error |d - d_s| and final angle theta of each test episode."""
    from flexdisassembly.agents import RunConfig, load_run_policy
    from flexdisassembly.evaluation.evaluate import evaluate_policy
    from flexdisassembly.evaluation.runs import evaluation_config

    cfg = evaluation_config(RunConfig.load(run_dir))
    metrics, ro = evaluate_policy(load_run_policy(run_dir), test, episodes, config=cfg)
    return np.abs(ro.final("distance") - cfg.extraction_distance), ro.final("theta_deg"), metrics


def success_grid(derr: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Success rate on the (window, angle) grid: shape (len(WINDOWS), len(ANGLES))."""
    pos = derr[None, :] <= WINDOWS[:, None] + 1e-12
    ang = theta[None, :] <= ANGLES[:, None] + 1e-9
    return (pos[:, None, :] & ang[None, :, :]).mean(axis=-1)


def read_off(grid: dict[str, np.ndarray], paper: dict[str, float], tol: float) -> dict:
    """Where the mean success over seeds matches the paper on every test within ``tol``."""
    dev = np.max([np.abs(grid[t] - paper[t]) for t in paper], axis=0)  # (W, A)
    iw, ia = int(np.argmin(np.abs(WINDOWS - PAPER_W))), int(np.argmin(np.abs(ANGLES - PAPER_A)))
    ok = dev <= tol + 1e-12
    out = {"deviation_at_paper_thresholds": float(dev[iw, ia])}
    # angle alone (window kept at 0.10 m), window alone (angle kept at 15 deg)
    a_ok = ANGLES[ok[iw]]
    w_ok = WINDOWS[ok[:, ia]]
    out["angle_only"] = [float(a_ok.min()), float(a_ok.max())] if a_ok.size else None
    out["window_only"] = [float(w_ok.min()), float(w_ok.max())] if w_ok.size else None
    if ok.any():
        # smallest window that works with some angle, and that window's angle range
        w_i = int(np.flatnonzero(ok.any(axis=1))[0])
        a_sel = ANGLES[ok[w_i]]
        out["joint_smallest_window"] = {"window": float(WINDOWS[w_i]), "angles": [float(a_sel.min()), float(a_sel.max())]}
        out["joint_region_cells"] = int(ok.sum())
    else:
        out["joint_smallest_window"] = None
        out["joint_region_cells"] = 0
    best = np.unravel_index(int(np.argmin(dev)), dev.shape)
    out["best"] = {"window": float(WINDOWS[best[0]]), "angle": float(ANGLES[best[1]]), "deviation": float(dev[best])}
    return out


def figure(path: Path, grids: dict, paper: dict, seeds: int, reads: dict) -> None:
    """Per algorithm: success vs window, success vs angle (solid: the other threshold at
    the paper's value; dashed: relaxed), and the map of the largest |ours - paper|."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    iw, ia = int(np.argmin(np.abs(WINDOWS - PAPER_W))), int(np.argmin(np.abs(ANGLES - PAPER_A)))
    iw2, ia2 = int(np.argmin(np.abs(WINDOWS - 0.20))), int(np.argmin(np.abs(ANGLES - 45.0)))
    colors = dict(zip(TESTS, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    fig, axes = plt.subplots(len(ALGOS), 3, figsize=(14, 3.2 * len(ALGOS)), squeeze=False,
                             gridspec_kw={"width_ratios": [1, 1, 1.1]})
    for r, algo in enumerate(ALGOS):
        a0, a1, a2 = axes[r]
        for t in TESTS:
            g, p = grids[algo][t], paper[algo][t]
            a0.plot(WINDOWS, g[:, ia], color=colors[t], label=f"OO→{t}")
            a0.plot(WINDOWS, g[:, ia2], color=colors[t], ls="--", lw=1)
            a1.plot(ANGLES, g[iw, :], color=colors[t], label=f"OO→{t}")
            a1.plot(ANGLES, g[iw2, :], color=colors[t], ls="--", lw=1)
            for ax in (a0, a1):
                ax.axhline(p, color=colors[t], ls=":", lw=1.5)
        a0.axvline(PAPER_W, color="k", lw=0.8)
        a1.axvline(PAPER_A, color="k", lw=0.8)
        a0.set_ylim(-0.03, 1.03)
        a1.set_ylim(-0.03, 1.03)
        a0.set_ylabel(f"{algo.upper()}: success")
        a0.set_title(f"{algo.upper()}: vs window (solid a = {PAPER_A:g}°, dashed a = 45°)", fontsize=9)
        a1.set_title(f"{algo.upper()}: vs angle (solid w = {PAPER_W:g} m, dashed w = 0.20 m)", fontsize=9)
        dev = np.max([np.abs(grids[algo][t] - paper[algo][t]) for t in TESTS], axis=0)
        im = a2.imshow(dev.T, origin="lower", aspect="auto", cmap="viridis_r", vmin=0, vmax=1,
                       extent=[WINDOWS[0] - 0.005, WINDOWS[-1] + 0.005, ANGLES[0] - 0.5, ANGLES[-1] + 0.5])
        a2.contour(WINDOWS, ANGLES, dev.T, levels=[0.05], colors="w", linewidths=1.2)
        a2.plot([PAPER_W], [PAPER_A], "r+", ms=10, mew=2, label="paper's thresholds")
        b = reads[algo]["best"]
        a2.plot([b["window"]], [b["angle"]], "wx", ms=8, mew=2, label=f"best: {b['deviation']:.2f}")
        a2.set_title(f"{algo.upper()}: largest |ours − paper| over the 5 tests (white: 0.05)", fontsize=9)
        a2.set_ylabel("a (deg)")
        a2.legend(fontsize=7, loc="upper right")
        fig.colorbar(im, ax=a2)
    axes[-1, 0].set_xlabel("distance window w (m): |d − d_s| ≤ w")
    axes[-1, 1].set_xlabel("direction threshold a (deg): θ ≤ a")
    axes[-1, 2].set_xlabel("w (m)")
    axes[0, 1].legend(fontsize=8, loc="center right")
    fig.suptitle(f"Paper-observation agents trained on OO (JAX, {seeds} seeds, mean over seeds); dotted: the paper's "
                 f"success; black lines / red cross: the paper's thresholds (0.10 m, 15°)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def section(command: str, seeds: int, steps: int, episodes: int, tol: float, grids, paper, reads, wall: float) -> str:
    iw, ia = int(np.argmin(np.abs(WINDOWS - PAPER_W))), int(np.argmin(np.abs(ANGLES - PAPER_A)))

    def rng(x):
        return "none" if x is None else (f"{x[0]:g}" if x[0] == x[1] else f"{x[0]:g} to {x[1]:g}")

    lines = [BEGIN, f"`{command}` ({wall:.0f} s, {seeds} seeds x {steps:,} steps per algorithm, {episodes} test "
             f"episodes per seed and scenario, test seeds from 1,000,000)", "",
             "Success at the paper's thresholds (w = 0.10 m, a = 15 deg), mean over seeds, against the paper:", "",
             "| algo | " + " | ".join(f"OO→{t} (ours / paper)" for t in TESTS) + " |",
             "|---|" + "---|" * len(TESTS)]
    for algo in ALGOS:
        lines.append(f"| {algo.upper()} | " + " | ".join(f"{grids[algo][t][iw, ia]:.2f} / {paper[algo][t]:.2f}" for t in TESTS) + " |")
    lines += ["", f"Thresholds at which every test scenario's mean success is within {tol:g} of the paper's "
              "(grid: w 0 to 0.34 m in 0.01 m steps, a 0 to 90 deg in 1 deg steps):", "",
              "| algo | max deviation at (0.10 m, 15°) | a alone (w = 0.10 m) | w alone (a = 15°) | smallest w with some a: w, a range | best (w, a): max deviation |",
              "|---|---|---|---|---|---|"]
    for algo in ALGOS:
        r = reads[algo]
        j = r["joint_smallest_window"]
        jt = "none" if j is None else f"{j['window']:g} m, {rng(j['angles'])}°"
        b = r["best"]
        lines.append(f"| {algo.upper()} | {r['deviation_at_paper_thresholds']:.2f} | {rng(r['angle_only'])}"
                     f"{'' if r['angle_only'] is None else '°'} | {rng(r['window_only'])}"
                     f"{'' if r['window_only'] is None else ' m'} | {jt} | ({b['window']:g} m, {b['angle']:g}°): "
                     f"{b['deviation']:.2f} |")
    lines.append(END)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", required=True, help="folder for the run folders (resumable)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--tol", type=float, default=0.05, help="largest |ours - paper| per test scenario (0.05)")
    ap.add_argument("--figure", default=None, help="write the success-vs-threshold figure here (.png)")
    ap.add_argument("--doc", default=None, help="(re)write the marked section of this Markdown file")
    args = ap.parse_args()
    runs = Path(args.runs)
    t0 = time.perf_counter()
    paper = {a: {t: TABLE2[(a, "OO", t)][1] for t in TESTS} for a in ALGOS}
    grids: dict[str, dict[str, np.ndarray]] = {}
    per_seed: dict[str, dict[str, list]] = {}
    for algo in ALGOS:
        dirs = train(runs, algo, args.seeds, args.steps)
        grids[algo], per_seed[algo] = {}, {}
        for t in TESTS:
            gs = []
            for d in dirs:
                derr, theta, m = final_states(d, t, args.episodes)
                gs.append(success_grid(derr, theta))
                per_seed[algo].setdefault(t, []).append(m["success_rate"])
            grids[algo][t] = np.mean(gs, axis=0)
    reads = {a: read_off(grids[a], paper[a], args.tol) for a in ALGOS}
    wall = time.perf_counter() - t0
    print(json.dumps({"read_off": reads, "success_per_seed": per_seed}, indent=1))
    command = (f"python studies/fidelity.py --runs RUNS --seeds {args.seeds} --steps {args.steps} "
               f"--episodes {args.episodes} --tol {args.tol:g}"
               + (f" --figure {args.figure}" if args.figure else "") + (f" --doc {args.doc}" if args.doc else ""))
    from flexdisassembly.io import atomic_write_json, write_marked_block

    atomic_write_json(runs / "fidelity.json", {"windows": WINDOWS.tolist(), "angles": ANGLES.tolist(), "paper": paper,
                                               "read_off": reads, "success_per_seed": per_seed,
                                               "grids": {a: {t: g.tolist() for t, g in gs.items()} for a, gs in grids.items()}})
    if args.figure:
        figure(Path(args.figure), grids, paper, args.seeds, reads)
        print(f"wrote {args.figure}")
    if args.doc:
        doc = Path(args.doc)
        new = section(command, args.seeds, args.steps, args.episodes, args.tol, grids, paper, reads, wall)
        try:
            write_marked_block(doc, BEGIN, END, new, new_file="# Fidelity: success thresholds\n\n" + BEGIN + "\n" + END + "\n")
        except ValueError as exc:
            raise SystemExit(f"--doc: {exc}") from None
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
