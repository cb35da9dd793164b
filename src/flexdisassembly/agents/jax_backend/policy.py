"""The batched policy adapter of a JAX-trained run (numpy only: no JAX needed to evaluate).

``policy.npz`` holds the deterministic actor as an MLP (``actor/<i>/w``, ``actor/<i>/b``),
its hidden ``activation`` (relu or tanh), how its output becomes an action (``squash``:
``tanh`` for SAC's Gaussian mean and DDPG's actor, ``clip`` to [-1, 1] for PPO's mean,
as SB3's ``predict(deterministic=True)``), and the observation statistics
(``obs_mean``, ``obs_var``) normalised with as in training. ``features`` (JSON, "" or
absent for the paper observation) names the agent-side features the actor was trained
on: they are computed here in numpy by :mod:`flexdisassembly.observation.features` (the
statistics are then the feature vector's) and the action is turned back to the world
frame by the feature object.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.observation.features import make_features
from flexdisassembly.agents.policy_file import POLICY_KEYS, PolicyFileError, read_npz, read_policy
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import POLICY_FILE

#: Observation normalisation as SB3's ``VecNormalize``: ``clip((obs - mean) / sqrt(var + eps), -10, 10)``.
#: Defined here, on the numpy side, so that loading a policy needs no JAX (common.py imports them).
CLIP_OBS = 10.0
NORM_EPS = 1e-8
__all__ = ["CLIP_OBS", "NORM_EPS", "POLICY_KEYS", "JaxPolicy", "PolicyFileError", "load_jax_policy", "read_npz", "read_policy"]
class JaxPolicy:
    """``reset(n)`` / ``__call__(obs (n, 5), info) -> actions (n, 3)``, deterministic."""

    def __init__(self, arrays: dict[str, np.ndarray], horizon: int = 50):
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
        text = str(arrays["features"]) if "features" in arrays else ""
        self.features_spec = json.loads(text) if text else None
        self._features = make_features(self.features_spec, horizon)
        self._fresh = True

    def reset(self, n: int) -> None:
        del n
        self._fresh = True

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.normalize:
            return obs
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + NORM_EPS), -CLIP_OBS, CLIP_OBS)

    def network_input(self, x: np.ndarray) -> np.ndarray:
        """The normalised network input (float64); SB3's policy rounds it as SB3 does."""
        return self.normalize_obs(np.asarray(x, np.float64))

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        x = np.asarray(obs, np.float64)
        if self._features is not None:
            x = self._features.reset(x) if self._fresh else self._features.push(x)
            self._fresh = False
        x = self.network_input(x)
        for layer in self.layers[:-1]:
            x = x @ layer["w"] + layer["b"]
            x = np.maximum(x, 0.0) if self.activation == "relu" else np.tanh(x)
        x = x @ self.layers[-1]["w"] + self.layers[-1]["b"]
        a = np.tanh(x) if self.squash == "tanh" else np.clip(x, -1.0, 1.0)
        if self._features is not None:
            return self._features.to_world(a)
        return a.astype(np.float32)


def load_jax_policy(run_dir: str | Path, horizon: int | None = None) -> JaxPolicy:
    """The policy of a JAX run folder; ``horizon`` (for a features clock) defaults to the run's task's.

    ``policy.npz`` is read by the one checked reader
    (:func:`flexdisassembly.agents.policy_file.read_policy`): anything wrong with it is
    one :class:`PolicyFileError` line naming the file."""
    path = Path(run_dir) / POLICY_FILE
    arrays = read_policy(path)
    if horizon is None:
        horizon = 50
        if (Path(run_dir) / "run.yaml").is_file():
            horizon = RunConfig.load(run_dir).task_config.horizon
    try:
        return JaxPolicy(arrays, horizon)
    except (KeyError, ValueError, TypeError) as exc:  # incl. a features spec that is not valid
        raise PolicyFileError(f"{path.name}: malformed actor or features ({exc})") from None
