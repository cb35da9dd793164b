"""Deep Deterministic Policy Gradient (Lillicrap et al. 2016) as Stable-Baselines3 2.x
implements it: SB3's TD3 with one critic, ``policy_delay=1`` and no target-policy
smoothing. Deterministic tanh actor, Gaussian exploration noise ``action_noise_std``
(clipped to [-1, 1]), critic loss MSE to ``r + gamma (1 - done) Q'(s', mu'(s'))``,
actor loss ``-Q(s, mu(s))``, then Polyak targets of actor and critic.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from flexdisassembly.agents.jax_backend.common import flatten_params, mlp_apply, mlp_init
from flexdisassembly.agents.agent_config import DDPGConfig
from flexdisassembly.agents.jax_backend.offpolicy import OffPolicyAgent, soft_update


class DDPGLearner(NamedTuple):
    actor: Any
    critic: Any
    actor_target: Any
    critic_target: Any
    actor_opt: Any
    critic_opt: Any


def actor_action(actor: Any, obs: Any, xp: Any = jnp) -> Any:
    return xp.tanh(mlp_apply(actor, obs, "relu", xp))


def q_value(critic: Any, obs: jax.Array, action: jax.Array) -> jax.Array:
    return mlp_apply(critic, jnp.concatenate([obs, action], axis=-1), "relu")[..., 0]


class DDPG(OffPolicyAgent):
    """The DDPG agent: the off-policy loop with DDPG's learner."""

    Config = DDPGConfig
    METRICS = ("actor_loss", "critic_loss")
    DATA_KEYS = OffPolicyAgent.DATA_KEYS + ("action_noise_std",)

    def __init__(self, config: DDPGConfig, env, steps: int):
        super().__init__(config, env, steps)
        self.noise_std = config.action_noise_std
        self.opt = self.optimizer(self.hp_or_own(None))  # its init; updates use the data rate

    @staticmethod
    def hp_data(config: DDPGConfig) -> dict[str, np.ndarray]:
        """The off-policy loop's data and the exploration noise's sigma."""
        return {**OffPolicyAgent.hp_data(config), "noise_std": np.float32(config.action_noise_std)}

    def learner_init(self, key: jax.Array) -> DDPGLearner:
        ka, kc = jax.random.split(key)
        od, ad, h = self.env.obs_dim, self.env.action_dim, self.net_arch
        actor = mlp_init(ka, [od] + h + [ad])
        critic = mlp_init(kc, [od + ad] + h + [1])
        return DDPGLearner(actor, critic, actor, critic, self.opt.init(actor), self.opt.init(critic))

    def explore(self, L: DDPGLearner, obs: jax.Array, key: jax.Array, hp=None) -> jax.Array:
        a = actor_action(L.actor, obs)
        noise = self.hp_or_own(hp)["noise_std"] * jax.random.normal(key, a.shape, jnp.float32)
        return jnp.clip(a + noise, -1.0, 1.0)

    def update(self, L: DDPGLearner, b, key: jax.Array, hp=None) -> tuple[DDPGLearner, dict[str, jax.Array]]:
        hp = self.hp_or_own(hp)
        opt = self.optimizer(hp)
        a_next = actor_action(L.actor_target, b.next_obs)
        q_next = q_value(L.critic_target, b.next_obs, a_next)
        y = jax.lax.stop_gradient(b.reward + (1.0 - b.terminated) * hp["gamma"] * q_next)

        c_loss, g = jax.value_and_grad(lambda c: jnp.mean((q_value(c, b.obs, b.action) - y) ** 2))(L.critic)
        upd, critic_opt = opt.update(g, L.critic_opt, L.critic)
        critic = optax.apply_updates(L.critic, upd)

        a_loss, g = jax.value_and_grad(lambda a: -jnp.mean(q_value(critic, b.obs, actor_action(a, b.obs))))(L.actor)
        upd, actor_opt = opt.update(g, L.actor_opt, L.actor)
        actor = optax.apply_updates(L.actor, upd)

        learner = DDPGLearner(
            actor, critic, soft_update(L.actor_target, actor, hp["tau"], hp["one_minus_tau"]),
            soft_update(L.critic_target, critic, hp["tau"], hp["one_minus_tau"]),
            actor_opt, critic_opt,
        )  # fmt: skip
        return learner, {"actor_loss": a_loss, "critic_loss": c_loss}

    def policy_arrays(self, L: DDPGLearner) -> dict[str, Any]:
        return flatten_params(L.actor, "actor")
