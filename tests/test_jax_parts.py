"""Unit tests of the JAX backend's parts: GAE, the replay buffer, the running observation
normaliser, the policy loader, the typed configs and the agent interface.

Small hand-made arrays with fixed seeds; nothing here trains (the end-to-end runs are
tests/test_jax_training.py)."""

import json

import numpy as np
import pytest

jax = pytest.importorskip("jax")
pytest.importorskip("optax")
import jax.numpy as jnp

from flexdisassembly.agents.jax_backend.common import mlp_apply, mlp_init, normalize, rms_init, rms_update
from flexdisassembly.agents.agent_config import DDPGConfig, PPOConfig, SACConfig
from flexdisassembly.agents.jax_backend.interface import JaxAgent
from flexdisassembly.agents.policy_file import PolicyFileError, load_npz_policy
from flexdisassembly.agents.jax_backend.ppo import bootstrap_timeouts, gae
from flexdisassembly.agents.jax_backend.replay import capacity, replay_add, replay_init, replay_sample
from flexdisassembly.agents.jax_backend.trainer import POLICY_FILE, make_agent, save_policy
from flexdisassembly.agents.run_config import RunConfig, default_hyperparameters


# -- GAE -----------------------------------------------------------------------------------
def _f32(x):
    return jnp.asarray(np.asarray(x, np.float32))


def test_gae_one_env_matches_the_hand_computation():
    # 3 steps, one env, no episode boundary: delta_t = r_t + g V_{t+1} - V_t, A_t = delta_t + g l A_{t+1}
    g, lam = 0.5, 0.5
    r, v, last_v = [1.0, 0.0, 2.0], [0.5, 1.0, -1.0], 4.0
    # deltas: 1 + .5*1 - .5 = 1.0 ; 0 + .5*(-1) - 1 = -1.5 ; 2 + .5*4 - (-1) = 5.0
    # A_2 = 5.0 ; A_1 = -1.5 + .25*5 = -0.25 ; A_0 = 1.0 + .25*(-0.25) = 0.9375
    adv, ret = gae(_f32([[x] for x in r]), _f32([[x] for x in v]), _f32([[0.0]] * 3), _f32([last_v]), _f32([0.0]), g, lam)
    np.testing.assert_allclose(np.asarray(adv)[:, 0], [0.9375, -0.25, 5.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(ret)[:, 0], [1.4375, 0.75, 4.0], rtol=0, atol=1e-6)


def test_gae_stops_at_episode_ends_and_at_the_rollout_end():
    # env 0: observation 2 starts a new episode (step 1 ended one); env 1: the observation
    # after the rollout starts a new episode (step 2 ended one), so last_value is ignored.
    g, lam = 0.9, 0.8
    r = np.array([[1.0, 0.5], [2.0, -1.0], [0.0, 3.0]], np.float32)
    v = np.array([[0.2, 0.1], [0.4, 0.3], [0.6, -0.2]], np.float32)
    start = np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 0.0]], np.float32)
    last_v = np.array([10.0, 20.0], np.float32)
    last_start = np.array([0.0, 1.0], np.float32)
    # env 0: delta_2 = 0 + .9*10 - .6 = 8.4; step 1 is terminal: delta_1 = 2 - .4 = 1.6, A_1 = 1.6
    #        delta_0 = 1 + .9*.4 - .2 = 1.16, A_0 = 1.16 + .72*1.6 = 2.312; A_2 = 8.4
    # env 1: delta_2 = 3 - (-.2) = 3.2 (terminal); delta_1 = -1 + .9*(-.2) - .3 = -1.48, A_1 = -1.48 + .72*3.2 = 0.824
    #        delta_0 = .5 + .9*.3 - .1 = .67, A_0 = .67 + .72*.824 = 1.26328
    adv, ret = gae(_f32(r), _f32(v), _f32(start), _f32(last_v), _f32(last_start), g, lam)
    want = np.array([[2.312, 1.26328], [1.6, 0.824], [8.4, 3.2]])
    np.testing.assert_allclose(np.asarray(adv), want, rtol=0, atol=1e-5)
    np.testing.assert_allclose(np.asarray(ret), want + v, rtol=0, atol=1e-5)
    # a reward after an episode end does not reach back before it
    r2 = r.copy()
    r2[2, 0] += 100.0
    adv2, _ = gae(_f32(r2), _f32(v), _f32(start), _f32(last_v), _f32(last_start), g, lam)
    np.testing.assert_array_equal(np.asarray(adv2)[:2, 0], np.asarray(adv)[:2, 0])
    assert float(adv2[2, 0]) == pytest.approx(108.4, abs=1e-4)


