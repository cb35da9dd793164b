"""Environment throughput: the single env against the native vector env.

    python benchmarks/env_throughput.py [--seconds 3] [--json FILE]

Each configuration runs in its own subprocess (so its peak RSS is its own), one after
another, with random actions in [-1, 1] on the O scenario. Prints steps/s, the ratio of
each vector env's env-steps/s to the single env's measured in the same run, and peak
memory. The single env is timed both raw (``FlexibleExtractionEnv``) and through
``gymnasium.make`` (its wrappers cost a few microseconds a step).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

SIZES = (1, 64, 1024, 65536)


def bench_one(kind: str, n: int, seconds: float) -> dict:
    import gymnasium as gym
    import numpy as np

    import flexdisassembly
    from flexdisassembly.envs import FlexibleExtractionEnv, FlexibleExtractionVectorEnv

    rng = np.random.default_rng(0)
    if kind == "vector":
        env = FlexibleExtractionVectorEnv(n, "OO")
        env.reset(seed=0)
        actions = rng.uniform(-1, 1, (64, n, 3)).astype(np.float32)
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for i in range(8):
                env.step(actions[i % 64])
            steps += 8
        dt = time.perf_counter() - t0
        rate = steps * n / dt
    else:
        env = FlexibleExtractionEnv("OO") if kind == "single" else gym.make(flexdisassembly.ENV_ID, scenario="OO")
        env.reset(seed=0)
        actions = list(rng.uniform(-1, 1, (1000, 3)).astype(np.float32))
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for a in actions[:500]:
                _, _, term, trunc, _ = env.step(a)
                if term or trunc:
                    env.reset()
            steps += 500
        dt = time.perf_counter() - t0
        rate = steps / dt
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"kind": kind, "num_envs": n, "env_steps_per_s": rate, "peak_rss_mib": peak_mib}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--one", nargs=2, metavar=("KIND", "N"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(bench_one(args.one[0], int(args.one[1]), args.seconds)))
        return
    configs = [("single", 1), ("make", 1)] + [("vector", n) for n in SIZES]
    results = []
    for kind, n in configs:
        out = subprocess.run([sys.executable, __file__, "--seconds", str(args.seconds), "--one", kind, str(n)],
                             capture_output=True, text=True, check=True)
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    single = results[0]["env_steps_per_s"]
    print(f"{'configuration':<28}{'env-steps/s':>16}{'x single':>10}{'peak RSS (MiB)':>16}")
    for r in results:
        label = {"single": "single env (raw)", "make": "single env (gym.make)"}.get(r["kind"], f"vector env, {r['num_envs']:,} envs")
        r["ratio_to_single"] = r["env_steps_per_s"] / single
        print(f"{label:<28}{r['env_steps_per_s']:>16,.0f}{r['ratio_to_single']:>10.1f}{r['peak_rss_mib']:>16.0f}")
    if args.json:
        from flexdisassembly.io import atomic_write_json

        atomic_write_json(args.json, results)


if __name__ == "__main__":
    main()
