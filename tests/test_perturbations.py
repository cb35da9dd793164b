"""Every sim-gap perturbation against its closed form, and the three envs agreeing on it."""

import math

import numpy as np
import pytest

from flexdisassembly.envs.extraction import FlexibleExtractionEnv
from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv
from flexdisassembly.physics.force import force_components
from flexdisassembly.physics.perturbations import (
    LEVEL_FIELDS,
    Levels,
    draw_levels,
    element_force,
    quantize,
    sensor_start,
    sensor_step,
)
from flexdisassembly.task import TaskConfig

D_S = 1.0 / 3.0


def levels(n=1, **kw):
    base = dict(noise_std=0.0, bias=0.0, drift_std=0.0, lag=0.0, delay=0, quantum=0.0, friction=0.0,
                hardening=0.0, hysteresis=0.0, gain=1.0, motion=0.0)
    base.update(kw)
    return Levels(*(np.full(n, v, dtype=np.int64 if k == "delay" else np.float64) for k, v in base.items()))


def readings(forces, lv, depth=1, noise=None, drift=None, moved=None):
    """The sensor's readings of a sequence of true forces (one episode)."""
    state = sensor_start((1,), depth, np)
    out = []
    for t, f in enumerate(forces):
        n = 0.0 if noise is None else np.array([noise[t]])
        m = 0.0 if drift is None else np.array([drift[t]])
        s = 0.0 if moved is None else np.array([moved[t]])
        r, state = sensor_step(state, np.array([f]), lv, n, m, s)
        out.append(float(r[0]))
    return np.array(out)


@pytest.mark.parametrize("lag", [0.0, 0.3, 0.8])
def test_lag_step_response(lag):
    t = np.arange(20)
    got = readings(np.full(20, 10.0), levels(lag=lag))
    np.testing.assert_allclose(got, 10.0 * (1.0 - lag ** (t + 1)), rtol=1e-12)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_delay_shifts_by_whole_steps(delay):
    forces = np.arange(1.0, 11.0)
    got = readings(forces, levels(delay=delay), depth=4)
    want = np.concatenate([np.zeros(delay), forces[: len(forces) - delay]])
    np.testing.assert_array_equal(got, want)


def test_quantisation_rounds_to_the_nearest_multiple():
    np.testing.assert_allclose(quantize(np.array([0.0, 0.24, 0.26, 1.74, 3.0]), 0.5), [0.0, 0.0, 0.5, 1.5, 3.0])
    np.testing.assert_array_equal(quantize(np.array([0.123]), 0.0), [0.123])
    got = readings(np.linspace(0.0, 7.0, 15), levels(quantum=2.0))
    np.testing.assert_allclose(got, 2.0 * np.round(np.linspace(0.0, 7.0, 15) / 2.0))


def test_drift_is_a_random_walk_and_noise_is_white():
    rng = np.random.default_rng(0)
    m, n = rng.standard_normal(30), rng.standard_normal(30)
    got = readings(np.full(30, 100.0), levels(drift_std=0.2, noise_std=0.5), noise=n, drift=m)
    np.testing.assert_allclose(got, 100.0 + 0.2 * np.cumsum(m) + 0.5 * n, rtol=1e-12)