def test_gae_agrees_with_a_numpy_loop_on_random_rollouts():
    rng = np.random.default_rng(0)
    n, e, g, lam = 7, 4, 0.99, 0.95
    r, v = rng.normal(size=(n, e)).astype(np.float32), rng.normal(size=(n, e)).astype(np.float32)
    start = (rng.random((n, e)) < 0.3).astype(np.float32)
    last_v, last_start = rng.normal(size=e).astype(np.float32), np.array([1, 0, 0, 1], np.float32)
    adv = np.zeros((n, e))
    running = np.zeros(e)
    for t in reversed(range(n)):  # SB3's compute_returns_and_advantage, in float64
        nnt = 1.0 - (last_start if t == n - 1 else start[t + 1])
        nv = last_v if t == n - 1 else v[t + 1]
        running = r[t] + g * nv * nnt - v[t] + g * lam * nnt * running
        adv[t] = running
    got, _ = gae(_f32(r), _f32(v), _f32(start), _f32(last_v), _f32(last_start), g, lam)
    np.testing.assert_allclose(np.asarray(got), adv, rtol=1e-5, atol=1e-5)


def test_timeouts_are_bootstrapped_with_the_value_of_the_cut_off_observation():
    out = bootstrap_timeouts(_f32([1.0, 1.0, -0.5]), jnp.asarray([False, True, True]), _f32([7.0, 2.0, 4.0]), 0.5)
    np.testing.assert_allclose(np.asarray(out), [1.0, 2.0, 1.5])


# -- replay buffer --------------------------------------------------------------------------
def _transition(t, n_envs, obs_dim, act_dim):
    """Vector step t's transitions, with values that encode (t, env) to check content
    (``100 (t + 1) + env``: never 0, the value of an unwritten row)."""
    env = np.arange(n_envs, dtype=np.float32)
    obs = (100 * (t + 1) + env)[:, None] + np.zeros(obs_dim, np.float32)
    action = (-(100 * (t + 1) + env))[:, None] + np.zeros(act_dim, np.float32)
    reward = 0.5 * (100 * (t + 1) + env)
    next_obs = obs + 0.25
    terminated = jnp.asarray((env + t) % 3 == 0)
    return jnp.asarray(obs), jnp.asarray(action), jnp.asarray(reward), jnp.asarray(next_obs), terminated


def test_replay_capacity_is_the_buffer_or_the_run_whichever_is_smaller():
    assert capacity(1_000_000, 8, 37_500) == 37_500  # 300k steps never fill 1e6
    assert capacity(100, 8, 1_000) == 12
    assert capacity(3, 8, 1_000) == 1  # at least one position
    assert capacity(100, 8, 0) == 1


def test_replay_insert_wraps_around_and_samples_what_was_written():
    cap, n_envs, od, ad = 4, 3, 5, 2
    buf = replay_init(cap, n_envs, od, ad)
    assert buf.obs.shape == (cap, n_envs, od) and buf.action.shape == (cap, n_envs, ad)
    assert buf.reward.shape == buf.terminated.shape == (cap, n_envs) and buf.obs.dtype == jnp.float32
    add = jax.jit(replay_add)
    for t in range(6):  # positions 0 1 2 3 0 1: steps 4 and 5 overwrite 0 and 1
        buf = add(buf, jnp.asarray(t, jnp.int32), *_transition(t, n_envs, od, ad))
    np.testing.assert_array_equal(np.asarray(buf.obs[:, 0, 0]), [500, 600, 300, 400])
    np.testing.assert_array_equal(np.asarray(buf.action[1, 2]), [-602, -602])
    np.testing.assert_array_equal(np.asarray(buf.terminated[:, 0]), [0, 0, 0, 1])  # (env + t) % 3 == 0, float
    assert buf.terminated.dtype == jnp.float32

    b = jax.jit(replay_sample, static_argnums=3)(buf, jax.random.PRNGKey(0), jnp.asarray(5, jnp.int32), 256)
    assert b.obs.shape == (256, od) and b.action.shape == (256, ad) and b.reward.shape == (256,)
    obs, action, reward = np.asarray(b.obs), np.asarray(b.action), np.asarray(b.reward)
    code = obs[:, 0]  # 100 (t + 1) + env of each sampled transition: its fields belong together
    np.testing.assert_array_equal(action[:, 0], -code)
    np.testing.assert_array_equal(reward, 0.5 * code)
    np.testing.assert_array_equal(np.asarray(b.next_obs), obs + 0.25)
    steps, envs = code // 100 - 1, code % 100
    assert set(steps) == {2, 3, 4, 5} and set(envs) == {0, 1, 2}  # all live positions, no overwritten step
    np.testing.assert_array_equal(np.asarray(b.terminated), ((envs + steps) % 3 == 0).astype(np.float32))


