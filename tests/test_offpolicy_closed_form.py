"""Closed-form checks of one SAC and one DDPG gradient update (in the style of SB3's test_gae).

Each test builds a learner whose networks make the update's quantities known by hand
(constant critics: last layer zero weight, bias c; a constant or deterministic actor), swaps
the agent's Adam for plain SGD so a parameter step is ``-lr * gradient``, runs
``agent.update`` once and recovers from the stepped parameters what the update used:

* SAC's Bellman target ``y = r + gamma (1 - done) (min_i Q'_i - alpha log pi(a'|s'))``, with the
  entropy coefficient *before* its own step (SB3's order), against the target critics;
* SAC's entropy-coefficient gradient ``-mean(log pi(a|s) + target_entropy)``;
* DDPG's target ``r + gamma (1 - done) Q'(s', mu'(s'))``: the *target* actor, no target-policy
  noise (SB3's DDPG is TD3 with ``target_policy_noise = 0``);
* the Polyak update ``target <- (1 - tau) target + tau online`` of every target network.

The expected values are computed in float64 numpy, independently of the agents' code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

jax = pytest.importorskip("jax")
optax = pytest.importorskip("optax")
import jax.numpy as jnp

from flexdisassembly.agents.jax_backend.replay import Batch
from flexdisassembly.agents.jax_backend.trainer import make_agent
from flexdisassembly.agents.run_config import RunConfig

LR = 0.1
BATCH = 6
OBS_DIM, ACT_DIM = 5, 3


def _agent(algo: str, **hp):
    rc = RunConfig(algo=algo, scenario="S", steps=64, backend="jax",
                   hyperparameters={"n_envs": 2, "net_arch": [8, 8], **hp})
    agent = make_agent(rc)
    agent.opt = optax.sgd(LR)  # a step is -LR * gradient: the gradient can be read back
    agent.optimizer = lambda hp: agent.opt  # what update() steps with (the rate is data there)
    return agent


def _batch(seed: int) -> Batch:
    rng = np.random.default_rng(seed)
    f = np.float32
    return Batch(
        obs=jnp.asarray(rng.normal(size=(BATCH, OBS_DIM)), f),
        action=jnp.asarray(rng.uniform(-1, 1, size=(BATCH, ACT_DIM)), f),
        reward=jnp.asarray(rng.normal(size=BATCH), f),
        next_obs=jnp.asarray(rng.normal(size=(BATCH, OBS_DIM)), f),
        terminated=jnp.asarray([0, 1, 0, 0, 1, 0], f),
    )


def _constant_head(layer: dict, value) -> dict:
    """A last layer that outputs ``value`` whatever its input (zero weight, bias ``value``)."""
    return {"w": jnp.zeros_like(layer["w"]), "b": jnp.full_like(layer["b"], 1.0) * jnp.asarray(value, jnp.float32)}


def _constant_mlp(layers: list, value) -> list:
    return list(layers[:-1]) + [_constant_head(layers[-1], value)]


def _np_mlp(layers: list, x: np.ndarray) -> np.ndarray:
    """ReLU hidden layers, linear last layer, in float64."""
    for layer in layers[:-1]:
        x = np.maximum(x @ np.asarray(layer["w"], np.float64) + np.asarray(layer["b"], np.float64), 0.0)
    return x @ np.asarray(layers[-1]["w"], np.float64) + np.asarray(layers[-1]["b"], np.float64)


def _squashed_logp(mu: np.ndarray, log_std: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """log pi of ``tanh(mu + std eps)`` with SB3's tanh correction (float64)."""
    a = np.tanh(mu + np.exp(log_std) * eps)
    log_normal = -0.5 * eps**2 - log_std - 0.5 * math.log(2 * math.pi)
    return log_normal.sum(-1) - np.log(1.0 - a * a + 1e-6).sum(-1)