@pytest.mark.parametrize("lag", [0.0, 0.5])
def test_motion_offset_is_gain_times_the_step_after_the_lag(lag):
    """``max(y_t + g s_t, 0)``: the offset follows the step's move at once (it is the
    sensor's reaction to the motion, not a force the lag filters)."""
    forces = np.linspace(0.0, 20.0, 12)
    moved = np.abs(np.sin(np.arange(12))) * 0.05
    got = readings(forces, levels(lag=lag, motion=-40.0), moved=moved)
    lagged = readings(forces, levels(lag=lag))
    np.testing.assert_allclose(got, np.maximum(lagged - 40.0 * moved, 0.0), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("backend", ["single", "vector", "jax"])
def test_motion_offset_in_every_env(backend):
    """Pull 5 cm along p of k = 100 (F = 5 N), then hold: the reading is ``5 - 40 * 0.05 = 3`` N
    after the pull, 5 N while held, and 0 at the reset (no move yet)."""
    task = dict(force_motion_gain=-40.0)
    pull, rest = np.array([1.0, 0.0, 0.0]), np.zeros(3)
    if backend == "jax":
        jax = pytest.importorskip("jax")
        from flexdisassembly.envs.jax_env import JaxExtractionEnv

        env = JaxExtractionEnv("k=100,phi=0", **task)
        obs, st = env.reset_to(100.0, 0.0, np.zeros(3))
        step = jax.jit(env.step)
        got = [float(obs[3])]
        for a in (pull, rest):
            obs, st, *_ = step(st, a)
            got.append(float(obs[3]))
    else:
        n = 1 if backend == "single" else 4
        env = FlexibleExtractionEnv("k=100,phi=0", **task) if n == 1 else \
            FlexibleExtractionVectorEnv(n, "k=100,phi=0", **task)
        _, info = env.reset(seed=0, options={"offset": [0.0, 0.0, 0.0]})
        got = [float(np.ravel(info["sensed_force"])[0])]
        for a in (pull, rest):
            info = env.step(a if n == 1 else np.tile(a, (n, 1)))[4]
            got.append(float(np.ravel(info["sensed_force"])[-1]))
    np.testing.assert_allclose(got, [0.0, 3.0, 5.0], atol=1e-5)


def test_reading_is_clipped_at_zero():
    assert readings([1.0], levels(bias=-5.0))[0] == 0.0


def test_draw_levels_in_ranges_and_bias_scaled():
    ranges = {name: (0.0, 0.0) for name in LEVEL_FIELDS}
    ranges.update(force_lag=(0.2, 0.6), force_delay=(1, 3), tracking_gain=(1.0, 1.0), force_bias_std=(2.0, 2.0),
                  force_motion_gain=(-60.0, -20.0))
    u = np.random.default_rng(1).random((2000, len(LEVEL_FIELDS)))
    normal = np.random.default_rng(2).standard_normal(2000)
    lv = draw_levels(ranges, u, normal)
    np.testing.assert_allclose(lv.lag, 0.2 + 0.4 * u[:, LEVEL_FIELDS.index("force_lag")])
    assert set(np.unique(lv.delay)) == {1, 2, 3}
    np.testing.assert_allclose(lv.bias, 2.0 * normal)
    assert np.all(lv.gain == 1.0)
    np.testing.assert_allclose(lv.motion, -60.0 + 40.0 * u[:, LEVEL_FIELDS.index("force_motion_gain")])


def test_friction_adds_exactly_c():
    rng = np.random.default_rng(3)
    e = rng.uniform(-0.4, 0.4, (100, 3))
    e[0] = 0.0
    args = (e[:, 0], e[:, 1], e[:, 2], 0.6, 0.8, 0.0, 250.0, 5.0)
    plain = force_components(*args).total
    got = element_force(*args, levels(100, friction=3.0), np.zeros(100), D_S).total
    np.testing.assert_allclose(got - plain, np.where(np.arange(100) == 0, 0.0, 3.0), atol=1e-12)


@pytest.mark.parametrize("h", [-0.5, 0.0, 2.0])
def test_stiffness_hardening_along_p(h):
    d = np.linspace(0.01, 0.5, 20)
    got = element_force(d, 0 * d, 0 * d, 1.0, 0.0, 0.0, 100.0, 5.0, levels(20, hardening=h), np.zeros(20), D_S).total
    np.testing.assert_allclose(got, 100.0 * (1.0 + h * d / D_S) * d, rtol=1e-12)


def test_hysteresis_only_when_unloading():
    d = np.array([0.2, 0.2])
    lv = levels(2, hysteresis=0.25)
    got = element_force(d, 0 * d, 0 * d, 1.0, 0.0, 0.0, 100.0, 5.0, lv, np.array([0.1, 0.3]), D_S).total
    np.testing.assert_allclose(got, [20.0, 0.75 * 20.0])


def test_tracking_gain_scales_the_move():
    env = FlexibleExtractionEnv("k=100,phi=0", tracking_gain=0.6)
    env.reset(seed=0, options={"offset": [0.0, 0.0, 0.0]})
    _, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0]))
    assert info["distance"] == pytest.approx(0.6 * 0.05, rel=1e-12)


def hold(n=200, steps=5, **task):
    """Sensed minus true force of ``n`` episodes held still at 0.1 m along p (F = 10 N)."""
    env = FlexibleExtractionVectorEnv(n, "k=100,phi=0", **task)
    _, info = env.reset(seed=7, options={"offset": [0.1, 0.0, 0.0]})
    diffs = [info["sensed_force"] - info["force"]]
    for _ in range(steps):
        _, _, _, _, info = env.step(np.zeros((n, 3)))
        diffs.append(info["sensed_force"] - info["force"])
    return np.array(diffs)


def test_bias_constant_within_an_episode_and_varies_across():
    diffs = hold(force_bias_std=1.0)
    np.testing.assert_allclose(diffs, np.broadcast_to(diffs[0], diffs.shape), atol=1e-12)
    assert 0.85 < diffs[0].std() < 1.15  # N(0, 1) over 200 episodes


def test_perturbed_task_meets_the_clean_tasks_elements():
    clean = FlexibleExtractionVectorEnv(8, "UU")
    pert = FlexibleExtractionVectorEnv(8, "UU", force_bias_std=1.0, force_lag=[0.0, 0.5], friction_force=2.0)
    _, a = clean.reset(seed=11)
    _, b = pert.reset(seed=11)
    np.testing.assert_array_equal(a["k"], b["k"])
    np.testing.assert_array_equal(a["phi_deg"], b["phi_deg"])


