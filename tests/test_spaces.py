"""One env id, one observation space: a model saved on one scenario loads against an env
of any other, and ``env.spec.max_episode_steps`` is the horizon the env truncates at."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flexdisassembly  # noqa: F401  (registers the env ids)
from flexdisassembly import scenarios
from flexdisassembly.envs import ENV_ID, MUJOCO_ENV_ID
from flexdisassembly.envs.spaces import force_bound
from flexdisassembly.task import TaskConfig

SCENARIOS = ["SS", "OO", "UU", "k=1500,phi=10", "k=10,phi=-90"]


@pytest.mark.parametrize("noise", [0.0, 3.0])
def test_analytic_and_vector_spaces_do_not_depend_on_scenario_or_noise(noise):
    reference = gym.make(ENV_ID, scenario="SS").observation_space
    assert reference.high[3] == pytest.approx(5.0 + 2.0 * scenarios.K_MAX * 0.5, rel=1e-6)
    for s in SCENARIOS:
        env = gym.make(ENV_ID, scenario=s, force_noise_std=noise)
        assert env.observation_space == reference, s
        vec = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", scenario=s,
                           force_noise_std=noise)
        assert vec.single_observation_space == reference, s


def test_noisy_readings_saturate_at_the_bound_so_every_observation_is_in_the_space():
    from flexdisassembly.envs.extraction import FlexibleExtractionEnv
    from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

    k = f"k={scenarios.K_MAX:g},phi=0"
    bound = force_bound(TaskConfig())
    env = FlexibleExtractionEnv(k, force_noise_std=0.05 * bound)
    venv = FlexibleExtractionVectorEnv(8, k, force_noise_std=0.05 * bound)
    env.reset(seed=0)
    venv.reset(seed=0)
    top = 0.0
    for _ in range(12):  # push into the constrained zone, out to the workspace radius
        obs, *_ = env.step(np.array([-1.0, 0.3, 0.0], dtype=np.float32))
        vobs, *_ = venv.step(np.tile(np.array([-1.0, 0.3, 0.0], dtype=np.float32), (8, 1)))
        assert env.observation_space.contains(obs) and venv.observation_space.contains(vobs)
        top = max(top, float(obs[3]), float(vobs[:, 3].max()))
    assert top == pytest.approx(bound, rel=1e-6)  # the noise did push readings past it


def test_jax_env_saturates_like_the_numpy_envs():
    jax_env = pytest.importorskip("flexdisassembly.envs.jax_env", reason="the jax extra is not installed")
    import jax.numpy as jnp

    k = scenarios.K_MAX
    bound = force_bound(TaskConfig())
    env = jax_env.JaxExtractionEnv(f"k={k:g},phi=0", force_noise_std=1.0)
    noise = jnp.full(env.config.horizon + 1, 10.0 * bound)
    obs, _ = env.reset_to(k, 0.0, jnp.array([-0.005, 0.0, 0.0]), noise=noise)
    assert float(obs[3]) == pytest.approx(bound, rel=1e-6)


@pytest.mark.parametrize("horizon", [None, 80])
def test_spec_max_episode_steps_is_the_horizon(horizon):
    kw = {} if horizon is None else {"horizon": horizon}
    expected = TaskConfig(**kw).horizon
    env = gym.make(ENV_ID, scenario="OO", **kw)
    assert env.spec.max_episode_steps == expected
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(3, dtype=np.float32))
        steps, done = steps + 1, term or trunc
    assert steps == expected  # no TimeLimit cuts a longer horizon short
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", scenario="OO", **kw)
    assert vec.spec.max_episode_steps == expected


def test_sb3_model_saved_on_ss_loads_against_an_env_of_k1500(tmp_path):
    pytest.importorskip("stable_baselines3", reason="the rl extra is not installed")
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make(ENV_ID, scenario="SS"), n_steps=16, batch_size=16, seed=0, device="cpu")
    model.save(tmp_path / "ppo_ss.zip")
    other = gym.make(ENV_ID, scenario="k=1500,phi=60", force_noise_std=1.0)
    loaded = PPO.load(tmp_path / "ppo_ss.zip", env=other, device="cpu")
    obs, _ = other.reset(seed=0)
    action, _ = loaded.predict(obs, deterministic=True)
    assert other.action_space.contains(action)


def test_mujoco_env_has_the_same_space_for_every_scenario_and_its_horizon_as_spec():
    pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed")
    import flexdisassembly.robot  # noqa: F401  (headless MUJOCO_GL default, before mujoco loads)

    analytic = gym.make(ENV_ID, scenario="SS").observation_space
    for s in ("SS", "k=1500,phi=10"):
        env = gym.make(MUJOCO_ENV_ID, scenario=s, horizon=7, force_noise_std=1.0)
        assert env.observation_space == analytic
        assert env.spec.max_episode_steps == 7
        env.close()
