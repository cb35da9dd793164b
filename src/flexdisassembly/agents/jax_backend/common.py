"""Pieces shared by the JAX agents: networks, observation normalisation, episode stats.

Everything is written for ONE seed and batched over seeds with ``jax.vmap`` by the
trainer. Conventions follow Stable-Baselines3 so that both backends train the same
configuration (docs/agents.md, "JAX backend"):

* networks: ``net_arch`` hidden layers; ReLU + PyTorch's default ``nn.Linear`` init for
  SAC/DDPG, tanh + orthogonal init (gains sqrt 2, 0.01 policy head, 1 value head) for
  PPO, as SB3's policies;
* running observation normalisation as SB3's ``VecNormalize(norm_reward=False)``:
  statistics start at mean 0, var 1, count 1e-4, are updated with every batch of
  observations the envs return (resets included), and observations are normalised as
  ``clip((obs - mean) / sqrt(var + 1e-8), -10, 10)``.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from flexdisassembly.agents.policy_file import CLIP_OBS, NORM_EPS  # defined on the numpy side

RMS_EPS = 1e-4


# -- networks ------------------------------------------------------------------------
def torch_linear_init(key: jax.Array, fan_in: int, fan_out: int) -> dict[str, jax.Array]:
    """PyTorch's ``nn.Linear`` default: weight and bias ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in))."""
    bound = 1.0 / math.sqrt(fan_in)
    kw, kb = jax.random.split(key)
    return {
        "w": jax.random.uniform(kw, (fan_in, fan_out), jnp.float32, -bound, bound),
        "b": jax.random.uniform(kb, (fan_out,), jnp.float32, -bound, bound),
    }


def orthogonal_linear_init(key: jax.Array, fan_in: int, fan_out: int, gain: float) -> dict[str, jax.Array]:
    """SB3's ``ortho_init``: orthogonal weight with ``gain``, zero bias."""
    w = jax.nn.initializers.orthogonal(scale=gain)(key, (fan_in, fan_out), jnp.float32)
    return {"w": w, "b": jnp.zeros((fan_out,), jnp.float32)}


def mlp_init(key: jax.Array, sizes: list[int], init: str = "torch", hidden_gain: float = math.sqrt(2),
             out_gain: float = 1.0) -> list[dict[str, jax.Array]]:
    """Layers ``sizes[0] -> ... -> sizes[-1]``; ``init`` is ``torch`` or ``orthogonal``."""
    keys = jax.random.split(key, len(sizes) - 1)
    layers = []
    for i, (k, fi, fo) in enumerate(zip(keys, sizes[:-1], sizes[1:])):
        last = i == len(sizes) - 2
        if init == "torch":
            layers.append(torch_linear_init(k, fi, fo))
        else:
            layers.append(orthogonal_linear_init(k, fi, fo, out_gain if last else hidden_gain))
    return layers


def mlp_apply(layers: list[dict[str, Any]], x: Any, activation: str = "relu", xp: Any = jnp) -> Any:
    """Hidden layers with ``activation``, linear last layer. ``xp``: jnp or numpy."""
    act = (lambda v: xp.maximum(v, 0.0)) if activation == "relu" else xp.tanh
    for layer in layers[:-1]:
        x = act(x @ layer["w"] + layer["b"])
    last = layers[-1]
    return x @ last["w"] + last["b"]


# -- observation normalisation (VecNormalize) ----------------------------------------------
class RunningMeanStd(NamedTuple):
    mean: jax.Array
    var: jax.Array
    count: jax.Array


def rms_init(dim: int) -> RunningMeanStd:
    return RunningMeanStd(jnp.zeros(dim, jnp.float32), jnp.ones(dim, jnp.float32), jnp.asarray(RMS_EPS, jnp.float32))


def rms_update(rms: RunningMeanStd, batch: jax.Array) -> RunningMeanStd:
    """SB3's ``RunningMeanStd.update`` (parallel mean/variance merge) with a batch ``(n, dim)``."""
    b_mean = batch.mean(axis=0)
    b_var = batch.var(axis=0)
    b_count = jnp.asarray(batch.shape[0], jnp.float32)
    delta = b_mean - rms.mean
    tot = rms.count + b_count
    mean = rms.mean + delta * b_count / tot
    m2 = rms.var * rms.count + b_var * b_count + delta * delta * rms.count * b_count / tot
    return RunningMeanStd(mean, m2 / tot, tot)


