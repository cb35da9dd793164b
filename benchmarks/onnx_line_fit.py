"""``pretrained:robust`` (line_fit features) exported to ONNX: parity, size, and step time.

    python benchmarks/onnx_line_fit.py [--episodes 16] [--latency-episodes 8] [--out robust.onnx]

Exports the shipped policy, then

* replays the numpy policy's own episodes (all admitted elements, clean and with a 2 N
  noise, and OO; seed 5) through the exported graph, and prints the largest action
  difference on any step;
* prints the graph's node count and file size;
* times one step for one observation (the control loop's call) of the numpy policy
  (``load_policy``) and of :class:`~flexdisassembly.deployment.onnx_policy.OnnxPolicy`
  (one intra-op thread), interleaved episode by episode in the same run, and prints p50/p99
  (ms) and the p50 ratio.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from flexdisassembly.deployment import export_onnx, load_policy
from flexdisassembly.deployment.onnx_policy import OnnxPolicy
from flexdisassembly.evaluation import rollout
from flexdisassembly.task import TaskConfig

CASES = (("k=10:1500,phi=-90:90", {}), ("k=10:1500,phi=-90:90", {"force_noise_std": 2.0}), ("OO", {}))


def _observations(policy, scenario: str, episodes: int, seed: int, task: dict) -> np.ndarray:
    ro = rollout(policy, scenario, episodes, seed=seed, config=TaskConfig(**task))
    obs = np.concatenate([ro.position, ro.sensed_force[..., None], ro.distance[..., None]], axis=-1)
    return obs.astype(np.float32)


def _actions(policy, obs: np.ndarray) -> np.ndarray:
    policy.reset(obs.shape[0])
    return np.stack([policy(obs[:, t], None) for t in range(obs.shape[1])], axis=1)


def main() -> None:
    import onnx

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--latency-episodes", type=int, default=8)
    parser.add_argument("--out", default=None, help="where to write the .onnx (default: a temporary folder)")
    args = parser.parse_args()
    out = Path(args.out or Path(tempfile.mkdtemp()) / "robust.onnx")
    export_onnx("pretrained:robust", out)
    print(f"{out.name}: {len(onnx.load(out).graph.node)} nodes, {out.stat().st_size} bytes")
    reference, graph = load_policy("pretrained:robust"), OnnxPolicy(out)
    worst = 0.0
    for scenario, task in CASES:
        obs = _observations(reference, scenario, args.episodes, 5, task)
        diff = float(np.abs(_actions(reference, obs) - _actions(graph, obs)).max())
        worst = max(worst, diff)
        print(f"{scenario} {task or 'clean'}: {obs.shape[0]} episodes x {obs.shape[1]} steps, max |action diff| {diff:.3g}")
    print(f"max |action diff| over all: {worst:.3g}")
    obs = _observations(reference, "k=10:1500,phi=-90:90", args.latency_episodes, 7, {})
    times: dict[str, list[float]] = {"numpy": [], "onnxruntime": []}
    for _ in range(3):
        for e in range(obs.shape[0]):
            for name, policy in (("numpy", reference), ("onnxruntime", graph)):
                policy.reset(1)
                for t in range(obs.shape[1]):
                    t0 = time.perf_counter()
                    policy(obs[e:e + 1, t], None)
                    times[name].append(time.perf_counter() - t0)
    p50 = {}
    for name, values in times.items():
        ms = np.asarray(values) * 1e3
        p50[name] = float(np.percentile(ms, 50))
        print(f"{name}: {len(ms)} steps, p50 {p50[name]:.3f} ms, p99 {np.percentile(ms, 99):.3f} ms")
    print(f"onnxruntime p50 / numpy p50: {p50['onnxruntime'] / p50['numpy']:.2f}")


if __name__ == "__main__":
    main()