def test_force_limit_uses_the_true_force():
    """A 50 N sensor bias reads over a 32 N limit at once; only the true force (k d, 5 N a
    pull along p) ends the episode: at the 7th pull, which would reach 35 N, and the end
    effector stops at the last tick within the limit."""
    env = FlexibleExtractionVectorEnv(64, "k=100,phi=0", force_bias_std=50.0, force_limit=32.0)
    env.reset(seed=0, options={"offset": [0.0, 0.0, 0.0]})
    for step in range(1, 8):
        _, _, term, _, info = env.step(np.tile([1.0, 0.0, 0.0], (64, 1)))
        assert (info["force"] <= 32.0).all()  # the true force never crosses the limit
        if step == 1:
            assert (info["sensed_force"] > 32.0).any()  # while the biased reading already does
        np.testing.assert_array_equal(term, np.full(64, step == 7))


def test_single_and_vector_env_agree():
    kw = dict(force_noise_std=[0.0, 1.0], force_bias_std=0.5, force_drift_std=0.1, force_lag=[0.0, 0.5],
              force_delay=[0, 2], force_quantum=0.1, friction_force=1.0, stiffness_hardening=0.5, hysteresis=0.3,
              tracking_gain=[0.8, 1.0], force_motion_gain=[-60.0, -20.0])
    vec = FlexibleExtractionVectorEnv(3, "UU", **kw)
    vo, _ = vec.reset(seed=3)
    singles = [FlexibleExtractionEnv("UU", **kw) for _ in range(3)]
    so = [e.reset(seed=3 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(np.array(so), vo)
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.uniform(-1, 1, (3, 3))
        vo, vr, *_ = vec.step(a)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(a[i])
            np.testing.assert_array_equal(o, vo[i])
            assert r == pytest.approx(vr[i], abs=1e-12)


def test_numpy_and_jax_agree():
    jax = pytest.importorskip("jax")
    import jax.numpy as jnp

    from flexdisassembly.envs.jax_env import JaxExtractionEnv

    kw = dict(force_noise_std=[0.0, 1.0], force_bias_std=0.5, force_drift_std=0.1, force_lag=[0.0, 0.5],
              force_delay=[0, 2], friction_force=1.0, stiffness_hardening=0.5, hysteresis=0.3, tracking_gain=[0.8, 1.0],
              force_motion_gain=[-60.0, -20.0])
    env = FlexibleExtractionEnv("UU", **kw)
    obs, _ = env.reset(seed=5)
    pert = env._pert
    lv = Levels(*(np.asarray(x[0]) for x in pert.levels))
    jenv = JaxExtractionEnv("UU", **kw)
    jobs, js = jenv.reset_to(env._k, env._phi_deg, obs[:3], np.array(env._noise), None, lv, pert.drift[0])
    np.testing.assert_allclose(np.asarray(jobs), obs, rtol=1e-5, atol=1e-6)
    step = jax.jit(jenv.step)
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = rng.uniform(-1, 1, 3)
        obs, r, *_ = env.step(a)
        jobs, js, jr, *_ = step(js, jnp.asarray(a, jnp.float32))
        np.testing.assert_allclose(np.asarray(jobs), obs, rtol=2e-5, atol=1e-5)
        assert float(jr) == pytest.approx(r, abs=1e-4)


def test_jax_draws_levels_per_episode():
    jax = pytest.importorskip("jax")
    from flexdisassembly.envs.jax_env import JaxExtractionEnv

    jenv = JaxExtractionEnv("UU", force_lag=[0.1, 0.4], force_bias_std=1.0)
    clean = JaxExtractionEnv("UU")
    keys = jax.random.split(jax.random.PRNGKey(0), 256)
    _, st = jax.vmap(jenv.reset)(keys)
    _, cst = jax.vmap(clean.reset)(keys)
    lag = np.asarray(st.pert.lag)
    assert lag.min() >= 0.1 and lag.max() <= 0.4 and lag.std() > 0.05
    assert 0.8 < np.asarray(st.pert.bias).std() < 1.2
    np.testing.assert_array_equal(np.asarray(st.k), np.asarray(cst.k))  # the same elements as the clean task


@pytest.mark.parametrize("field, value", [
    ("force_lag", 1.0), ("force_lag", [0.5, 0.2]), ("force_delay", 1.5), ("force_delay", 51), ("hysteresis", -0.1),
    ("stiffness_hardening", -0.7), ("tracking_gain", 0.0), ("force_quantum", math.inf), ("friction_force", [0, 1, 2]),
    ("force_noise_std", True), ("force_motion_gain", 1001.0), ("force_motion_gain", [-20.0, -60.0]),
])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}: must be"):
        TaskConfig(**{field: value})


def test_clean_config_dict_unchanged_and_ranges_round_trip():
    assert set(TaskConfig().to_dict()) == {
        "horizon", "max_step", "workspace_radius", "start_offset", "constraint_force", "force_noise_std",
        "extraction_distance", "success_distance_tol", "success_angle_deg", "terminate_on_success", "force_limit",
        "reward", "r_min", "beta", "k_ref"}
    cfg = TaskConfig(force_noise_std=[0.0, 2.0], force_delay=[0, 2], friction_force=1.0)
    assert cfg.to_dict()["force_noise_std"] == [0.0, 2.0]
    assert TaskConfig(**cfg.to_dict()) == cfg
    assert cfg.perturbed and not TaskConfig(force_noise_std=0.5).perturbed


def test_mujoco_sensor_delay_and_refused_force_law():
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    with pytest.raises(ValueError, match="^friction_force, .*not on the MuJoCo robot"):
        FlexibleExtractionMujocoEnv("S", friction_force=1.0)
    sensed = []
    for task in ({}, {"force_delay": 1}):
        env = FlexibleExtractionMujocoEnv("k=300,phi=0", **task)
        _, info = env.reset(seed=0)
        row = [info["sensed_force"]]
        for _ in range(3):
            row.append(env.step(np.array([1.0, 0.0, 0.0]))[4]["sensed_force"])
        sensed.append(row)
        env.close()
    assert sensed[1] == pytest.approx([0.0] + sensed[0][:-1], abs=1e-9)


def test_evaluate_takes_the_task_options(tmp_path, capsys):
    import json

    from flexdisassembly.cli.main import main

    out = {}
    for name, extra in (("clean", []), ("lagged", ["--force-lag", "0.6", "--force-noise", "0:2"])):
        path = tmp_path / f"{name}.json"
        assert main(["evaluate", "pretrained:universal", "--test", "k=100,phi=30", "--episodes", "20",
                     "--json", str(path)] + extra) == 0
        out[name] = json.loads(path.read_text())
    assert out["lagged"]["task"] == {"force_lag": 0.6, "force_noise_std": [0.0, 2.0]}
    metrics = [next(iter(next(iter(o["runs"].values())).values())) for o in (out["clean"], out["lagged"])]
    assert metrics[0]["mean_reward"] != metrics[1]["mean_reward"]  # the settings took effect
    with pytest.raises(SystemExit):
        main(["evaluate", "pretrained:universal", "--force-lag", "1.5"])
    assert "force_lag: must be a number in [0, 1)" in capsys.readouterr().err


def test_robust_training_on_the_jax_backend(tmp_path):
    """The shipped ppo_robust run config trains on the compiled path (tiny budget); its
    training env draws the perturbations, its evaluation task is the clean one."""
    pytest.importorskip("jax")
    import dataclasses

    from flexdisassembly.agents import RunConfig, load_run_policy
    from flexdisassembly.agents.jax_backend import train_seeds
    from flexdisassembly.agents.jax_backend.trainer import make_agent
    from flexdisassembly.agents.run_config import agent_config_path
    from flexdisassembly.evaluation.runs import evaluation_config

    rc = dataclasses.replace(RunConfig.load(agent_config_path("ppo_robust")), steps=2_048)
    assert rc.task.level_range("force_lag") == (0.0, 0.5)
    env = make_agent(rc).env.env  # the JAX env under the agent's features
    assert env.config.perturbed and env.config.noise_max == 2.0
    train_seeds([rc], [tmp_path / "robust"])
    assert load_run_policy(tmp_path / "robust") is not None
    assert not evaluation_config(RunConfig.load(tmp_path / "robust")).perturbed


def test_mujoco_motion_offset_follows_the_arms_travel():
    """On the robot the motion term uses the TCP's actual travel in the step (on top of
    what the arm's own F/T reading already holds)."""
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    runs = []
    for task in ({}, {"force_motion_gain": -40.0}):
        env = FlexibleExtractionMujocoEnv("k=300,phi=0", **task)
        obs, info = env.reset(seed=0)
        row = [(obs[:3].copy(), info["sensed_force"])]
        for _ in range(3):
            obs, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0]))
            row.append((obs[:3].copy(), info["sensed_force"]))
        runs.append(row)
        env.close()
    for (e0, _), (e1, clean), (_, moved) in zip(runs[0][:-1], runs[0][1:], runs[1][1:]):
        assert moved == pytest.approx(clean - 40.0 * np.linalg.norm(e1 - e0), abs=1e-4)
    assert runs[1][0][1] == pytest.approx(runs[0][0][1], abs=1e-9)  # no move at the reset
