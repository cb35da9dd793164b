"""Inference latency of one policy step on one core: onnxruntime against the numpy runtime.

    python benchmarks/policy_latency.py [--calls 5000] [--json benchmarks/results/policy_latency.json]

For each policy (a PPO actor of the shipped size with the paper's observation, one with
the local_delta features, and one of the shipped ``universal`` policy's design, the
local_residual features with their direction estimate; random weights: latency does not
depend on the values),
times ``act(obs)`` for ONE observation, the call a robot's control loop makes, through

* ``numpy``: :class:`flexdisassembly.agents.policy_file.NumpyPolicy` (the project's
  numpy policy, float64);
* ``onnxruntime``: :class:`flexdisassembly.deployment.onnx_policy.OnnxPolicy` on the
  exported graph (one intra-op thread), which holds the whole policy, features and state;
* ``onnxruntime graph only``: ``session.run`` alone on prepared inputs (observation and state).

The process is pinned to one core (``sched_setaffinity``). Prints p50/p99/max in
microseconds; the ratio column is numpy's p50 over onnxruntime's, measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def timings(fn, calls: int) -> np.ndarray:
    for _ in range(200):
        fn()
    out = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter_ns()
        fn()
        out[i] = time.perf_counter_ns() - t0
    return out / 1e3  # us


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--json", default=None)
    ap.add_argument("--out", default=None, help="Markdown file whose latency section to rewrite")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    from policy_files import random_policy_arrays, write_npz

    from flexdisassembly.observation.features import make_features
    from flexdisassembly.deployment import load_policy
    from flexdisassembly.deployment.onnx_export import export_onnx

    cases = {
        "ppo [64, 64], paper observation": dict(in_dim=5, hidden=(64, 64), features=None),
        "ppo [128, 128], local_delta (history 4)": dict(
            in_dim=make_features({"type": "local_delta", "history": 4, "clock": False}).dim, hidden=(128, 128),
            features={"type": "local_delta", "history": 4, "clock": False}),
        "ppo [128, 128], local_residual (history 8)": dict(
            in_dim=make_features({"type": "local_residual", "history": 8}).dim, hidden=(128, 128),
            features={"type": "local_residual", "history": 8, "residual_scale": 0.1}),
    }
    obs = np.array([0.12, 0.05, 0.0, 80.0, 0.13], np.float32)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in cases.items():
            npz = write_npz(Path(tmp) / "policy.npz", random_policy_arrays(seed=0, **kw))
            onnx_file = Path(tmp) / "policy.onnx"
            export_onnx(npz, onnx_file)
            row = {"policy": name}
            for runtime, path in (("numpy", npz), ("onnxruntime", onnx_file)):
                p = load_policy(path)
                p.reset(1)
                row[runtime] = timings(lambda: p.act(obs), args.calls)
            graph = load_policy(onnx_file).batched
            graph.reset(1)
            feeds = {"obs": obs[None], **graph.state}
            row["onnxruntime graph only"] = timings(lambda: graph.session.run(None, feeds), args.calls)
            rows.append(row)
    result = {"calls": args.calls, "cpu": os.uname().machine, "results": []}
    print(f"one act(obs) call, one core, {args.calls} calls (microseconds)")
    print(f"{'policy':42s} {'runtime':24s} {'p50':>8s} {'p99':>8s} {'max':>9s}")
    for row in rows:
        entry = {"policy": row["policy"]}
        for runtime in ("numpy", "onnxruntime", "onnxruntime graph only"):
            t = row[runtime]
            stats = {"p50_us": float(np.percentile(t, 50)), "p99_us": float(np.percentile(t, 99)), "max_us": float(t.max())}
            entry[runtime] = stats
            print(f"{row['policy']:42s} {runtime:24s} {stats['p50_us']:8.1f} {stats['p99_us']:8.1f} {stats['max_us']:9.1f}")
        entry["numpy_over_onnxruntime_p50"] = entry["numpy"]["p50_us"] / entry["onnxruntime"]["p50_us"]
        print(f"{'':42s} {'numpy p50 / onnxruntime p50':24s} {entry['numpy_over_onnxruntime_p50']:8.2f}")
        result["results"].append(entry)
    if args.json:
        from flexdisassembly.io import atomic_write_json

        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.out:
        from flexdisassembly.io import write_markdown_section

        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        lines = ["## Measured: inference latency", "",
                 f"Rebuild: `python benchmarks/policy_latency.py --calls {args.calls} --out docs/deployment.md`. One "
                 f"`act(obs)` call for one observation, the process pinned to one core, {args.calls} calls after 200 warm-up "
                 f"calls, microseconds (1-minute load average {load:.1f} on a 2-core machine during the run: p99 and max "
                 "include other processes' time slices).", "",
                 "| policy | runtime | p50 (us) | p99 (us) | max (us) |", "|---|---|---|---|---|"]
        for entry in result["results"]:
            for runtime in ("numpy", "onnxruntime", "onnxruntime graph only"):
                st = entry[runtime]
                lines.append(f"| {entry['policy']} | {runtime} | {st['p50_us']:.1f} | {st['p99_us']:.1f} | {st['max_us']:.0f} |")
            lines.append(f"| {entry['policy']} | numpy p50 / onnxruntime p50 | {entry['numpy_over_onnxruntime_p50']:.2f} | | |")
        write_markdown_section(args.out, lines[0], "\n".join(lines) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
