"""Proximal Policy Optimization (Schulman et al. 2017) as Stable-Baselines3 2.x
implements it (one seed; vmapped by the trainer).

Separate tanh MLPs for the Gaussian policy mean and the value (``net_arch``), a
state-independent ``log_std`` starting at ``log_std_init`` (0, SB3's default), orthogonal init; one *iteration* = a
rollout of ``n_steps`` x ``n_envs`` steps (actions clipped to the box for the env, the
unclipped sample stored) then ``n_epochs`` passes over a random permutation in
minibatches of ``batch_size``: clipped surrogate with per-minibatch advantage
normalisation, unclipped value MSE weighted by ``vf_coef``, entropy bonus ``ent_coef``,
global gradient clipping at ``max_grad_norm``, Adam (eps 1e-5). GAE(lambda) with
timeouts bootstrapped by adding ``gamma V(last obs)`` to the last reward (SB3's
handling of ``TimeLimit.truncated``).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from flexdisassembly.agents.jax_backend.common import (
    EpisodeStats,
    RunningMeanStd,
    flatten_params,
    mlp_apply,
    metrics_add,
    metrics_init,
    mlp_init,
    normalize,
    rms_init,
    rms_update,
    stats_init,
    stats_update,
)
from flexdisassembly.agents.agent_config import PPOConfig
from flexdisassembly.envs.jax_env import EnvState, JaxExtractionEnv


class PPOState(NamedTuple):
    key: jax.Array
    env_state: EnvState
    obs: jax.Array  # (n_envs, obs_dim) raw
    episode_start: jax.Array  # (n_envs,) float
    rms: RunningMeanStd
    stats: EpisodeStats
    params: Any  # {"actor", "log_std", "critic"}
    opt_state: Any
    metrics: Any  # sums of the losses of :data:`METRICS` over the logging interval (TensorBoard)
    hp: Any  # the numeric hyperparameters as data (:meth:`PPO.hp_data`): one program trains any of them


#: The losses PPO logs, SB3's ``train/*`` names without the prefix (means over an iteration's minibatches).
METRICS = ("policy_loss", "value_loss", "entropy_loss", "approx_kl", "clip_fraction", "learning_rate")


class Rollout(NamedTuple):
    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    episode_start: jax.Array
    value: jax.Array
    logp: jax.Array


def gaussian_logp(mean: jax.Array, log_std: jax.Array, a: jax.Array) -> jax.Array:
    z = (a - mean) / jnp.exp(log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi), axis=-1)


def bootstrap_timeouts(reward: jax.Array, truncated: jax.Array, v_last: jax.Array, gamma: float) -> jax.Array:
    """SB3's handling of ``TimeLimit.truncated``: at a timeout the episode did not end, so
    ``gamma V(last obs)`` (the value of the observation the timeout cut off) is added to
    the step's reward; GAE then treats the step as an episode end."""
    return reward + jnp.where(truncated, gamma * v_last, 0.0)


def gae(reward: jax.Array, value: jax.Array, episode_start: jax.Array, last_value: jax.Array, last_start: jax.Array,
        gamma: float, lam: float, gamma_lam: Any = None) -> tuple[jax.Array, jax.Array]:
    """GAE(lambda) advantages and returns of a rollout, SB3's ``compute_returns_and_advantage``.

    ``reward``, ``value``, ``episode_start``: ``(n_steps, n_envs)``; ``episode_start[t]`` is
    1 where observation ``t`` is the first of an episode (the step before it ended one).
    ``last_value``, ``last_start``: ``(n_envs,)``, the value of the observation after the
    rollout and whether it starts an episode. Returns ``(advantages, advantages + value)``.
    ``gamma_lam``: ``gamma * lam`` when given (data: the product rounded once, from float64).
    """
    gamma_lam = gamma * lam if gamma_lam is None else gamma_lam
    next_non_terminal = jnp.concatenate([1.0 - episode_start[1:], (1.0 - last_start)[None]], axis=0)
    next_values = jnp.concatenate([value[1:], last_value[None]], axis=0)
    deltas = reward + gamma * next_values * next_non_terminal - value

    def backward(last, x):
        delta, nnt = x
        last = delta + gamma_lam * nnt * last
        return last, last

    _, adv = jax.lax.scan(backward, jnp.zeros(last_value.shape, jnp.float32), (deltas, next_non_terminal), reverse=True)
    return adv, adv + value


