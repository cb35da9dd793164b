"""The batched policy adapter of a JAX-trained run (numpy only: no JAX needed to evaluate).

``policy.npz`` holds the deterministic actor as an MLP (``actor/<i>/w``, ``actor/<i>/b``),
its hidden ``activation`` (relu or tanh), how its output becomes an action (``squash``:
``tanh`` for SAC's Gaussian mean and DDPG's actor, ``clip`` to [-1, 1] for PPO's mean,
as SB3's ``predict(deterministic=True)``), and the observation statistics
(``obs_mean``, ``obs_var``) normalised with as in training.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

POLICY_FILE = "policy.npz"
#: Observation normalisation as SB3's ``VecNormalize``: ``clip((obs - mean) / sqrt(var + eps), -10, 10)``.
#: Defined here, on the numpy side, so that loading a policy needs no JAX (common.py imports them).
CLIP_OBS = 10.0
NORM_EPS = 1e-8


class JaxPolicy:
    """``reset(n)`` / ``__call__(obs (n, 5), info) -> actions (n, 3)``, deterministic."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        self.algo = str(arrays["algo"])
        self.activation = str(arrays["activation"])
        self.squash = str(arrays["squash"])
        self.normalize = bool(arrays["normalize_observations"])
        layers: dict[int, dict[str, np.ndarray]] = {}
        for key, value in arrays.items():
            if key.startswith("actor/"):
                _, idx, name = key.split("/")
                layers.setdefault(int(idx), {})[name] = np.asarray(value, np.float64)
        self.layers = [layers[i] for i in sorted(layers)]
        self.obs_mean = np.asarray(arrays["obs_mean"], np.float64)
        self.obs_var = np.asarray(arrays["obs_var"], np.float64)

    def reset(self, n: int) -> None:
        del n

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.normalize:
            return obs
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + NORM_EPS), -CLIP_OBS, CLIP_OBS)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        x = self.normalize_obs(np.asarray(obs, np.float64))
        for layer in self.layers[:-1]:
            x = x @ layer["w"] + layer["b"]
            x = np.maximum(x, 0.0) if self.activation == "relu" else np.tanh(x)
        x = x @ self.layers[-1]["w"] + self.layers[-1]["b"]
        a = np.tanh(x) if self.squash == "tanh" else np.clip(x, -1.0, 1.0)
        return a.astype(np.float32)


def load_jax_policy(run_dir: str | Path) -> JaxPolicy:
    path = Path(run_dir) / POLICY_FILE
    if not path.is_file():
        raise FileNotFoundError(f"policy: {str(path)!r} does not exist (is the run finished?)")
    with np.load(path) as f:
        return JaxPolicy({k: f[k] for k in f.files})