def normalize(rms: RunningMeanStd, obs: Any, enabled: bool, xp: Any = jnp) -> Any:
    if not enabled:
        return obs
    return xp.clip((obs - rms.mean) / xp.sqrt(rms.var + NORM_EPS), -CLIP_OBS, CLIP_OBS)


# -- training-episode statistics (curve.csv) -------------------------------------------------
class EpisodeStats(NamedTuple):
    """Running per-env episode sums and per-logging-interval totals of finished episodes."""

    ep_reward: jax.Array  # (n_envs,) reward so far in the current episode
    ep_length: jax.Array  # (n_envs,) steps so far
    episodes: jax.Array  # () finished in this interval
    mean_reward_sum: jax.Array  # () sum over finished episodes of their mean per-step reward
    return_sum: jax.Array  # () sum over finished episodes of their return
    success_sum: jax.Array  # () finished episodes that succeeded


def stats_init(n_envs: int) -> EpisodeStats:
    z = jnp.zeros((), jnp.float32)
    return EpisodeStats(jnp.zeros(n_envs, jnp.float32), jnp.zeros(n_envs, jnp.float32), z, z, z, z)


def stats_update(s: EpisodeStats, reward: jax.Array, done: jax.Array, success: jax.Array) -> EpisodeStats:
    ep_reward = s.ep_reward + reward
    ep_length = s.ep_length + 1.0
    d = done.astype(jnp.float32)
    return EpisodeStats(
        ep_reward * (1.0 - d),
        ep_length * (1.0 - d),
        s.episodes + d.sum(),
        s.mean_reward_sum + (d * ep_reward / ep_length).sum(),
        s.return_sum + (d * ep_reward).sum(),
        s.success_sum + (d * success.astype(jnp.float32)).sum(),
    )


def stats_clear(s: EpisodeStats) -> EpisodeStats:
    z = jnp.zeros((), jnp.float32)
    return s._replace(episodes=z, mean_reward_sum=z, return_sum=z, success_sum=z)


# -- training losses (TensorBoard's train/*) -------------------------------------------------
#: The count key of a metrics dict: how many values each sum holds.
METRICS_COUNT = "n"


def metrics_init(names: tuple[str, ...]) -> dict[str, jax.Array]:
    """Running sums of the named losses over one logging interval, and their count: carried
    in the training state, so the compiled chunk accumulates them at no extra transfer."""
    return {k: jnp.zeros((), jnp.float32) for k in (*names, METRICS_COUNT)}


def metrics_add(m: dict[str, jax.Array], values: dict[str, jax.Array], count: Any = 1.0) -> dict[str, jax.Array]:
    """``m`` plus ``values`` (sums over ``count`` updates); a name absent from ``values`` is kept."""
    out = {k: v + values[k] if k in values else v for k, v in m.items()}
    out[METRICS_COUNT] = m[METRICS_COUNT] + count
    return out


def metrics_clear(m: dict[str, jax.Array]) -> dict[str, jax.Array]:
    return {k: jnp.zeros_like(v) for k, v in m.items()}


# -- parameters to numpy (policy.npz) ------------------------------------------------------
def flatten_params(tree: Any, prefix: str) -> dict[str, np.ndarray]:
    """``{"actor/0/w": leaf, ...}`` for a list-of-layers (or dict) parameter tree."""
    out: dict[str, np.ndarray] = {}
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    for path, leaf in leaves:
        key = "/".join(str(getattr(p, "key", getattr(p, "idx", p))) for p in path)
        out[f"{prefix}/{key}"] = leaf
    return out


def unflatten_layers(arrays: dict[str, np.ndarray], prefix: str) -> list[dict[str, np.ndarray]]:
    """Inverse of :func:`flatten_params` for a list of ``{"w", "b"}`` layers."""
    layers: dict[int, dict[str, np.ndarray]] = {}
    for key, value in arrays.items():
        if key.startswith(prefix + "/"):
            idx, name = key[len(prefix) + 1 :].split("/")
            layers.setdefault(int(idx), {})[name] = value
    return [layers[i] for i in sorted(layers)]