class PPO:
    """The PPO agent (implements :class:`~.interface.JaxAgent`)."""

    Config = PPOConfig
    #: Hyperparameters that are data of the compiled program (:meth:`hp_data`): trials that
    #: differ only in them train in one program (``flexdis tune --backend jax``).
    DATA_KEYS = ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef", "max_grad_norm")

    def __init__(self, config: PPOConfig, env: JaxExtractionEnv, steps: int):
        self.config = config
        self.env = env
        self.n_envs = config.n_envs
        self.n_steps = config.n_steps
        self.batch_size = config.batch_size
        self.n_epochs = config.n_epochs
        self.net_arch = list(config.net_arch)
        self.normalize_obs = config.normalize_observations
        self.normalize_adv = config.normalize_advantage
        self.log_std_init = config.log_std_init  # SB3's policy_kwargs log_std_init
        self.rollout_size = self.n_envs * self.n_steps
        self.n_minibatches = math.ceil(self.rollout_size / self.batch_size)
        self.steps_per_iter = self.rollout_size
        # SB3 collects whole rollouts until num_timesteps >= total_timesteps
        self.total_iters = math.ceil(steps / self.rollout_size)
        self.total_steps = self.total_iters * self.rollout_size
        self.steps = steps

    @staticmethod
    def hp_data(config: PPOConfig) -> dict[str, np.ndarray]:
        """The numeric hyperparameters as float32 data, with the sums and products the
        losses use computed once in float64 (as Python computed them from constants)."""
        c = config
        values = {"lr0": c.learning_rate, "gamma": c.gamma, "gamma_lam": c.gamma * c.gae_lambda, "clip": c.clip_range,
                  "clip_lo": 1.0 - c.clip_range, "clip_hi": 1.0 + c.clip_range, "ent_coef": c.ent_coef,
                  "vf_coef": c.vf_coef, "max_grad_norm": c.max_grad_norm}
        return {k: np.float32(v) for k, v in values.items()}

    def optimizer(self, hp: dict[str, Any]) -> optax.GradientTransformation:
        """Clip by global norm, then Adam (eps 1e-5) at :meth:`iteration_rate`."""
        return optax.chain(optax.clip_by_global_norm(hp["max_grad_norm"]), optax.adam(self._learning_rate(hp), eps=1e-5))

    def iteration_rate(self, hp: dict[str, Any], i: Any) -> Any:
        """The learning rate during iteration ``i`` (0-based): a constant, or SB3's linear
        schedule ``lr0 * max(1 - (i + 1) * rollout / steps, 0)``, SB3's progress after
        collecting that rollout."""
        lr0 = hp["lr0"]
        if self.config.learning_rate_schedule == "constant":
            return lr0
        return lr0 * jnp.maximum(1.0 - (i + 1) * float(self.rollout_size) / float(self.steps), 0.0)

    def _learning_rate(self, hp: dict[str, Any]):
        """Optax's rate: :meth:`iteration_rate` of the update count's iteration."""
        if self.config.learning_rate_schedule == "constant":
            return hp["lr0"]
        updates_per_iter = self.n_epochs * self.n_minibatches
        return lambda count: self.iteration_rate(hp, count // updates_per_iter)

    def init(self, key: jax.Array, env_params: Any = None, hp: Any = None) -> PPOState:
        """``hp``: :meth:`hp_data` of a config of the same structure (None: this agent's)."""
        hp = self.hp_data(self.config) if hp is None else hp
        ka, kc, ke, key = jax.random.split(key, 4)
        od, ad, h = self.env.obs_dim, self.env.action_dim, self.net_arch
        params = {
            "actor": mlp_init(ka, [od] + h + [ad], "orthogonal", out_gain=0.01),
            "log_std": jnp.full(ad, self.log_std_init, jnp.float32),
            "critic": mlp_init(kc, [od] + h + [1], "orthogonal", out_gain=1.0),
        }
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(jax.random.split(ke, self.n_envs), env_params)
        rms = rms_init(od)
        if self.normalize_obs:
            rms = rms_update(rms, obs)
        return PPOState(
            key, env_state, obs, jnp.ones(self.n_envs, jnp.float32), rms, stats_init(self.n_envs), params,
            self.optimizer(hp).init(params), metrics_init(METRICS), jax.tree_util.tree_map(jnp.asarray, hp),
        )  # fmt: skip

    def value(self, params, obs_n):
        return mlp_apply(params["critic"], obs_n, "tanh")[..., 0]

    def iteration(self, s: PPOState, t: jax.Array, env_params: Any = None) -> PPOState:
        hp, opt = s.hp, self.optimizer(s.hp)
        def env_step(carry, key):
            env_state, obs, start, rms, stats = carry
            k_a, k_e = jax.random.split(key)
            obs_n = normalize(rms, obs, self.normalize_obs)
            mean = mlp_apply(s.params["actor"], obs_n, "tanh")
            log_std = s.params["log_std"]
            action = mean + jnp.exp(log_std) * jax.random.normal(k_a, mean.shape, jnp.float32)
            logp = gaussian_logp(mean, log_std, action)
            value = self.value(s.params, obs_n)
            next_obs, env_state, reward, terminated, truncated, info, last_obs = jax.vmap(self.env.step_autoreset, in_axes=(0, 0, 0, None))(
                jax.random.split(k_e, self.n_envs), env_state, jnp.clip(action, -1.0, 1.0), env_params
            )
            stats = stats_update(stats, reward, info.done, info.success)
            rms = rms_update(rms, next_obs) if self.normalize_obs else rms
            # timeout: bootstrap from the true last observation (normalised with the updated stats)
            v_last = self.value(s.params, normalize(rms, last_obs, self.normalize_obs))
            reward_b = bootstrap_timeouts(reward, truncated, v_last, hp["gamma"])
            done = info.done.astype(jnp.float32)
            return (env_state, next_obs, done, rms, stats), Rollout(obs_n, action, reward_b, start, value, logp)

        key, k_roll, k_perm = jax.random.split(s.key, 3)
        (env_state, obs, start, rms, stats), ro = jax.lax.scan(
            env_step, (s.env_state, s.obs, s.episode_start, s.rms, s.stats), jax.random.split(k_roll, self.n_steps)
        )
        last_value = self.value(s.params, normalize(rms, obs, self.normalize_obs))

        adv, returns = gae(ro.reward, ro.value, ro.episode_start, last_value, start, hp["gamma"], None, hp["gamma_lam"])

        flat = jax.tree_util.tree_map(lambda x: x.reshape((self.rollout_size,) + x.shape[2:]), ro)
        adv_f, ret_f = adv.reshape(-1), returns.reshape(-1)

        def loss_fn(params, idx):
            obs_b, act_b, old_logp = flat.obs[idx], flat.action[idx], flat.logp[idx]
            a = adv_f[idx]
            if self.normalize_adv:
                a = (a - a.mean()) / (a.std(ddof=1) + 1e-8)
            mean = mlp_apply(params["actor"], obs_b, "tanh")
            logp = gaussian_logp(mean, params["log_std"], act_b)
            log_ratio = logp - old_logp
            ratio = jnp.exp(log_ratio)
            pg = -jnp.mean(jnp.minimum(a * ratio, a * jnp.clip(ratio, hp["clip_lo"], hp["clip_hi"])))
            v = self.value(params, obs_b)
            v_loss = jnp.mean((ret_f[idx] - v) ** 2)
            entropy = jnp.sum(params["log_std"] + 0.5 * math.log(2 * math.pi * math.e))
            aux = {  # SB3's logged values (the gradient does not flow through them)
                "policy_loss": pg, "value_loss": v_loss, "entropy_loss": -entropy,
                "approx_kl": jnp.mean((ratio - 1.0) - log_ratio),
                "clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > hp["clip"]).astype(jnp.float32)),
            }
            return pg - hp["ent_coef"] * entropy + hp["vf_coef"] * v_loss, aux

        def epoch(carry, key):
            params, opt_state = carry
            perm = jax.random.permutation(key, self.rollout_size)
            pad = self.n_minibatches * self.batch_size - self.rollout_size
            if pad:  # SB3's last, shorter minibatch is not reproduced: wrap around instead
                perm = jnp.concatenate([perm, perm[:pad]])
            batches = perm.reshape(self.n_minibatches, self.batch_size)

            def minibatch(carry, idx):
                params, opt_state = carry
                g, aux = jax.grad(loss_fn, has_aux=True)(params, idx)
                upd, opt_state = opt.update(g, opt_state, params)
                return (optax.apply_updates(params, upd), opt_state), aux

            (params, opt_state), aux = jax.lax.scan(minibatch, (params, opt_state), batches)
            return (params, opt_state), aux

        (params, opt_state), aux = jax.lax.scan(epoch, (s.params, s.opt_state), jax.random.split(k_perm, self.n_epochs))
        means = {k: jnp.mean(v) for k, v in aux.items()}  # over the epochs' minibatches, as SB3 logs them
        means["learning_rate"] = jnp.asarray(self.iteration_rate(hp, t), jnp.float32)
        metrics = metrics_add(s.metrics, means)
        return PPOState(key, env_state, obs, start, rms, stats, params, opt_state, metrics, hp)

    def policy(self, s: PPOState) -> dict[str, Any]:
        out = flatten_params(s.params["actor"], "actor")
        out["log_std"] = s.params["log_std"]
        out["obs_mean"] = s.rms.mean
        out["obs_var"] = s.rms.var
        out["obs_count"] = s.rms.count
        return out
