"""Rebuild the simulated iiwa 14's feasibility map (package data) and its figure, and check
it against full MuJoCo episodes of the ``ideal`` controller.

    python studies/robot_feasibility.py [--phi-step 5] [--points 12] [--margin 0.85]
        [--check-phi-step 15] [--check-k 10] [--episodes 3] [--figure docs/figures/robot_feasibility.png]

1. Static capacity (``robot/capacity.py``) along the ideal line at every ``phi`` of the
   grid, ``points`` distances out to ``d_s``, in the controller's posture and in the best
   elbow swivel; written to ``src/flexdisassembly/data/robot/feasibility.json``.
2. The check: ``ideal`` on the robot for each (k, phi) of a coarser grid (k log-spaced
   10..1500 N/m), ``episodes`` episodes each from the test seed; an element behaves as
   feasible when every episode succeeds and no joint saturates (torque ratio < 0.999).
   Prints the agreement of the map with the episodes and draws both in the figure.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "flexdisassembly" / "data" / "robot" / "feasibility.json"


def build_map(env, phi_grid, distances, margin: float) -> dict:
    from flexdisassembly.envs.mujoco_env import TOOL_QUAT
    from flexdisassembly.robot.capacity import CapacityProbe
    from flexdisassembly.robot.feasibility import SCHEMA

    probe = CapacityProbe(env.model, env.home, env._G, TOOL_QUAT)
    ctl = [probe.line(phi, distances, "controller") for phi in phi_grid]
    best = [probe.line(phi, distances, "best") for phi in phi_grid]
    cfg = env.config
    return {
        "schema": SCHEMA,
        "about": "static holding capacity of the simulated iiwa 14 along the ideal line from G "
                 "(rows phi_deg, columns distance); rebuilt by studies/robot_feasibility.py",
        "layout": asdict(env.robot.layout),
        "extraction_distance": cfg.extraction_distance,
        "success_distance_tol": cfg.success_distance_tol,
        "margin": margin,
        "phi_deg": [float(p) for p in phi_grid],
        "distance": [float(d) for d in distances],
        "capacity_N": [np.round(line.capacity, 2).tolist() for line in ctl],
        "limit": [line.limit.tolist() for line in ctl],
        "best_capacity_N": [np.round(line.capacity, 2).tolist() for line in best],
        "best_limit": [line.limit.tolist() for line in best],
    }


def ideal_episodes(k: float, phi: float, episodes: int, seed: int) -> tuple[float, float, float]:
    """``ideal`` on the robot: success rate, largest joint torque ratio, mean final distance."""
    from flexdisassembly.baselines.controllers import StraightLineController
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    env = FlexibleExtractionMujocoEnv(f"k={k:g},phi={phi:g}")
    ctl = StraightLineController(env.config)
    wins, worst, final = 0, 0.0, []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        ctl.reset(1)
        done = False
        while not done:
            a = ctl(obs[None], {"phi_deg": np.array([info["phi_deg"]])})[0]
            obs, _, term, trunc, info = env.step(a)
            worst = max(worst, info["max_torque_ratio"])
            done = term or trunc
        wins += bool(info.get("success"))
        final.append(info["distance"])
    env.close()
    return wins / episodes, worst, float(np.mean(final))


def check(fmap, phis, ks, episodes: int, seed: int) -> list[dict]:
    rows = []
    for phi in phis:
        edge = fmap.verdict(10.0, float(phi)).k_max  # and just inside / outside the map's edge
        near = [f * edge for f in (0.9, 1.1) if 10.0 <= f * edge <= 1500.0]
        for k in sorted([*ks, *near]):
            succ, worst, final = ideal_episodes(float(k), float(phi), episodes, seed)
            v = fmap.verdict(float(k), float(phi))
            behaved = succ == 1.0 and worst < 0.999
            rows.append({"k": float(k), "phi": float(phi), "success": succ, "max_torque_ratio": worst,
                         "final_distance": final, "map": v.label, "k_max": v.k_max,
                         "agree": behaved == v.feasible})
    return rows


def figure(fmap, rows, path: Path) -> None:
    from flexdisassembly.figures.style import save_figure, setup_matplotlib
    from flexdisassembly.scenarios import SCENARIO_SETS, parse

    plt = setup_matplotlib()
    fig, ax = plt.subplots(figsize=(7.5, 5.6))
    phi = fmap.phi_deg
    k_ds, _ = fmap.row_limits(fmap.extraction_distance)
    k_tol, _ = fmap.row_limits(fmap.extraction_distance - fmap.tol)
    k_best, _ = fmap.row_limits(fmap.extraction_distance, best=True)
    top = 3000.0
    ax.fill_between(phi, np.minimum(k_ds, top), top, color="tab:red", alpha=0.12, lw=0, label="infeasible (map)")
    ax.plot(phi, k_ds, color="tab:red", lw=2, label=f"map edge: holds k d to d_s ({fmap.margin:.2f} of static capacity)")
    ax.plot(phi, k_tol, color="tab:red", lw=1, ls=":", label="holds k d to d_s - tol (success band's near edge)")
    ax.plot(phi, k_best, color="0.3", lw=1, ls="--", label="same margin, best elbow swivel (a better posture planner)")
    ok = [r for r in rows if r["success"] == 1.0 and r["max_torque_ratio"] < 0.999]
    bad = [r for r in rows if r not in ok]
    ax.scatter([r["phi"] for r in ok], [r["k"] for r in ok], s=16, c="tab:green", label="ideal: all succeed, no saturation")
    ax.scatter([r["phi"] for r in bad], [r["k"] for r in bad], s=22, c="tab:red", marker="x",
               label="ideal: a joint saturates or an episode fails")
    held = [parse(s) for s in SCENARIO_SETS["heldout"]]
    ax.scatter([s.phi_deg.lo for s in held], [s.k.lo for s in held], s=90, facecolors="none", edgecolors="k",
               label="heldout elements")
    ax.set(xscale="linear", yscale="log", xlim=(-92, 92), ylim=(8, top), xlabel="phi (deg)", ylabel="k (N/m)",
           title="Which elements the simulated iiwa 14 can extract")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    fig.tight_layout()
    save_figure(fig, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phi-step", type=float, default=5.0)
    ap.add_argument("--points", type=int, default=12, help="distances along each line")
    ap.add_argument("--margin", type=float, default=0.85, help="usable fraction of the static capacity")
    ap.add_argument("--check-phi-step", type=float, default=15.0)
    ap.add_argument("--check-k", type=int, default=10, help="k values of the check, log-spaced 10..1500")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1_000_000)
    ap.add_argument("--out", type=Path, default=DATA)
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "robot_feasibility.png")
    ap.add_argument("--results", type=Path, default=None, help="also write the check's rows as JSON")
    args = ap.parse_args()

    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    from flexdisassembly.io import atomic_write_json
    from flexdisassembly.robot.feasibility import FeasibilityMap

    t0 = time.perf_counter()
    env = FlexibleExtractionMujocoEnv("S")
    phis = np.arange(-90.0, 90.0 + 1e-9, args.phi_step)
    dists = np.linspace(env.config.extraction_distance / args.points, env.config.extraction_distance, args.points)
    doc = build_map(env, phis, dists, args.margin)
    atomic_write_json(args.out, doc)
    fmap = FeasibilityMap(doc)
    print(f"map: {len(phis)} x {len(dists)} points in {time.perf_counter() - t0:.1f} s -> {args.out.name}")
    best, _ = fmap.row_limits(fmap.extraction_distance, best=True)
    band, _ = fmap.row_limits(fmap.extraction_distance - fmap.tol)
    print(f"  k_max (N/m): the map's edge | static, controller posture | static, best swivel | map, to d_s - tol")
    for phi, k, why, kb, ks in zip(phis, *fmap.row_limits(fmap.extraction_distance), best, band):
        print(f"  phi {phi:6.1f} deg: {k:7.1f} ({why}) | {k / args.margin:7.1f} | {kb / args.margin:7.1f} | {ks:7.1f}")
    rows = check(fmap, np.arange(-90.0, 90.0 + 1e-9, args.check_phi_step), np.geomspace(10, 1500, args.check_k),
                 args.episodes, args.seed)
    agree = sum(r["agree"] for r in rows)
    print(f"check: map agrees with ideal's episodes on {agree} of {len(rows)} elements ({args.episodes} episodes each)")
    for r in rows:
        if not r["agree"]:
            print(f"  disagree: k {r['k']:.0f} phi {r['phi']:.0f}: map {r['map']} (k_max {r['k_max']:.0f}); "
                  f"ideal success {r['success']:.2f}, max torque ratio {r['max_torque_ratio']:.2f}")
    if args.results:
        atomic_write_json(args.results, {"rows": rows, "agree": agree, "elements": len(rows)})
    figure(fmap, rows, args.figure)
    print(f"figure -> {args.figure.name}; {time.perf_counter() - t0:.0f} s in all")


if __name__ == "__main__":
    main()
