"""SB3 runs without pickle: the actor and the normaliser as plain arrays.

Evaluating a run folder must never execute code from it. SB3's ``model.zip`` holds
cloudpickle data and ``VecNormalize.save`` is a pickle, so a run folder from a stranger
could run anything when loaded. This module writes, at the end of every SB3 run:

* ``policy.npz``: the deterministic actor in the one policy-file format
  (:mod:`flexdisassembly.agents.policy_file`): ``actor/<i>/w`` (``x @ w``),
  ``actor/<i>/b``, ``activation``, ``squash`` (``tanh`` for SAC's mean and DDPG's actor,
  ``clip`` for PPO's mean, as ``model.predict(deterministic=True)``), ``obs_mean``,
  ``obs_var`` and ``features`` (JSON of the agent config's features spec, ``""`` for the
  paper observation);
* ``vecnormalize.npz``: the VecNormalize statistics (mean, var, count, epsilon,
  clip_obs, norm_obs), from which training resumes and a live VecNormalize is rebuilt.

Both are read with ``np.load(allow_pickle=False)``: numbers and strings only, and
:class:`~flexdisassembly.agents.policy_file.NumpyPolicy` plays the actor with numpy alone
(no torch, no JAX), its input rounded as SB3 rounds it (``sb3_rounding``).
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents.policy_file import CLIP_OBS, NORM_EPS, NumpyPolicy, PolicyFileError, load_npz_policy, read_npz
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import NORMALIZER_FILE as NORMALIZER_NPZ
from flexdisassembly.agents.run_folder import POLICY_FILE
from flexdisassembly.io import atomic_write_bytes

SQUASH = {"sac": "tanh", "ddpg": "tanh", "ppo": "clip"}


# -- normaliser -------------------------------------------------------------------------
def save_normalizer(vec_normalize: Any, path: str | Path) -> Path:
    """``VecNormalize`` statistics as npz (no pickle)."""
    rms = vec_normalize.obs_rms
    buf = io.BytesIO()
    np.savez(
        buf,
        mean=np.asarray(rms.mean, np.float64),
        var=np.asarray(rms.var, np.float64),
        count=np.asarray(float(rms.count)),
        epsilon=np.asarray(float(vec_normalize.epsilon)),
        clip_obs=np.asarray(float(vec_normalize.clip_obs)),
        norm_obs=np.asarray(bool(vec_normalize.norm_obs)),
    )
    return atomic_write_bytes(path, buf.getvalue())


def load_normalizer(path: str | Path, venv: Any, training: bool = True) -> Any:
    """A ``VecNormalize`` around ``venv`` with the saved statistics (resume, live policies)."""
    from stable_baselines3.common.vec_env import VecNormalize

    a = read_npz(path, ("mean", "var", "count", "epsilon", "clip_obs", "norm_obs"))
    vn = VecNormalize(venv, training=training, norm_obs=bool(a["norm_obs"]), norm_reward=False,
                      clip_obs=float(a["clip_obs"]), epsilon=float(a["epsilon"]))
    if vn.obs_rms.mean.shape != a["mean"].shape:
        raise PolicyFileError(f"{NORMALIZER_NPZ}: statistics of shape {a['mean'].shape} do not fit observations "
                              f"of shape {vn.obs_rms.mean.shape}")
    vn.obs_rms.mean = a["mean"].copy()
    vn.obs_rms.var = a["var"].copy()
    vn.obs_rms.count = float(a["count"])
    return vn


# -- actor -------------------------------------------------------------------------------
def _linear_layers(modules: Any) -> tuple[list[dict[str, np.ndarray]], str]:
    """The Linear layers of a torch Sequential (``x @ w + b`` convention) and its activation."""
    from torch import nn

    layers, acts = [], set()
    for m in modules:
        if isinstance(m, nn.Linear):
            layers.append({"w": m.weight.detach().cpu().numpy().T.astype(np.float64),
                           "b": m.bias.detach().cpu().numpy().astype(np.float64)})
        elif isinstance(m, nn.ReLU):
            acts.add("relu")
        elif isinstance(m, nn.Tanh):
            acts.add("tanh")
        elif not isinstance(m, (nn.Identity, nn.Flatten)):
            raise PolicyFileError(f"policy: layer {type(m).__name__} cannot be exported; allowed: Linear, ReLU, Tanh")
    if len(acts) > 1:
        raise PolicyFileError(f"policy: mixed activations {sorted(acts)} cannot be exported")
    return layers, (acts.pop() if acts else "relu")


def actor_arrays(model: Any, algo: str) -> tuple[dict[str, np.ndarray], str]:
    """The deterministic actor of an SB3 model as ``actor/<i>/{w,b}`` arrays + activation."""
    from torch import nn

    policy = model.policy
    if algo == "sac":
        hidden, act = _linear_layers(policy.actor.latent_pi)
        layers = hidden + _linear_layers([policy.actor.mu])[0]
    elif algo == "ddpg":
        mods = list(policy.actor.mu)
        if not isinstance(mods[-1], nn.Tanh):
            raise PolicyFileError("policy: DDPG actor does not end with Tanh")
        layers, act = _linear_layers(mods[:-1])
    elif algo == "ppo":
        hidden, act = _linear_layers(policy.mlp_extractor.policy_net)
        layers = hidden + _linear_layers([policy.action_net])[0]
    else:
        raise PolicyFileError(f"algo: {algo!r} cannot be exported; allowed: {', '.join(SQUASH)}")
    out = {}
    for i, layer in enumerate(layers):
        out[f"actor/{i}/w"], out[f"actor/{i}/b"] = layer["w"], layer["b"]
    return out, act


def _check_action_space(model: Any) -> None:
    space = model.action_space
    if not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
        raise PolicyFileError("policy: only a [-1, 1] action box can be exported (SB3 rescales others)")


def policy_bytes(model: Any, algo: str, vec_normalize: Any, features: Any = None) -> bytes:
    """``policy.npz``'s content for a live model and its normaliser."""
    _check_action_space(model)
    arrays, activation = actor_arrays(model, algo)
    if vec_normalize.norm_obs and (float(vec_normalize.epsilon) != NORM_EPS or float(vec_normalize.clip_obs) != CLIP_OBS):
        raise PolicyFileError(f"policy: VecNormalize epsilon {vec_normalize.epsilon} / clip_obs {vec_normalize.clip_obs} "
                              f"differ from the numpy policy's {NORM_EPS} / {CLIP_OBS}")
    spec = features if features and dict(features).get("type", "paper") != "paper" else None
    buf = io.BytesIO()
    np.savez(
        buf,
        algo=np.asarray(algo),
        activation=np.asarray(activation),
        squash=np.asarray(SQUASH[algo]),
        normalize_observations=np.asarray(bool(vec_normalize.norm_obs)),
        obs_mean=np.asarray(vec_normalize.obs_rms.mean, np.float64),
        obs_var=np.asarray(vec_normalize.obs_rms.var, np.float64),
        features=np.asarray(json.dumps(spec, sort_keys=True) if spec else ""),
        **arrays,
    )
    return buf.getvalue()


