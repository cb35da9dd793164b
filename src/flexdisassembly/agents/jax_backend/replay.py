"""Replay buffer for the off-policy agents, laid out as Stable-Baselines3's.

``(positions, n_envs, ...)`` arrays; each vector step writes one position; a sample
draws ``batch_size`` positions and, independently, an env index for each, uniformly
over what was written. Raw (unnormalised) observations are stored; the agent
normalises a sample with the statistics current at sampling time, as SB3 does with a
``VecNormalize`` env. The capacity is ``min(buffer_size // n_envs, iterations)``
positions: a buffer larger than the whole run never wraps, so that is the same buffer
in less memory.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Replay(NamedTuple):
    obs: jax.Array  # (cap, n_envs, obs_dim)
    action: jax.Array  # (cap, n_envs, act_dim)
    reward: jax.Array  # (cap, n_envs)
    next_obs: jax.Array  # (cap, n_envs, obs_dim)
    terminated: jax.Array  # (cap, n_envs) float: 1 where the episode really ended (not a timeout)


class Batch(NamedTuple):
    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array


def capacity(buffer_size: int, n_envs: int, iterations: int) -> int:
    return max(1, min(max(buffer_size // n_envs, 1), iterations))


def replay_init(cap: int, n_envs: int, obs_dim: int, act_dim: int) -> Replay:
    f = jnp.float32
    return Replay(
        jnp.zeros((cap, n_envs, obs_dim), f),
        jnp.zeros((cap, n_envs, act_dim), f),
        jnp.zeros((cap, n_envs), f),
        jnp.zeros((cap, n_envs, obs_dim), f),
        jnp.zeros((cap, n_envs), f),
    )


def replay_add(buf: Replay, t: jax.Array, obs, action, reward, next_obs, terminated) -> Replay:
    """Write vector step ``t`` (position ``t % cap``)."""
    pos = t % buf.obs.shape[0]
    return Replay(
        buf.obs.at[pos].set(obs),
        buf.action.at[pos].set(action),
        buf.reward.at[pos].set(reward),
        buf.next_obs.at[pos].set(next_obs),
        buf.terminated.at[pos].set(terminated.astype(jnp.float32)),
    )


def replay_sample(buf: Replay, key: jax.Array, t: jax.Array, batch_size: int) -> Batch:
    """Uniform sample once vector steps ``0..t`` have been written."""
    cap, n_envs = buf.obs.shape[0], buf.obs.shape[1]
    upper = jnp.minimum(t + 1, cap)
    k1, k2 = jax.random.split(key)
    rows = jax.random.randint(k1, (batch_size,), 0, upper)
    envs = jax.random.randint(k2, (batch_size,), 0, n_envs)
    return Batch(
        buf.obs[rows, envs],
        buf.action[rows, envs],
        buf.reward[rows, envs],
        buf.next_obs[rows, envs],
        buf.terminated[rows, envs],
    )
