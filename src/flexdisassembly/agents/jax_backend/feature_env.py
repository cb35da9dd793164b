"""Agent-side observation features inside the jitted rollout.

:class:`FeatureEnv` wraps :class:`~flexdisassembly.envs.jax_env.JaxExtractionEnv` so an
agent sees the features of :mod:`flexdisassembly.observation.features` instead of the raw
observation: the feature buffers (``pos``, ``force``, ``psi``, ``t``) travel in the env
state, are pushed after every step and restarted where an episode ends, and the
policy's action is turned back to the world frame before the env steps. The feature
formulas are the numpy classes' own pure methods, called with ``jax.numpy``, so the
SB3 path and this one compute the same features (tests/test_jax_features.py).

Optional training-time sensor noise ``force_noise_rel``: the force reading the agent
sees is :func:`flexdisassembly.observation.relative_noise.sensed_force`, ``F (1 + force_noise_rel
* N(0, 1))`` (the env's ``force_noise_std`` is absolute, in N; a relative noise is what
a force sensor's spec sheet gives). The
reward and the true force are untouched. A range ``[lo, hi]`` draws the level once per
episode, uniformly in it, so one policy learns both a clean and a noisy sensor (a policy
trained on one level sees, on a cleaner sensor, inputs outside its training range:
docs/generalisation.md).

Optional training-time reward shaping ``force_shaping`` (c): the agent is trained on the
adaptive reward plus ``-c (F - k d) / (k d_s)`` (clipped to ``[-3c, 0]``), the step's
share of the excess that the force/ideal metric sums; evaluation (the yardstick) keeps
the adaptive reward alone.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from flexdisassembly.agents.agent_config import AgentConfig
from flexdisassembly.envs.jax_env import EnvParams, EnvState, JaxExtractionEnv
from flexdisassembly.observation.features import LocalFrameHistory, check_task_geometry, make_features
from flexdisassembly.observation.relative_noise import noise_range, sensed_force


class FeatureState(NamedTuple):
    pos: jax.Array  # (H, 3) newest first
    force: jax.Array  # (H,)
    psi: jax.Array  # () heading of the local frame (rad)
    t: jax.Array  # () steps since the episode start
    sigma: jax.Array  # () this episode's relative force noise level


class FeatureEnvState(NamedTuple):
    env: EnvState
    feat: FeatureState


class FeatureEnv:
    """The JAX env seen through ``features`` (same ``reset`` / ``step_autoreset`` interface)."""

    action_dim = 3

    def __init__(self, env: JaxExtractionEnv, features: LocalFrameHistory, force_noise_rel: Any = 0.0,
                 force_shaping: float = 0.0):
        # both checked by the key table when they come from an AgentConfig (wrap_env)
        self.noise_lo, self.noise_hi = noise_range(force_noise_rel)
        self.force_shaping = float(force_shaping)
        self.env = env
        self.features = features
        self.obs_dim = features.dim
        check_task_geometry(features, env.config)  # features whose action uses the task's geometry

    def _level(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """An episode's noise level, uniform in ``[noise_lo, noise_hi]``, and the key left for
        the rest (a fixed level takes no key: the random streams stay those of a run without a range)."""
        if self.noise_lo == self.noise_hi:
            return jnp.asarray(self.noise_lo, jnp.float32), key
        key, k_level = jax.random.split(key)
        return self.noise_lo + (self.noise_hi - self.noise_lo) * jax.random.uniform(k_level, (), jnp.float32), key

    def _sensed(self, key: jax.Array, obs: jax.Array, sigma: jax.Array) -> jax.Array:
        if self.noise_hi == 0:
            return obs
        return obs.at[3].set(sensed_force(obs[3], sigma, jax.random.normal(key, (), jnp.float32), jnp))

    def _start(self, obs: jax.Array, sigma: Any = 0.0) -> FeatureState:
        return FeatureState(*self.features.initial(obs, jnp), jnp.asarray(sigma, jnp.float32))

    def _push(self, fs: FeatureState, obs: jax.Array) -> FeatureState:
        return FeatureState(*self.features.pushed(fs.pos, fs.force, fs.psi, fs.t, obs, jnp), fs.sigma)

    def observe(self, fs: FeatureState) -> jax.Array:
        return self.features.compute(fs.pos, fs.force, fs.psi, fs.t, jnp)

    @property
    def params(self) -> EnvParams:
        return self.env.params

    def reset(self, key: jax.Array, params: EnvParams | None = None) -> tuple[jax.Array, FeatureEnvState]:
        sigma, key = self._level(key)
        k_env, k_noise = jax.random.split(key)
        obs, es = self.env.reset(k_env, params)
        fs = self._start(self._sensed(k_noise, obs, sigma), sigma)
        return self.observe(fs), FeatureEnvState(es, fs)

    def step_autoreset(self, key: jax.Array, state: FeatureEnvState, action: jax.Array, params: EnvParams | None = None):
        """As :meth:`JaxExtractionEnv.step_autoreset`, with observations replaced by features."""
        sigma, key = self._level(key)
        k_env, k_last, k_new = jax.random.split(key, 3)
        fs0 = state.feat
        world = self.features.world(fs0.psi, jnp.asarray(action, jnp.float32), jnp, fs0.pos, fs0.t, fs0.force)
        obs, es, reward, terminated, truncated, info, last_obs = self.env.step_autoreset(k_env, state.env, world, params)
        if self.force_shaping:
            k, d_s = state.env.k, self.env.config.extraction_distance
            excess = (info.force - k * info.distance) / (k * d_s)
            reward = reward - self.force_shaping * jnp.clip(excess, 0.0, 3.0)
        last = self._push(state.feat, self._sensed(k_last, last_obs, state.feat.sigma))
        fresh = self._start(self._sensed(k_new, obs, sigma), sigma)
        fs = jax.tree_util.tree_map(lambda a, b: jnp.where(info.done, a, b), fresh, last)
        return self.observe(fs), FeatureEnvState(es, fs), reward, terminated, truncated, info, self.observe(last)


def wrap_env(env: JaxExtractionEnv, config: AgentConfig) -> Any:
    """``env`` seen through ``config.features`` (itself for the paper observation), with the
    config's training-time force noise and shaping (the config refused them without features)."""
    features = make_features(config.features, env.config.horizon)
    return env if features is None else FeatureEnv(env, features, config.force_noise_rel, config.force_shaping)
