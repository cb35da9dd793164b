"""The Gymnasium environment and its native vector env."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import SyncVectorEnv

import flexdisassembly
from flexdisassembly import ENV_ID, FlexibleExtractionEnv, FlexibleExtractionVectorEnv
from flexdisassembly.rewards import EXTRACTION_DISTANCE


def test_registered_and_passes_gymnasium_checker():
    env = gym.make(ENV_ID, scenario="OO")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    assert not caught, [str(w.message) for w in caught]


def test_noisy_env_passes_gymnasium_checker_too():
    # The force reading saturates at the sensor range (envs/spaces.force_bound): with noise
    # the space is the same finite box, so the checker has nothing to warn about.
    env = gym.make(ENV_ID, scenario="OO", force_noise_std=1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not caught, [str(w.message) for w in caught]


def test_passes_sb3_checker():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(FlexibleExtractionEnv("SS"), warn=True)
    assert not caught, [str(w.message) for w in caught]


def test_spaces_and_reset_state():
    env = FlexibleExtractionEnv("S")
    assert env.action_space.shape == (3,) and env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    assert env.observation_space.shape == (5,) and env.observation_space.dtype == np.float32
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        assert obs.dtype == np.float32 and obs in env.observation_space
        assert np.all(np.abs(obs[:3]) <= 0.005 + 1e-7)
        assert obs[4] == pytest.approx(np.linalg.norm(obs[:3]), rel=1e-5)
        assert (info["k"], info["phi_deg"]) == (200.0, 0.0)


def test_action_scaling_clipping_and_workspace():
    env = FlexibleExtractionEnv("S", start_offset=0.0)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([1.0, -0.5, 0.0], dtype=np.float32))
    np.testing.assert_allclose(obs[:3], [0.05, -0.025, 0.0], atol=1e-7)
    obs, *_ = env.step(np.array([7.0, 0.0, 0.0], dtype=np.float32))  # clipped to 1
    assert obs[0] == pytest.approx(0.10, abs=1e-7)
    for _ in range(20):
        obs, *_ = env.step(np.array([1.0, 1.0, 1.0], dtype=np.float32))
    assert np.linalg.norm(obs[:3].astype(np.float64)) == pytest.approx(0.5, abs=1e-6)


def test_observation_force_and_reward_follow_the_model():
    env = FlexibleExtractionEnv("k=300,phi=0", start_offset=0.0)
    env.reset(seed=0)
    rewards = []
    for _ in range(7):
        obs, r, *_ , info = env.step(np.array([1.0, 0.0, 0.0], dtype=np.float32))
        d = obs[4]
        assert obs[3] == pytest.approx(300 * d, rel=1e-5)  # along p: F = k d
        assert r == pytest.approx(2 * d / EXTRACTION_DISTANCE - (d / EXTRACTION_DISTANCE) ** 2, rel=1e-5)
        rewards.append(r)
    assert np.argmax(rewards) == 6  # d = 0.35 is the step closest to d_s = 1/3


def test_horizon_truncation_and_success_on_last_step():
    env = FlexibleExtractionEnv("S", horizon=12)
    env.reset(seed=3)
    for t in range(12):
        a = np.array([1.0, 0.0, 0.0]) if t < 7 else np.zeros(3)
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        if t < 11:
            assert not term and not trunc and "success" not in info
    assert trunc and not term and info["success"] is True and info["is_success"] is True


def test_success_thresholds():
    env = FlexibleExtractionEnv("S", horizon=8, start_offset=0.0)
    # too short: d = 0.20 < d_s - 0.10
    env.reset(seed=0)
    for t in range(8):
        *_, info = env.step(np.array([1.0 if t < 4 else 0.0, 0, 0], dtype=np.float32))
    assert info["distance"] == pytest.approx(0.2) and info["success"] is False
    # 20 degrees off: direction fails, position fine
    env.reset(seed=0)
    a = np.array([np.cos(np.radians(20)), np.sin(np.radians(20)), 0.0]) * 1.0
    for t in range(8):
        *_, info = env.step((a if t < 7 else 0 * a).astype(np.float32))
    assert abs(info["distance"] - EXTRACTION_DISTANCE) < 0.1 and info["theta_deg"] == pytest.approx(20, abs=1e-4)
    assert info["success"] is False
    # the same path passes with a 25-degree threshold
    env25 = FlexibleExtractionEnv("S", horizon=8, start_offset=0.0, success_angle_deg=25)
    env25.reset(seed=0)
    for t in range(8):
        *_, info = env25.step((a if t < 7 else 0 * a).astype(np.float32))
    assert info["success"] is True


def test_optional_terminations():
    env = FlexibleExtractionEnv("S", terminate_on_success=True)
    env.reset(seed=0)
    for t in range(50):
        *_, term, trunc, info = env.step(np.array([1.0, 0, 0], dtype=np.float32))
        if term:
            break
    assert term and info["success"] and t == 4  # d = 0.25 is inside the window
    env = FlexibleExtractionEnv("S", force_limit=30.0)
    env.reset(seed=0)
    for t in range(50):
        *_, term, trunc, info = env.step(np.array([1.0, 0, 0], dtype=np.float32))
        if term:
            break
    # the episode ends at the last safe state: the tick that would cross the limit is not taken
    assert term and info["success"] is False and info["damaged"] and 30.0 - 200 * 0.005 < info["force"] <= 30.0


def test_same_seed_same_episode_and_reset_options():
    env = FlexibleExtractionEnv("OO", force_noise_std=1.0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (50, 3)).astype(np.float32)
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=42)
        trace = [obs]
        for a in actions:
            trace.append(env.step(a)[0])
        runs.append((np.array(trace), info["k"], info["phi_deg"]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1:] == runs[1][1:]
    other = env.reset(seed=43)[1]
    assert (other["k"], other["phi_deg"]) != runs[0][1:]
    obs, info = env.reset(seed=1, options={"k": 321.0, "phi_deg": 12.0, "offset": [0, 0, 0]})
    assert (info["k"], info["phi_deg"]) == (321.0, 12.0) and np.all(obs == 0)
    with pytest.raises(ValueError, match="unknown key 'kk'"):
        env.reset(options={"kk": 1})


def test_noise_changes_sensed_force_only():
    env = FlexibleExtractionEnv("S", force_noise_std=2.0, start_offset=0.0)
    env.reset(seed=0)
    diffs = []
    for _ in range(30):
        obs, r, *_, info = env.step(np.array([0.3, 0.0, 0.0], dtype=np.float32))
        diffs.append(obs[3] - info["force"])
        assert obs[3] == pytest.approx(info["sensed_force"], rel=1e-6)
    assert np.std(diffs) > 0.5


def test_bad_settings_are_refused_by_name():
    with pytest.raises(ValueError, match=r"^horizon: 0 is out of range; allowed: \[1, 10,000\]"):
        FlexibleExtractionEnv("S", horizon=0)
    with pytest.raises(ValueError, match="^max_step"):
        FlexibleExtractionEnv("S", max_step=-1)
    with pytest.raises(TypeError, match="^horizn: not a task setting"):
        FlexibleExtractionEnv("S", horizn=5)
    with pytest.raises(ValueError, match="^success_angle_deg"):
        FlexibleExtractionEnv("S", success_angle_deg=0)
    with pytest.raises(flexdisassembly.ScenarioError, match="^k:"):
        FlexibleExtractionEnv("k=-1,phi=0")


def test_render_rgb_array():
    env = FlexibleExtractionEnv("S", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([1.0, 0.0, 0.0], dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # not a blank image


# ----------------------------------------------------------------------------- vector env
@pytest.mark.parametrize(
    "settings",
    [
        {"scenario": "OO"},
        {"scenario": "k=200:700,phi=-90:90", "force_noise_std": 0.7, "terminate_on_success": True, "horizon": 20},
        {"scenario": "UU", "force_limit": 150.0, "reward": "fixed", "r_min": "workspace"},
    ],
)
def test_vector_env_equals_single_envs(settings):
    n = 6
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **settings)
    assert isinstance(vec, FlexibleExtractionVectorEnv)
    ref = SyncVectorEnv([lambda: FlexibleExtractionEnv(**settings) for _ in range(n)])
    o1, i1 = vec.reset(seed=7)
    o2, i2 = ref.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(1)
    for t in range(130):  # several episodes, autoresets included
        a = rng.uniform(-1.5, 1.5, (n, 3)).astype(np.float32)
        r1, r2 = vec.step(a), ref.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        assert sorted(r1[4]) == sorted(r2[4])
        for key in r2[4]:
            np.testing.assert_allclose(np.asarray(r1[4][key], dtype=float), np.asarray(r2[4][key], dtype=float), rtol=0, atol=1e-9, err_msg=key)


def test_vector_env_reset_mask_and_errors():
    vec = FlexibleExtractionVectorEnv(4, "OO")
    vec.reset(seed=0)
    mask = np.array([True, False, False, True])
    obs, info = vec.reset(options={"reset_mask": mask})
    assert np.array_equal(info["_k"], mask)
    with pytest.raises(ValueError, match="actions"):
        vec.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="num_envs"):
        FlexibleExtractionVectorEnv(0)