def _assert_polyak(new_target, old_target, online, tau: float) -> None:
    for t_new, t_old, o in zip(jax.tree_util.tree_leaves(new_target), jax.tree_util.tree_leaves(old_target),
                               jax.tree_util.tree_leaves(online)):
        want = (1.0 - tau) * np.asarray(t_old, np.float64) + tau * np.asarray(o, np.float64)
        np.testing.assert_allclose(np.asarray(t_new), want, rtol=0, atol=1e-6)


# -- SAC -----------------------------------------------------------------------------------------
def _sac_learner(agent, mu: np.ndarray, log_std: np.ndarray, c: tuple, c_target: tuple):
    L = agent.learner_init(jax.random.PRNGKey(3))
    actor = {
        "body": L.actor["body"],
        "mu": _constant_head(L.actor["mu"], mu),
        "log_std": _constant_head(L.actor["log_std"], log_std),
    }
    critics = [_constant_mlp(q, ci) for q, ci in zip(L.critics, c)]
    targets = [_constant_mlp(q, ci) for q, ci in zip(L.critics_target, c_target)]
    return L._replace(actor=actor, critics=critics, critics_target=targets, actor_opt=agent.opt.init(actor),
                      critic_opt=agent.opt.init(critics), ent_opt=agent.opt.init(L.log_ent_coef))


def test_sac_target_entropy_gradient_and_polyak_match_the_closed_form():
    agent = _agent("sac", tau=0.05, gamma=0.9)
    assert agent.auto_ent and agent.target_entropy == -3.0
    mu = np.array([0.3, -0.5, 0.1])
    log_std = np.array([-1.0, -0.5, -1.5])
    c, c_target = (2.0, -1.0), (4.0, 1.5)  # online and target critics differ: a swap would show
    L = _sac_learner(agent, mu, log_std, c, c_target)
    b = _batch(0)
    key = jax.random.PRNGKey(11)
    new, _ = agent.update(L, b, key)

    # the update's noise, reconstructed from its documented key split (k_pi, k_next)
    k_pi, k_next = jax.random.split(key)
    eps_pi = np.asarray(jax.random.normal(k_pi, (BATCH, ACT_DIM), jnp.float32), np.float64)
    eps_next = np.asarray(jax.random.normal(k_next, (BATCH, ACT_DIM), jnp.float32), np.float64)
    alpha_before = 1.0  # ent_coef "auto" starts at 1; its own step comes first but is not used below

    # entropy coefficient: loss -(log_alpha * (log pi + H)).mean(), so the gradient is -mean(log pi + H)
    logp_pi = _squashed_logp(mu, log_std, eps_pi)
    grad_log_alpha = -np.mean(logp_pi + agent.target_entropy)
    assert float(new.log_ent_coef) == pytest.approx(0.0 - LR * grad_log_alpha, abs=1e-5)
    assert abs(float(new.log_ent_coef)) > 0.1  # the coefficient really moved, so "before" vs "after" matters

    # critics: loss 0.5 sum_i mean((q_i - y)^2), so d/d(bias_i) = mean(c_i - y)
    logp_next = _squashed_logp(mu, log_std, eps_next)
    r, done = np.asarray(b.reward, np.float64), np.asarray(b.terminated, np.float64)
    y = r + 0.9 * (1.0 - done) * (min(c_target) - alpha_before * logp_next)
    for i, ci in enumerate(c):
        got_bias = float(new.critics[i][-1]["b"][0])
        assert got_bias == pytest.approx(ci - LR * np.mean(ci - y), abs=1e-5)

    # targets: Polyak towards the *updated* critics
    _assert_polyak(new.critics_target, L.critics_target, new.critics, 0.05)


