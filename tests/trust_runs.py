"""Finished run folders made by hand for the trust and loader tests (no training)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from flexdisassembly.agents import RunConfig


def fake_run(folder: Path, *, seed: int = 0, weights: str = "zero", hyperparameters: dict | None = None) -> Path:
    """A finished JAX-format PPO run folder with a hand-made policy.npz."""
    rc = RunConfig(algo="ppo", scenario="OO", steps=64, seed=seed, backend="jax", hyperparameters=hyperparameters or {})
    folder.mkdir(parents=True, exist_ok=True)
    rc.save(folder)
    rng = np.random.default_rng(seed)
    big = weights != "zero"
    np.savez(folder / "policy.npz", algo=np.asarray("ppo"), activation=np.asarray("tanh"), squash=np.asarray("clip"),
             normalize_observations=np.asarray(False), obs_mean=np.zeros(5), obs_var=np.ones(5), features=np.asarray(""),
             **{"actor/0/w": rng.normal(size=(5, 4)) * big, "actor/0/b": np.zeros(4),
                "actor/1/w": rng.normal(size=(4, 3)) * big, "actor/1/b": np.zeros(3) + (0.5 if big else 0.0)})
    (folder / "result.json").write_text(json.dumps({"steps": 64}))
    return folder