def test_replay_samples_only_written_positions_before_the_buffer_is_full():
    buf = replay_init(8, 2, 5, 3)
    for t in range(3):
        buf = replay_add(buf, jnp.asarray(t), *_transition(t, 2, 5, 3))
    b = replay_sample(buf, jax.random.PRNGKey(1), jnp.asarray(2), 500)
    assert set(np.asarray(b.obs[:, 0]) // 100 - 1) == {0, 1, 2}  # never the unwritten (zero) rows 3..7


# -- running observation normaliser ------------------------------------------------------------
def test_running_normaliser_matches_numpy_over_the_stream():
    rng = np.random.default_rng(3)
    batches = [rng.normal([1.0, -2.0, 0.0], [0.5, 3.0, 1e-3], size=(n, 3)).astype(np.float32) for n in (8, 1, 8, 5, 8)]
    rms = rms_init(3)
    update = jax.jit(rms_update)
    for b in batches:
        rms = update(rms, jnp.asarray(b))
    x = np.concatenate(batches).astype(np.float64)
    n, eps = len(x), 1e-4  # the prior: mean 0, var 1, count 1e-4 (SB3's RunningMeanStd)
    mean = x.sum(0) / (n + eps)
    var = (eps + n * x.var(0) + x.mean(0) ** 2 * eps * n / (n + eps)) / (n + eps)
    np.testing.assert_allclose(np.asarray(rms.mean), mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(rms.var), var, rtol=1e-4, atol=1e-7)
    assert float(rms.count) == pytest.approx(n + eps)
    # and so, up to the prior's 1e-4 weight, numpy's mean and variance of the stream
    np.testing.assert_allclose(np.asarray(rms.mean), x.mean(0), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(np.asarray(rms.var), x.var(0), rtol=1e-3, atol=1e-4)


def test_normalise_clips_at_ten_and_can_be_off():
    rms = rms_update(rms_init(2), jnp.asarray([[0.0, 1.0], [2.0, 1.0]], jnp.float32))
    obs = jnp.asarray([[1.0, 1.0], [1e6, 2.0]], jnp.float32)
    out = np.asarray(normalize(rms, obs, True))
    expect = np.clip((np.asarray(obs) - np.asarray(rms.mean)) / np.sqrt(np.asarray(rms.var) + 1e-8), -10, 10)
    np.testing.assert_allclose(out, expect, rtol=1e-6)
    assert out[1, 0] == 10.0 and out[1, 1] == 10.0  # var of column 1 is ~0: clipped, not inf
    assert normalize(rms, obs, False) is obs


# -- policy loader -------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["ppo", "sac", "ddpg"])
def test_saved_policy_loads_and_acts_as_the_trained_actor(tmp_path, algo):
    rc = RunConfig(algo=algo, scenario="S", steps=64, backend="jax", hyperparameters={"n_envs": 2, "net_arch": [8, 8]})
    agent = make_agent(rc)
    state = agent.init(jax.random.PRNGKey(7))
    # observation statistics that are not the identity, so normalisation is exercised
    state = state._replace(rms=rms_update(state.rms, jax.random.normal(jax.random.PRNGKey(1), (16, 5)) * 3.0 + 1.0))
    arrays = jax.device_get(agent.policy(state))
    save_policy(tmp_path / POLICY_FILE, algo, arrays, agent.normalize_obs)
    policy = load_npz_policy(tmp_path / POLICY_FILE, 50)
    assert policy.algo == algo and policy.normalize is True

    obs = np.asarray(jax.random.normal(jax.random.PRNGKey(2), (32, 5)) * 4.0, np.float32)
    x = normalize(state.rms, jnp.asarray(obs), True)
    if algo == "ppo":
        want = jnp.clip(mlp_apply(state.params["actor"], x, "tanh"), -1.0, 1.0)
    elif algo == "sac":
        from flexdisassembly.agents.jax_backend.sac import actor_dist

        want = jnp.tanh(actor_dist(state.learner.actor, x)[0])
    else:
        from flexdisassembly.agents.jax_backend.ddpg import actor_action

        want = actor_action(state.learner.actor, x)
    policy.reset(len(obs))
    got = policy(obs)
    assert got.shape == (32, 3) and np.abs(got).max() <= 1.0
    np.testing.assert_allclose(got, np.asarray(want), rtol=0, atol=2e-5)  # float64 numpy vs float32 XLA
    assert np.abs(got).max() > 1e-3  # not a trivially zero actor


def test_policy_loader_refuses_bad_files_with_one_line(tmp_path):
    with pytest.raises(PolicyFileError, match=r"^policy\.npz: .* does not exist \(is the run finished\?\)$"):
        load_npz_policy(tmp_path / POLICY_FILE)
    (tmp_path / POLICY_FILE).write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(PolicyFileError, match=r"^policy\.npz: .* is not a readable npz file"):
        load_npz_policy(tmp_path / POLICY_FILE)
    np.savez(tmp_path / POLICY_FILE, algo=np.asarray("ppo"), activation=np.asarray("tanh"))
    with pytest.raises(PolicyFileError, match=r"lacks squash, normalize_observations, obs_mean"):
        load_npz_policy(tmp_path / POLICY_FILE)
    layers = mlp_init(jax.random.PRNGKey(0), [5, 4, 3], "orthogonal")
    good = {"actor/0/w": layers[0]["w"], "actor/0/b": layers[0]["b"], "actor/1/w": layers[1]["w"],
            "actor/1/b": layers[1]["b"], "obs_mean": np.zeros(5), "obs_var": np.ones(5)}
    save_policy(tmp_path / POLICY_FILE, "ppo", jax.device_get(good), True, {"type": "local_delta", "history": 4})
    with np.load(tmp_path / POLICY_FILE) as f:
        arrays = dict(f)
    arrays["features"] = np.asarray(json.dumps({"type": "gru"}))
    np.savez(tmp_path / POLICY_FILE, **arrays)
    with pytest.raises(PolicyFileError, match=r"^policy\.npz: malformed actor or features \(features: unknown type 'gru'"):
        load_npz_policy(tmp_path / POLICY_FILE)


# -- configs and the interface ----------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["ppo", "sac", "ddpg"])
def test_every_agent_implements_the_interface_from_its_typed_config(algo):
    agent = make_agent(RunConfig(algo=algo, scenario="S", steps=4_000, backend="jax"))
    assert isinstance(agent, JaxAgent)
    assert type(agent.config) is {"ppo": PPOConfig, "sac": SACConfig, "ddpg": DDPGConfig}[algo]
    assert agent.total_steps == agent.total_iters * agent.steps_per_iter >= 4_000
    # the config holds exactly the shipped values, converted to the types the agent computes with
    for key, value in default_hyperparameters(algo).items():
        got = getattr(agent.config, key)
        assert got == (tuple(value) if key == "net_arch" else value), key
        if isinstance(value, float):
            assert type(got) is float, key


class _NotAnAgent:
    steps_per_iter = total_iters = total_steps = 1

    def init(self, key):
        return key


def test_the_interface_names_what_the_trainer_needs():
    assert not isinstance(_NotAnAgent(), JaxAgent)  # no iteration, policy, normalize_obs


@pytest.mark.parametrize("cls, hp, message", [
    (PPOConfig, {"use_sde": True}, (r"^hyperparameters: 'use_sde' is not a ppo setting \(not read by the JAX backend\); "
                                    r"allowed: batch_size, .*normalize_advantage")),
    (SACConfig, {"learning_rate_schedule": "linear"}, (r"'learning_rate_schedule' is not a sac setting \(not read by the "
                                                       r"JAX backend\) \(the sb3 backend reads it: --backend sb3\)")),
    (SACConfig, {"train_freq": 4}, (r"^hyperparameters: train_freq must be 1 \(one update block per vector step\) on the "
                                   r"JAX backend, got 4$")),
    (DDPGConfig, {"gradient_steps": -1}, (r"^hyperparameters: gradient_steps must be an integer >= 1 on the JAX backend, "
                                         r"got -1$")),
    (SACConfig, {"ent_coef": "auto_-1"}, (r"^hyperparameters: ent_coef 'auto_-1' is not understood; allowed: auto, "
                                         r"auto_<init> \(init > 0\), a number >= 0$")),
    (PPOConfig, {"gae_lambda": 1.5}, r"^hyperparameters: gae_lambda must be in \[0, 1\], got 1.5$"),
    (PPOConfig, {"normalize_advantage": "yes"}, r"^hyperparameters: normalize_advantage must be true or false, got 'yes'$"),
    (DDPGConfig, {"features": {"type": "gru"}}, r"^features: unknown type 'gru'; allowed: "),
])
def test_configs_refuse_bad_settings_naming_the_field_and_the_range(cls, hp, message):
    base = default_hyperparameters(cls.algo)
    with pytest.raises(ValueError, match=message):
        cls.from_hyperparameters({**base, **hp})


def test_config_names_a_missing_key():
    hp = default_hyperparameters("ppo")
    del hp["gae_lambda"], hp["n_epochs"]
    with pytest.raises(ValueError, match=r"^hyperparameters: 'n_epochs' is missing; the JAX ppo agent needs n_epochs, gae_lambda$"):
        PPOConfig.from_hyperparameters(hp)


def test_sac_entropy_coefficient_forms():
    base = default_hyperparameters("sac")
    assert SACConfig.from_hyperparameters(base).entropy_coefficient() == (True, 1.0)
    assert SACConfig.from_hyperparameters({**base, "ent_coef": "auto_0.1"}).entropy_coefficient() == (True, 0.1)
    assert SACConfig.from_hyperparameters({**base, "ent_coef": 0.2}).entropy_coefficient() == (False, 0.2)
