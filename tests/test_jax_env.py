"""The JAX env against the numpy envs: same elements and actions, same everything."""

import numpy as np
import pytest

jax = pytest.importorskip("jax")
import jax.numpy as jnp  # noqa: E402

from flexdisassembly.envs import FlexibleExtractionEnv, FlexibleExtractionVectorEnv  # noqa: E402
from flexdisassembly.envs.jax_env import JaxExtractionEnv  # noqa: E402

TOL = 1e-5


def _close(a, b):
    np.testing.assert_allclose(np.asarray(a, np.float64), np.asarray(b, np.float64), rtol=TOL, atol=TOL)


SETTINGS = [
    {},
    {"reward": "fixed"},
    {"r_min": "workspace"},
    {"r_min": "zero", "horizon": 30},
    {"terminate_on_success": True},
    {"force_limit": 150.0},
]


@pytest.mark.parametrize("settings", SETTINGS, ids=lambda s: ",".join(f"{k}={v}" for k, v in s.items()) or "default")
def test_same_trajectories_as_numpy_single_env(settings):
    rng = np.random.default_rng(7)
    n_episodes = 12
    env = FlexibleExtractionEnv("OO", **settings)
    jenv = JaxExtractionEnv("OO", **settings)
    step = jax.jit(jenv.step)
    reset_to = jax.jit(jenv.reset_to)
    ended_by_termination = 0
    successes = 0
    for i in range(n_episodes):
        k = float(rng.uniform(100, 1000))
        phi = float(rng.uniform(-60, 60))
        offset = rng.uniform(-0.005, 0.005, 3)
        obs, info = env.reset(seed=i, options={"k": k, "phi_deg": phi, "offset": offset})
        jobs, state = reset_to(k, phi, offset)
        _close(obs, jobs)
        # A biased random walk so that some episodes get near extraction (success) and others not.
        bias = rng.uniform(-1, 1, 3) * 0.6
        if i % 2 == 0:  # towards p: some of these succeed
            bias = 0.7 * np.array([np.cos(np.radians(phi)), np.sin(np.radians(phi)), 0.0])
        for t in range(env.config.horizon):
            push = bias if (i % 2 or t < 10) else 0.0 * bias  # towards p: stop near d_s
            action = np.clip(push + rng.normal(0, 0.5 if i % 2 else 0.1, 3), -1.2, 1.2).astype(np.float32)
            obs, reward, term, trunc, info = env.step(action)
            jobs, state, jreward, jterm, jtrunc, jinfo = step(state, action)
            _close(obs, jobs)
            _close(reward, jreward)
            _close(info["force"], jinfo.force)
            _close(info["theta_deg"], jinfo.theta_deg)
            assert bool(term) == bool(jterm) and bool(trunc) == bool(jtrunc)
            if term or trunc:
                assert bool(info["success"]) == bool(jinfo.success)
                ended_by_termination += bool(term)
                successes += bool(info["success"])
                break
    assert 0 < successes < n_episodes or settings.get("force_limit")
    if settings.get("terminate_on_success") or settings.get("force_limit"):
        assert ended_by_termination > 0  # the option was exercised


def test_success_flags_both_ways_and_vector_env():
    """Scripted straight pulls along p (success) and 45 deg off (failure) through the
    numpy vector env and the vmapped JAX env."""
    n = 16
    rng = np.random.default_rng(3)
    k = rng.uniform(200, 700, n)
    phi = rng.uniform(-30, 30, n)
    offset = rng.uniform(-0.005, 0.005, (n, 3))
    off = np.where(np.arange(n) % 2 == 0, 0.0, 45.0)
    ang = np.radians(phi + off)
    action = np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], axis=1) * 0.2
    env = FlexibleExtractionVectorEnv(n, "OO")
    obs, _ = env.reset(seed=0, options={"k": k, "phi_deg": phi, "offset": offset})
    jenv = JaxExtractionEnv("OO")
    jobs, state = jax.vmap(jenv.reset_to)(jnp.asarray(k), jnp.asarray(phi), jnp.asarray(offset))
    _close(obs, jobs)
    vstep = jax.jit(jax.vmap(jenv.step))
    scale = np.full((n, 1), 0.66)  # 0.66 * 0.05 m = 33 mm a step: 50 steps pass d_s, so stop at ~d_s
    for t in range(50):
        a = action / 0.2 * np.where(t < 10, scale, 0.0)
        obs, reward, term, trunc, info = env.step(a)
        jobs, state, jreward, jterm, jtrunc, jinfo = vstep(state, jnp.asarray(a, jnp.float32))
        _close(obs, jobs)
        _close(reward, jreward)
    assert trunc.all() and np.asarray(jtrunc).all()
    np.testing.assert_array_equal(info["success"], np.asarray(jinfo.success))
    assert info["success"][::2].all() and not info["success"][1::2].any()


def test_reset_draws_from_the_scenario_and_autoreset():
    jenv = JaxExtractionEnv("OO")
    keys = jax.random.split(jax.random.PRNGKey(0), 512)
    obs, state = jax.vmap(jenv.reset)(keys)
    k, phi = np.asarray(state.k), np.asarray(state.phi_deg)
    assert k.min() >= 200 and k.max() <= 700 and k.std() > 100
    assert phi.min() >= -30 and phi.max() <= 30 and phi.std() > 10
    assert np.abs(np.asarray(obs)[:, :3]).max() <= 0.005 + 1e-7
    # same-step autoreset at the horizon: the new episode's observation, the true last one apart
    o, s = jenv.reset(jax.random.PRNGKey(1))
    step = jax.jit(jenv.step_autoreset)
    key = jax.random.PRNGKey(2)
    for t in range(jenv.config.horizon):
        key, sub = jax.random.split(key)
        o, s, r, term, trunc, info, last = step(sub, s, jnp.array([1.0, 0.0, 0.0]))
    assert bool(trunc) and int(s.t) == 0
    assert float(np.linalg.norm(np.asarray(o)[:3])) < 0.01 < float(np.asarray(last)[4])
