"""Hand-made policy files for the deployment tests: a random MLP as ``policy.npz`` and a
finished JAX-format run folder around it (no training, no JAX)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def random_policy_arrays(seed: int = 0, in_dim: int = 5, hidden=(16, 16), algo: str = "ppo",
                         features: dict | None = None, normalize: bool = True) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    sizes = (in_dim, *hidden, 3)
    arrays: dict[str, np.ndarray] = {
        "algo": np.asarray(algo),
        "activation": np.asarray("tanh" if algo == "ppo" else "relu"),
        "squash": np.asarray("clip" if algo == "ppo" else "tanh"),
        "normalize_observations": np.asarray(normalize),
        "obs_mean": rng.normal(0, 0.1, in_dim),
        "obs_var": rng.uniform(0.01, 2.0, in_dim),
    }
    if in_dim == 5:  # realistic statistics of [ex, ey, ez, F, d]
        arrays["obs_mean"] = np.array([0.15, 0.02, 0.0, 60.0, 0.18])
        arrays["obs_var"] = np.array([0.01, 0.01, 0.001, 900.0, 0.01])
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        arrays[f"actor/{i}/w"] = rng.normal(0, 1.0 / np.sqrt(a), (a, b)).astype(np.float32)
        arrays[f"actor/{i}/b"] = rng.normal(0, 0.1, b).astype(np.float32)
    if features is not None:
        arrays["features"] = np.asarray(json.dumps(features))
    return arrays


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    np.savez(path, **arrays)
    return path


def fake_jax_run(run_dir: Path, arrays: dict[str, np.ndarray]) -> Path:
    """A finished JAX run folder (run.yaml, policy.npz, result.json) holding ``arrays``."""
    from flexdisassembly.agents.run_config import RunConfig

    run_dir.mkdir(parents=True, exist_ok=True)
    RunConfig(algo=str(arrays["algo"]), scenario="S", steps=1, seed=0, backend="jax").save(run_dir)
    write_npz(run_dir / "policy.npz", arrays)
    (run_dir / "result.json").write_text(json.dumps({"steps": 1}))
    return run_dir


def recorded_observations(policy, scenario: str = "O", episodes: int = 16, seed: int = 3) -> np.ndarray:
    """Observations ``(episodes, T+1, 5)`` of ``policy``'s own rollouts (float32)."""
    from flexdisassembly.evaluation import rollout

    ro = rollout(policy, scenario, episodes, seed=seed)
    obs = np.concatenate([ro.position, ro.sensed_force[..., None], ro.distance[..., None]], axis=-1)
    return obs.astype(np.float32)