def test_sac_with_a_fixed_entropy_coefficient_keeps_it_and_uses_it_in_the_target():
    agent = _agent("sac", ent_coef=0.2, gamma=0.99)
    assert not agent.auto_ent
    mu, log_std = np.zeros(3), np.full(3, -1.0)
    L = _sac_learner(agent, mu, log_std, (0.5, 0.5), (1.0, 3.0))
    b = _batch(1)
    key = jax.random.PRNGKey(5)
    new, _ = agent.update(L, b, key)
    assert float(jnp.exp(new.log_ent_coef)) == pytest.approx(0.2, rel=1e-6)
    _, k_next = jax.random.split(key)
    eps_next = np.asarray(jax.random.normal(k_next, (BATCH, ACT_DIM), jnp.float32), np.float64)
    r, done = np.asarray(b.reward, np.float64), np.asarray(b.terminated, np.float64)
    y = r + 0.99 * (1.0 - done) * (1.0 - 0.2 * _squashed_logp(mu, log_std, eps_next))  # min(1, 3) = 1
    assert float(new.critics[0][-1]["b"][0]) == pytest.approx(0.5 - LR * np.mean(0.5 - y), abs=1e-5)


# -- DDPG ----------------------------------------------------------------------------------------
def test_ddpg_target_uses_the_target_actor_without_noise_and_polyak_updates_both_targets():
    agent = _agent("ddpg", tau=0.1, gamma=0.95, action_noise_std=0.5)
    L = agent.learner_init(jax.random.PRNGKey(4))
    m = np.array([0.4, -0.2, 0.7])
    actor_target = _constant_mlp(L.actor_target, m)  # mu'(s') = tanh(m) exactly, for every s'
    critic = _constant_mlp(L.critic, 1.5)  # online critic constant: d/d(bias) of the loss is known
    # the target critic stays a random network, so Q'(s', a') depends on a': noise would show
    L = L._replace(actor_target=actor_target, critic=critic, actor_opt=agent.opt.init(L.actor),
                   critic_opt=agent.opt.init(critic))
    b = _batch(2)
    new, _ = agent.update(L, b, jax.random.PRNGKey(9))

    next_obs = np.asarray(b.next_obs, np.float64)
    a_next = np.broadcast_to(np.tanh(m), (BATCH, ACT_DIM))
    q_next = _np_mlp(L.critic_target, np.concatenate([next_obs, a_next], axis=-1))[:, 0]
    r, done = np.asarray(b.reward, np.float64), np.asarray(b.terminated, np.float64)
    y = r + 0.95 * (1.0 - done) * q_next
    # loss mean((q - y)^2): d/d(bias) = 2 mean(1.5 - y)
    assert float(new.critic[-1]["b"][0]) == pytest.approx(1.5 - LR * 2.0 * np.mean(1.5 - y), abs=1e-5)

    # the online actor's own action would give another target: the test can tell them apart
    a_online = np.asarray(jnp.tanh(_np_mlp(L.actor, next_obs)))
    q_online = _np_mlp(L.critic_target, np.concatenate([next_obs, a_online], axis=-1))[:, 0]
    assert np.abs(q_online - q_next).max() > 1e-3

    _assert_polyak(new.actor_target, L.actor_target, new.actor, 0.1)
    _assert_polyak(new.critic_target, L.critic_target, new.critic, 0.1)


def test_ddpg_exploration_noise_is_gaussian_with_the_configured_sigma_and_clipped():
    agent = _agent("ddpg", action_noise_std=0.3)
    L = agent.learner_init(jax.random.PRNGKey(0))
    L = L._replace(actor=_constant_mlp(L.actor, np.zeros(3)))  # mu(s) = 0
    obs = jnp.zeros((20_000, OBS_DIM), jnp.float32)
    a = np.asarray(agent.explore(L, obs, jax.random.PRNGKey(1)))
    assert a.shape == (20_000, 3) and np.abs(a).max() <= 1.0
    assert np.std(a) == pytest.approx(0.3, rel=0.03)  # |noise| > 1 is a 3.3-sigma event: clipping barely bites
    assert abs(np.mean(a)) < 0.01