def export_model(model: Any, algo: str, out_dir: str | Path, features: Any = None) -> Path:
    """Write ``policy.npz`` and ``vecnormalize.npz`` of a live model into ``out_dir``."""
    out_dir = Path(out_dir)
    vn = model.get_vec_normalize_env()
    save_normalizer(vn, out_dir / NORMALIZER_NPZ)
    return atomic_write_bytes(out_dir / POLICY_FILE, policy_bytes(model, algo, vn, features))


# -- loading (numpy only) ------------------------------------------------------------------
def load_sb3_policy(run_dir: str | Path) -> NumpyPolicy:
    """The evaluation policy of a finished SB3 run folder: ``policy.npz`` only (no pickle),
    played with SB3's float32 rounding so its actions match ``model.predict``."""
    run_dir = Path(run_dir)
    rc = RunConfig.load(run_dir)
    if not (run_dir / POLICY_FILE).is_file():
        raise PolicyFileError(
            f"policy: {str(run_dir / POLICY_FILE)!r} does not exist; a run trained before policy.npz existed can be "
            f"exported with flexdisassembly.agents.sb3_backend.export_sb3_policy (it unpickles model.zip: only for folders you wrote)"
        )
    return load_npz_policy(run_dir / POLICY_FILE, rc.task.horizon, sb3_rounding=True,
                           name=f"{rc.algo}:{run_dir.name}")
