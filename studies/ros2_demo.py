"""``flexdis ros2 demo`` on every held-out element, and the same elements through
``flexdis evaluate``'s rollout, side by side: DDS in the loop must change nothing.

    python studies/ros2_demo.py --policy force_feedback --policy LABEL=RUN ... \
        --episodes 5 [--rate 20] [--sim mujoco] [--json FILE] [--out docs/deployment.md]

Each demo runs the controller and the sim as two processes in a loopback-only network
namespace (the demo makes it). ``--out`` rewrites the "## Measured: ROS 2 demo" section
(with ``--sim mujoco``: "## Measured: ROS 2 demo on the robot"). POLICY: a run folder,
``pretrained:NAME``, a controller name or an ``.onnx`` file.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from flexdisassembly import load_policy
from flexdisassembly.evaluation import evaluate_policy
from flexdisassembly.io import atomic_write_json, write_markdown_section
from flexdisassembly.scenarios import SCENARIO_SETS

HELDOUT = SCENARIO_SETS["heldout"]  # the named held-out set (scenarios.py)
HEADINGS = {"analytic": "## Measured: ROS 2 demo", "mujoco": "## Measured: ROS 2 demo on the robot"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", required=True, metavar="[LABEL=]POLICY")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--sim", choices=sorted(HEADINGS), default="analytic")
    ap.add_argument("--json", default=None)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    robot = args.sim == "mujoco"
    policies = dict(p.split("=", 1)[::-1] if "=" in p else (p, Path(p).name) for p in args.policy)
    raw = []
    with tempfile.TemporaryDirectory() as tmp:
        for spec, label in policies.items():
            for scen in HELDOUT:
                out = Path(tmp) / "demo.json"
                cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "ros2", "demo", "--policy", spec, "--scenario", scen,
                       "--episodes", str(args.episodes), "--rate", str(args.rate), "--json", str(out)]
                res = subprocess.run(cmd + ["--sim", args.sim], capture_output=True, text=True, timeout=600)
                if res.returncode != 0:
                    print(res.stdout[-2000:], res.stderr[-2000:], file=sys.stderr)
                    return 1
                d = json.loads(out.read_text())
                env = None
                if robot:
                    from flexdisassembly.envs.simulators import make_mujoco_env as env
                ref, _ = evaluate_policy(load_policy(spec), scen, args.episodes, make_env=env)
                d["label"], d["evaluate_success"] = label, ref["success_rate"]
                raw.append(d)
                print(f"{label} {scen}: demo {d['metrics']['success_rate']:.2f}, evaluate {ref['success_rate']:.2f}, "
                      f"{d['loop']['measured_rate_hz']:.1f} Hz", file=sys.stderr, flush=True)
    lines = [HEADINGS[args.sim], "", "Rebuild: `python studies/ros2_demo.py " + " ".join(f"--policy {p}" for p in args.policy)
             + f" --episodes {args.episodes} --rate {args.rate:g}" + (" --sim mujoco" if robot else "")
             + " --out docs/deployment.md`" + " (agent runs: section 'Agents in these measurements').", "",
             f"Cell: {'the MuJoCo iiwa 14' if robot else 'the analytic element'}; the controller's shield at its "
             f"default 600 N; {args.episodes} extractions per held-out element (seed 1,000,000 on: the elements "
             "`flexdis evaluate` meets); 'evaluate' is the same policy on the same elements without ROS.", "",
             "| policy | element | success over DDS | success in evaluate | mean force (N) | max force (N) | loop rate (Hz) | "
             "compute p50 / p99 (ms) | DDS round trip p50 / p99 (ms) |", "|---|---|---|---|---|---|---|---|---|"]
    for d in raw:
        m, lp = d["metrics"], d["loop"]
        lines.append(f"| {d['label']} | {d['scenario']} | {m['success_rate']:.2f} | {d['evaluate_success']:.2f} | "
                     f"{m['mean_force']:.1f} | {m['max_force']:.1f} | {lp['measured_rate_hz']:.1f} | "
                     f"{lp['compute_ms']['p50']:.2f} / {lp['compute_ms']['p99']:.2f} | "
                     f"{lp['round_trip_ms']['p50']:.2f} / {lp['round_trip_ms']['p99']:.2f} |")
    for label in policies.values():
        mine = [d for d in raw if d["label"] == label]
        lines.append(f"| **{label}, all** | {len(mine) * args.episodes} extractions | "
                     f"**{np.mean([d['metrics']['success_rate'] for d in mine]):.2f}** | "
                     f"{np.mean([d['evaluate_success'] for d in mine]):.2f} | | "
                     f"{max(d['metrics']['max_force'] for d in mine):.1f} | "
                     f"{np.median([d['loop']['measured_rate_hz'] for d in mine]):.1f} | | |")
    section = "\n".join(lines) + "\n"
    print(section)
    if args.json:
        atomic_write_json(args.json, raw)
    if args.out:
        write_markdown_section(args.out, HEADINGS[args.sim], section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
