"""The off-policy training loop shared by SAC and DDPG (one seed; vmapped by the trainer).

One *iteration* is one vector step of ``n_envs`` envs, as in Stable-Baselines3 with
``train_freq=1``: act, step every env (same-step autoreset), store the transitions,
update the observation statistics, then ``gradient_steps`` updates once more than
``learning_starts`` env steps were taken. Until ``learning_starts`` env steps were
taken, actions are uniform in [-1, 1] (SB3's warm-up). Timeouts are not terminal: the
buffer's ``terminated`` excludes truncation, so targets bootstrap through the horizon
(SB3's ``handle_timeout_termination``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from flexdisassembly.agents.jax_backend.common import (
    EpisodeStats,
    RunningMeanStd,
    metrics_add,
    metrics_init,
    normalize,
    rms_init,
    rms_update,
    stats_init,
    stats_update,
)
from flexdisassembly.agents.agent_config import OffPolicyConfig
from flexdisassembly.agents.jax_backend.replay import Replay, capacity, replay_add, replay_init, replay_sample
from flexdisassembly.envs.jax_env import EnvState, JaxExtractionEnv


class OffPolicyState(NamedTuple):
    key: jax.Array
    env_state: EnvState  # batched over n_envs
    obs: jax.Array  # (n_envs, obs_dim) raw observations
    rms: RunningMeanStd
    replay: Replay
    stats: EpisodeStats
    learner: Any  # the algorithm's parameters, targets and optimiser states
    metrics: Any  # sums of the learner's ``METRICS`` over the logging interval (TensorBoard)
    hp: Any  # the numeric hyperparameters as data (:meth:`OffPolicyAgent.hp_data`): one program trains any of them


class OffPolicyAgent(ABC):
    """The off-policy loop of :class:`~.sac.SAC` and :class:`~.ddpg.DDPG` (implements
    :class:`~.interface.JaxAgent`); a subclass provides the learner: its parameters,
    targets and optimiser states (:meth:`learner_init`), exploration (:meth:`explore`),
    one gradient update (:meth:`update`) and the actor's arrays (:meth:`policy_arrays`)."""

    #: The losses :meth:`update` returns, SB3's ``train/*`` names without the prefix.
    METRICS: tuple[str, ...] = ()
    #: Hyperparameters that are data of the compiled program (:meth:`hp_data`): trials that
    #: differ only in them train in one program (``flexdis tune --backend jax``).
    DATA_KEYS: tuple[str, ...] = ("learning_rate", "gamma", "tau")

    def __init__(self, config: OffPolicyConfig, env: JaxExtractionEnv, steps: int):
        self.config = config
        self.env = env
        self.n_envs = config.n_envs
        self.gradient_steps = config.gradient_steps
        self.batch_size = config.batch_size
        self.gamma = config.gamma
        self.tau = config.tau
        self.lr = config.learning_rate
        self.net_arch = list(config.net_arch)
        self.normalize_obs = config.normalize_observations
        self.steps_per_iter = self.n_envs
        self.total_iters = math.ceil(steps / self.n_envs)
        self.total_steps = self.total_iters * self.n_envs
        ls = config.learning_starts
        # SB3: random actions while num_timesteps < learning_starts (checked before the
        # step), training after a step once num_timesteps > learning_starts.
        self.random_until = math.ceil(ls / self.n_envs)
        self.train_from = ls // self.n_envs
        self.capacity = capacity(config.buffer_size, self.n_envs, self.total_iters)

    @staticmethod
    def hp_data(config: OffPolicyConfig) -> dict[str, np.ndarray]:
        """The numeric hyperparameters as float32 data; ``1 - tau`` computed once in float64,
        as Python computed it from the constant (so a run alone trains the same bits)."""
        c = config
        return {k: np.float32(v) for k, v in {"lr": c.learning_rate, "gamma": c.gamma, "tau": c.tau,
                                              "one_minus_tau": 1.0 - c.tau}.items()}

    def hp_or_own(self, hp: Any) -> Any:
        """``hp``, or this agent's own :meth:`hp_data` as arrays when None."""
        return jax.tree_util.tree_map(jnp.asarray, self.hp_data(self.config) if hp is None else hp)

    def optimizer(self, hp: Any) -> optax.GradientTransformation:
        """Adam at the data learning rate (its state does not depend on the rate)."""
        return optax.adam(hp["lr"])

    # -- for subclasses ----------------------------------------------------------------
    @abstractmethod
    def learner_init(self, key: jax.Array) -> Any:
        """The learner of one seed: networks, targets, optimiser states."""

    @abstractmethod
    def explore(self, learner: Any, obs: jax.Array, key: jax.Array, hp: Any = None) -> jax.Array:
        """Exploration actions in [-1, 1] for normalised observations ``(n_envs, obs_dim)``
        (``hp`` as in :meth:`update`)."""

    @abstractmethod
    def update(self, learner: Any, batch: Any, key: jax.Array, hp: Any = None) -> tuple[Any, dict[str, jax.Array]]:
        """One gradient update on a normalised replay sample with the data hyperparameters
        ``hp`` (:meth:`hp_data`; None: the config's): the new learner and the update's
        :data:`METRICS` (losses, as SB3 logs them)."""

    @abstractmethod
    def policy_arrays(self, learner: Any) -> dict[str, Any]:
        """The deterministic actor's arrays (``actor/<i>/w``, ...) for ``policy.npz``."""

    # -- the loop -------------------------------------------------------------------------
    def init(self, key: jax.Array, env_params: Any = None, hp: Any = None) -> OffPolicyState:
        """``hp``: :meth:`hp_data` of a config of the same structure (None: this agent's)."""
        k_learn, k_env, key = jax.random.split(key, 3)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(jax.random.split(k_env, self.n_envs), env_params)
        rms = rms_init(self.env.obs_dim)
        if self.normalize_obs:
            rms = rms_update(rms, obs)
        return OffPolicyState(
            key,
            env_state,
            obs,
            rms,
            replay_init(self.capacity, self.n_envs, self.env.obs_dim, self.env.action_dim),
            stats_init(self.n_envs),
            self.learner_init(k_learn),
            metrics_init(self.METRICS),
            self.hp_or_own(hp),
        )

    def iteration(self, s: OffPolicyState, t: jax.Array, env_params: Any = None) -> OffPolicyState:
        key, k_act, k_rand, k_env, k_train = jax.random.split(s.key, 5)
        obs_n = normalize(s.rms, s.obs, self.normalize_obs)
        action = self.explore(s.learner, obs_n, k_act, s.hp)
        random_action = jax.random.uniform(k_rand, action.shape, jnp.float32, -1.0, 1.0)
        action = jnp.where(t < self.random_until, random_action, action)
        next_obs, env_state, reward, terminated, truncated, info, last_obs = jax.vmap(self.env.step_autoreset, in_axes=(0, 0, 0, None))(
            jax.random.split(k_env, self.n_envs), s.env_state, action, env_params
        )
        replay = replay_add(s.replay, t, s.obs, action, reward, last_obs, terminated)
        rms = rms_update(s.rms, next_obs) if self.normalize_obs else s.rms
        stats = stats_update(s.stats, reward, info.done, info.success)

        def train(carry):
            learner, metrics = carry

            def one(learner, k):
                return self.replay_update(learner, replay, rms, t, k, s.hp)

            learner, m = jax.lax.scan(one, learner, jax.random.split(k_train, self.gradient_steps))
            return learner, metrics_add(metrics, {k: jnp.sum(v) for k, v in m.items()}, float(self.gradient_steps))

        learner, metrics = jax.lax.cond(t >= self.train_from, train, lambda carry: carry, (s.learner, s.metrics))
        return OffPolicyState(key, env_state, next_obs, rms, replay, stats, learner, metrics, s.hp)

    def replay_update(self, learner: Any, replay: Replay, rms: RunningMeanStd, t: jax.Array,
                      key: jax.Array, hp: Any = None) -> tuple[Any, dict[str, jax.Array]]:
        """One gradient update on a sample of the vector steps ``0..t`` in ``replay``,
        normalised with ``rms`` (what each of an iteration's ``gradient_steps`` does);
        returns :meth:`update`'s ``(learner, metrics)``."""
        kb, ku = jax.random.split(key)
        b = replay_sample(replay, kb, t, self.batch_size)
        b = b._replace(
            obs=normalize(rms, b.obs, self.normalize_obs),
            next_obs=normalize(rms, b.next_obs, self.normalize_obs),
        )
        return self.update(learner, b, ku, hp)

    def policy(self, s: OffPolicyState) -> dict[str, Any]:
        """Arrays of ``policy.npz`` (without the kind): actor layers and obs statistics."""
        out = self.policy_arrays(s.learner)
        out["obs_mean"] = s.rms.mean
        out["obs_var"] = s.rms.var
        out["obs_count"] = s.rms.count
        return out


def soft_update(target: Any, online: Any, tau: Any, one_minus_tau: Any = None) -> Any:
    """Polyak averaging ``target <- (1 - tau) target + tau online``; ``one_minus_tau``: the
    factor as data (:meth:`OffPolicyAgent.hp_data`), else computed from ``tau``."""
    keep = 1.0 - tau if one_minus_tau is None else one_minus_tau
    return jax.tree_util.tree_map(lambda t, o: keep * t + tau * o, target, online)
