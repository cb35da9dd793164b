"""Soft Actor-Critic (Haarnoja et al. 2018) as Stable-Baselines3 2.x implements it.

Squashed Gaussian actor (``log_std`` clipped to [-20, 2]), two Q critics with Polyak
targets, automatic entropy tuning towards ``-dim(A)`` starting at ``ent_coef = 1``
(``ent_coef: auto``; ``auto_X`` starts at X; a number fixes it). One update, in SB3's
order: entropy coefficient (with the coefficient *before* its step used in both
losses), critics (``0.5 * sum`` of the two MSEs), actor against the updated critics,
then the targets.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from flexdisassembly.agents.jax_backend.common import flatten_params, mlp_apply, mlp_init
from flexdisassembly.agents.agent_config import SACConfig
from flexdisassembly.agents.jax_backend.offpolicy import OffPolicyAgent, soft_update

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


class SACLearner(NamedTuple):
    actor: Any
    critics: Any  # [q1, q2]
    critics_target: Any
    log_ent_coef: jax.Array
    actor_opt: Any
    critic_opt: Any
    ent_opt: Any


def actor_dist(actor: Any, obs: jax.Array, xp: Any = jnp):
    """``(mean, log_std)`` of the pre-squash Gaussian; ``actor`` is ``{"body", "mu", "log_std"}``."""
    act = lambda v: xp.maximum(v, 0.0)  # noqa: E731
    h = obs
    for layer in actor["body"]:
        h = act(h @ layer["w"] + layer["b"])
    mu = h @ actor["mu"]["w"] + actor["mu"]["b"]
    log_std = xp.clip(h @ actor["log_std"]["w"] + actor["log_std"]["b"], LOG_STD_MIN, LOG_STD_MAX)
    return mu, log_std


def sample_action(actor: Any, obs: jax.Array, eps: jax.Array):
    """Reparameterised squashed sample and its log-probability (SB3's tanh correction)."""
    mu, log_std = actor_dist(actor, obs)
    std = jnp.exp(log_std)
    u = mu + std * eps
    a = jnp.tanh(u)
    log_normal = -0.5 * eps * eps - log_std - 0.5 * math.log(2 * math.pi)
    logp = jnp.sum(log_normal, axis=-1) - jnp.sum(jnp.log(1.0 - a * a + 1e-6), axis=-1)
    return a, logp


def q_values(critics: Any, obs: jax.Array, action: jax.Array) -> jax.Array:
    x = jnp.concatenate([obs, action], axis=-1)
    return jnp.stack([mlp_apply(q, x, "relu")[..., 0] for q in critics])  # (n_critics, batch)


class SAC(OffPolicyAgent):
    """The SAC agent: the off-policy loop with SAC's learner."""

    Config = SACConfig
    METRICS = ("actor_loss", "critic_loss", "ent_coef", "ent_coef_loss")

    def __init__(self, config: SACConfig, env, steps: int):
        super().__init__(config, env, steps)
        self.auto_ent, self.ent_init = config.entropy_coefficient()
        te = config.target_entropy
        self.target_entropy = -float(env.action_dim) if te == "auto" else float(te)
        self.opt = self.optimizer(self.hp_or_own(None))  # its init; updates use the data rate

    def learner_init(self, key: jax.Array) -> SACLearner:
        ka, km, ks, k1, k2 = jax.random.split(key, 5)
        od, ad, h = self.env.obs_dim, self.env.action_dim, self.net_arch
        body = mlp_init(ka, [od] + h + [1])[:-1]
        actor = {
            "body": body,
            "mu": mlp_init(km, [h[-1], ad])[0],
            "log_std": mlp_init(ks, [h[-1], ad])[0],
        }
        critics = [mlp_init(k, [od + ad] + h + [1]) for k in (k1, k2)]
        log_ent = jnp.asarray(math.log(self.ent_init), jnp.float32)
        return SACLearner(
            actor, critics, critics, log_ent, self.opt.init(actor), self.opt.init(critics), self.opt.init(log_ent)
        )

    def explore(self, learner: SACLearner, obs: jax.Array, key: jax.Array, hp=None) -> jax.Array:
        eps = jax.random.normal(key, (obs.shape[0], self.env.action_dim), jnp.float32)
        return sample_action(learner.actor, obs, eps)[0]

    def update(self, L: SACLearner, b, key: jax.Array, hp=None) -> tuple[SACLearner, dict[str, jax.Array]]:
        hp = self.hp_or_own(hp)
        opt = self.optimizer(hp)
        k_pi, k_next = jax.random.split(key)
        shape = (b.obs.shape[0], self.env.action_dim)
        eps_pi = jax.random.normal(k_pi, shape, jnp.float32)
        eps_next = jax.random.normal(k_next, shape, jnp.float32)

        # entropy coefficient (the value before its step is used below)
        ent_coef = jnp.exp(L.log_ent_coef)
        _, logp_pi = sample_action(L.actor, b.obs, eps_pi)
        log_ent, ent_opt = L.log_ent_coef, L.ent_opt
        ent_loss = jnp.zeros((), jnp.float32)
        if self.auto_ent:
            target = jax.lax.stop_gradient(logp_pi + self.target_entropy)
            ent_loss, g = jax.value_and_grad(lambda le: -(le * target).mean())(log_ent)
            upd, ent_opt = opt.update(g, ent_opt, log_ent)
            log_ent = optax.apply_updates(log_ent, upd)

        # critics
        a_next, logp_next = sample_action(L.actor, b.next_obs, eps_next)
        q_next = q_values(L.critics_target, b.next_obs, a_next).min(axis=0) - ent_coef * logp_next
        y = jax.lax.stop_gradient(b.reward + (1.0 - b.terminated) * hp["gamma"] * q_next)

        def critic_loss(critics):
            q = q_values(critics, b.obs, b.action)
            return 0.5 * jnp.sum(jnp.mean((q - y[None]) ** 2, axis=1))

        c_loss, g = jax.value_and_grad(critic_loss)(L.critics)
        upd, critic_opt = opt.update(g, L.critic_opt, L.critics)
        critics = optax.apply_updates(L.critics, upd)

        # actor, against the updated critics
        def actor_loss(actor):
            a, logp = sample_action(actor, b.obs, eps_pi)
            q = q_values(critics, b.obs, a).min(axis=0)
            return jnp.mean(ent_coef * logp - q)

        a_loss, g = jax.value_and_grad(actor_loss)(L.actor)
        upd, actor_opt = opt.update(g, L.actor_opt, L.actor)
        actor = optax.apply_updates(L.actor, upd)

        critics_target = soft_update(L.critics_target, critics, hp["tau"], hp["one_minus_tau"])
        metrics = {"actor_loss": a_loss, "critic_loss": c_loss, "ent_coef": ent_coef, "ent_coef_loss": ent_loss}
        return SACLearner(actor, critics, critics_target, log_ent, actor_opt, critic_opt, ent_opt), metrics

    def policy_arrays(self, L: SACLearner) -> dict[str, Any]:
        # deterministic action tanh(mu): the body plus the mean head is an MLP with a tanh output
        out = flatten_params(list(L.actor["body"]) + [L.actor["mu"]], "actor")
        out["ent_coef"] = jnp.exp(L.log_ent_coef)
        return out
