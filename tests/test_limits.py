"""Hostile and absurd inputs (issue 21): each one is one line naming the field and the
allowed range, before anything is allocated, opened or simulated; and the physical
ranges the task admits."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from flexdisassembly.cli.main import main as cli


def one_line_error(argv, capsys, tmp_path) -> str:
    """Run ``flexdis ARGV`` in ``tmp_path``: it must fail with exit 2 and one stderr line
    (no traceback) and leave ``tmp_path`` empty (nothing written before the refusal)."""
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        try:
            rc = cli(argv)
        except SystemExit as exc:  # argparse
            rc = exc.code
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert err and "Traceback" not in "\n".join(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    return err[-1]


TRAIN = ["train", "--algo", "ppo", "--steps", "64"]
CASES = [
    (["baseline", "deg45", "--episodes", "1000000000"], "--episodes: 1,000,000,000 is out of range; allowed: [1, 1,000,000]"),
    (["baseline", "deg45", "--horizon", "1000000000"], "--horizon: 1,000,000,000 is out of range; allowed: [1, 10,000]"),
    (["baseline", "deg45", "--episodes", "100000", "--horizon", "1000"],
     "episodes: 100,000 episodes of horizon 1,000 keep 100,100,000 steps of traces; "
     "allowed: episodes * (horizon + 1) <= 20,000,000"),
    (["evaluate", "pretrained:universal", "--episodes", "1000000000"], "--episodes: 1,000,000,000 is out of range"),
    (["ros2", "demo", "--episodes", "2000000"], "--episodes: 2,000,000 is out of range; allowed: [1, 1,000,000]"),
    (["baseline", "deg45", "--seed", "1180591620717411303424"],
     "--seed: 1,180,591,620,717,411,303,424 is out of range; allowed: [0, 1,073,741,824]"),
    (TRAIN + ["--seed", "1180591620717411303424", "--out", "r"], "--seed: 1,180,591,620,717,411,303,424 is out of range"),
    (TRAIN + ["--set", "net_arch=[100000000,100000000]", "--out", "r"],
     "hyperparameters: net_arch must have at most 8 layers of at most 4,096 units, got [100000000, 100000000]"),
    (TRAIN + ["--set", "n_envs=100000", "--out", "r"], "hyperparameters: n_envs must be an integer in [1, 256], got 100000"),
    (TRAIN + ["--out", ""], "--out: is empty; allowed: a file or folder path"),
    (["fields", "--k", "inf", "--out", "figs"], "--k: inf is out of range; allowed: (0, 1500] N/m"),
    (["fields", "--k", "nan", "--out", "figs"], "--k: nan is out of range; allowed: (0, 1500] N/m"),
    (["reproduce", "table2", "--algos", "", "--steps", "64", "--out", "r"],
     "--algos: '' has an empty name; allowed: a comma-separated subset of sac,ddpg,ppo"),
    (["reproduce", "table2", "--algos", "ppo,trpo", "--out", "r"], "--algos: unknown name 'trpo'; allowed: sac, ddpg, ppo"),
    (["bench", "training", "--algo", "ppo", "--backends", "", "--steps", "64"],
     "--backends: '' has an empty name; allowed: a comma-separated subset of jax,sb3"),
    (["render", "ideal", "--sim", "analytic", "--width", "0", "--out", "a.gif"], "--width: 0 is out of range; allowed: [16, 4,096]"),
    (["render", "ideal", "--sim", "mujoco", "--height", "0", "--out", "a.gif"], "--height: 0 is out of range; allowed: [16, 4,096]"),
    (["baseline", "ideal", "--scenario", "k=100000,phi=45"], "k: 100000 is out of range; allowed: k in (0, 1500] (N/m)"),
    (["baseline", "ideal", "--sim", "mujoco", "--scenario", "k=5000,phi=45"], "k: 5000 is out of range"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(c[0])[:70] for c in CASES])
def test_hostile_option_is_one_line_naming_the_field(argv, message, capsys, tmp_path):
    assert message in one_line_error(argv, capsys, tmp_path)


def test_caps_are_checked_before_any_file_is_opened(capsys, tmp_path):
    line = one_line_error(["train", "--algo", "sac", "--set", "buffer_size=1000000000000", "--out", "r"], capsys, tmp_path)
    assert "buffer_size must be an integer in [1, 10,000,000]" in line


def test_run_yaml_horizon_and_seed_are_capped():
    from flexdisassembly.agents import RunConfig

    with pytest.raises(ValueError, match=r"^horizon: 1,000,000,000 is out of range; allowed: \[1, 10,000\]$"):
        RunConfig(algo="ppo", task={"horizon": 10**9})
    with pytest.raises(ValueError, match=r"^seed: .* is out of range; allowed: \[0, 1,073,741,824\]$"):
        RunConfig(algo="ppo", seed=2**70)


def test_rollout_refuses_episodes_it_cannot_hold():
    from flexdisassembly.baselines import make_controller
    from flexdisassembly.evaluation.rollout import rollout
    from flexdisassembly.task import TaskConfig

    with pytest.raises(ValueError, match=r"^episodes: 1,000,000,000 is out of range"):
        rollout(make_controller("ideal", TaskConfig()), "SS", 10**9)


# -- admitted physical ranges ------------------------------------------------------------------
def test_k_is_admitted_up_to_the_documented_1500():
    from flexdisassembly import scenarios

    assert scenarios.K_MAX == 1500.0
    for text in scenarios.SCENARIO_SETS["heldout"]:  # the documented range is admitted, edges included
        assert scenarios.parse(text).k_max <= scenarios.K_MAX
    for bad in ("k=1500.5,phi=0", "k=1e5,phi=45", "k=10:2000,phi=0"):
        with pytest.raises(scenarios.ScenarioError, match=r"allowed: k in \(0, 1500\] \(N/m\)"):
            scenarios.parse(bad)


@pytest.mark.parametrize("options, message", [
    ({"offset": [math.nan, 0, 0]}, r"offset must be 3 finite numbers with \|offset\| <= 0.5 m"),
    ({"offset": [1, 1, 1]}, r"offset must be 3 finite numbers with \|offset\| <= 0.5 m"),
    ({"offset": [0, 0]}, r"offset must be numbers of shape \(3,\)"),
    ({"k": 1e5}, r"k must be in \(0, 1500\] \(N/m\)"),
    ({"k": math.nan}, r"k must be in \(0, 1500\] \(N/m\)"),
    ({"phi_deg": 120}, r"phi_deg must be in \[-90, 90\] \(deg\)"),
    ({"speed": 1}, r"unknown key 'speed'; allowed: k, offset, phi_deg"),
])
def test_reset_options_outside_the_task_are_refused(options, message):
    from flexdisassembly.envs import FlexibleExtractionEnv
    from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

    for env in (FlexibleExtractionEnv("SS"), FlexibleExtractionVectorEnv(3, "SS")):
        with pytest.raises(ValueError, match="^reset options: " + message):
            env.reset(seed=0, options=options)
    obs, _ = FlexibleExtractionEnv("SS").reset(seed=0, options={"offset": [0.1, 0.0, 0.0], "k": 1500})
    assert np.isfinite(obs).all() and obs[0] == pytest.approx(0.1)


def test_render_width_takes_effect_on_the_analytic_sim():
    from flexdisassembly.envs import FlexibleExtractionEnv

    env = FlexibleExtractionEnv("SS", render_mode="rgb_array")
    env.render_size = (200, 120)
    env.reset(seed=0)
    assert env.render().shape == (120, 200, 3)


def test_an_unstable_mujoco_simulation_stops_with_an_error():
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    from flexdisassembly.robot.runtime import ElementPull, UnstableSimulationError

    env = FlexibleExtractionMujocoEnv("k=1500,phi=45")
    env.reset(seed=0)
    el = env.arm.element  # an element far stiffer than the task admits, put in by hand
    env.arm.element = ElementPull(el.origin, el.p, 1e5, el.a)
    with pytest.raises(UnstableSimulationError, match=r"^simulation: unstable at t = .*QACC"):
        for _ in range(10):
            env.step(np.array([1.0, 1.0, 0.0]))
    obs, _ = env.reset(seed=1)  # a new episode is physics again
    for _ in range(5):
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0]))
    assert np.isfinite(obs).all()


# -- errors that name the cause -------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ("k = [1, 2\n", r"^scenario: '.*bad\.toml' is not valid TOML \(.+\)$"),
    ("k = = 3\n", r"^scenario: '.*bad\.toml' is not valid TOML \(.+line 1.*\)$"),
])
def test_a_bad_toml_scenario_says_what_is_wrong(text, message, tmp_path):
    from flexdisassembly import scenarios

    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(scenarios.ScenarioError, match=message):
        scenarios.parse(str(tmp_path / "bad.toml"))
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00k")
    with pytest.raises(scenarios.ScenarioError, match="is not a text"):
        scenarios.parse(str(tmp_path / "bin.toml"))


def _policy_file(path, w0, mean):
    np.savez(path, algo=np.asarray("ppo"), activation=np.asarray("tanh"), squash=np.asarray("clip"),
             normalize_observations=np.asarray(False), obs_mean=np.zeros(mean), obs_var=np.ones(mean),
             **{"actor/0/w": np.zeros(w0), "actor/0/b": np.zeros(w0[1])})
    return path


@pytest.mark.parametrize("w0, mean, message", [
    ((7, 3), 7, r"'obs_mean' must be real numbers of shape \(5,\), got dtype float64, shape \(7,\)"),
    ((7, 3), 5, r"expected actor/0/w of shape \(5, n\)"),
])
def test_a_wrong_shape_policy_says_which_shape_it_expected(w0, mean, message, tmp_path):
    from flexdisassembly.agents.policy_file import load_npz_policy

    with pytest.raises(ValueError, match=message):
        load_npz_policy(_policy_file(tmp_path / "policy.npz", w0, mean))


# -- force limits that hold ----------------------------------------------------------------------
@pytest.mark.parametrize("limit", [150.0, 50.0])
def test_force_limit_holds_on_the_analytic_sims(limit):
    """The issue's case: deg45 on k=1500,phi=-85 peaked at 166.6 N (150 N) and 66.3 N (50 N)."""
    from flexdisassembly.baselines import make_controller
    from flexdisassembly.evaluation.metrics import damaged
    from flexdisassembly.evaluation.rollout import rollout
    from flexdisassembly.task import TaskConfig

    cfg = TaskConfig(force_limit=limit)
    vec = rollout(make_controller("deg45", cfg), "k=1500,phi=-85", 20, seed=1_000_000, config=cfg)
    single = rollout(make_controller("deg45", cfg), "k=1500,phi=-85", 3, seed=1_000_000, config=cfg,
                     make_env=lambda s, **kw: __import__("flexdisassembly.envs", fromlist=["x"]).FlexibleExtractionEnv(s, **kw))
    for ro in (vec, single):
        assert ro.force.max() <= limit  # every state of every episode
        assert damaged(ro).all() and not ro.success.any()  # and each one ended by the limit
        assert ro.force.max() > limit - 0.1 * limit  # it stopped near the limit, not far before it
    np.testing.assert_allclose(single.force, vec.force[:3])


def test_force_limit_holds_on_the_jax_env():
    pytest.importorskip("jax")
    import jax

    from flexdisassembly.envs.jax_env import JaxExtractionEnv

    env = JaxExtractionEnv("k=1500,phi=-85", force_limit=50.0)
    obs, state = env.reset(jax.random.PRNGKey(0))
    step = jax.jit(env.step)
    peak, ended = float(obs[3]), False
    for _ in range(20):  # 45 deg off p, outward: the force grows by ~60 N per full step
        obs, state, _, term, trunc, info = step(state, np.array([0.3, -0.9, 0.0], np.float32))
        peak = max(peak, float(info.force))
        if bool(term):
            ended = True
            break
    assert ended and 40.0 < peak <= 50.0


def _tick_forces(env) -> list[float]:
    """Every 20 ms tick's element force on the MuJoCo arm (the physical peak, not only
    the one the step observes)."""
    forces, apply = [], env.arm.apply_element_force

    def recorded() -> float:
        forces.append(apply())
        return forces[-1]

    env.arm.apply_element_force = recorded
    return forces


@pytest.mark.parametrize("controller, scenario", [("force_feedback", "k=1500,phi=-85"), ("deg45", "k=1500,phi=10")])
def test_force_limit_holds_on_the_robot(controller, scenario):
    """The issue's case: force_feedback on the robot at 150 N reached 178.0 N."""
    pytest.importorskip("mujoco")
    from flexdisassembly.baselines import make_controller
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    from flexdisassembly.task import TaskConfig

    cfg = TaskConfig(force_limit=150.0)
    env = FlexibleExtractionMujocoEnv(scenario, **cfg.to_dict())
    forces = _tick_forces(env)
    policy = make_controller(controller, cfg)
    for seed in (1_000_000, 1_000_001):
        obs, info = env.reset(seed=seed)
        policy.reset(1)
        for _ in range(cfg.horizon):
            batch = {k: np.asarray([v]) for k, v in info.items() if np.isscalar(v)}
            obs, _, term, trunc, info = env.step(policy(obs[None], batch)[0])
            if term or trunc:
                break
        assert term and info["damaged"] and not info["success"]
    assert 75.0 < max(forces) <= 150.0  # stopped up to two ticks of growth before the limit


# -- the shield keeps a margin for what it cannot see ---------------------------------------------
SHIELD_TESTS = ("SS", "OO", "UO", "OU", "UU", "k=10,phi=0", "k=50,phi=-60", "k=150,phi=75", "k=300,phi=-90",
                "k=600,phi=90", "k=800,phi=45", "k=1200,phi=-45", "k=1500,phi=-85", "k=1500,phi=10", "k=1500,phi=60")


@pytest.mark.parametrize("controller", ["deg45", "estimate_line", "force_feedback"])
def test_the_shield_holds_with_a_noisy_sensor(controller):
    """The issue's case: deg45 behind a 150 N shield with 2 N sensor noise peaked at 177.6 N."""
    from flexdisassembly.baselines import make_controller
    from flexdisassembly.evaluation.rollout import rollout
    from flexdisassembly.safety import ForceShield, for_simulator
    from flexdisassembly.task import TaskConfig

    cfg = TaskConfig(force_noise_std=2.0)
    peaks = []
    for scenario in SHIELD_TESTS:
        shield = ForceShield(make_controller(controller, cfg), 150.0, cfg, margin=for_simulator("analytic", cfg))
        episodes = 100 if controller == "deg45" else 30
        peaks.append(rollout(shield, scenario, episodes, seed=1_000_000, config=cfg).force.max())  # the true force
    assert max(peaks) <= 150.0
    assert max(peaks) > 120.0  # the shield still lets the policy pull: it is not just holding still


@pytest.mark.parametrize("policy", ["estimate_line", "deg45", "pretrained:universal"])
def test_the_shield_holds_on_the_robot(policy):
    """The issue's case: behind a 150 N shield the robot reached 154.3 / 153.9 / 152.4 N."""
    pytest.importorskip("mujoco")
    from flexdisassembly.agents import load_run_policy
    from flexdisassembly.baselines import make_controller
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    from flexdisassembly.evaluation.rollout import rollout
    from flexdisassembly.safety import ForceShield, for_simulator
    from flexdisassembly.task import TaskConfig

    cfg = TaskConfig()
    envs: list[list[float]] = []

    def robot(scenario, **settings):
        env = FlexibleExtractionMujocoEnv(scenario, **settings)
        envs.append(_tick_forces(env))
        return env

    for scenario in ("UU", "UO", "k=800,phi=45"):
        inner = load_run_policy(policy) if policy.startswith("pretrained:") else make_controller(policy, cfg)
        shield = ForceShield(inner, 150.0, cfg, margin=for_simulator("mujoco", cfg))
        rollout(shield, scenario, 2, seed=1_000_000, config=cfg, make_env=robot)
    peak = max(max(f) for f in envs)  # every 20 ms tick of every episode
    assert 100.0 < peak <= 150.0, peak


# -- joint limits ----------------------------------------------------------------------------------
def test_full_scale_pull_keeps_every_joint_within_1_5_deg_of_its_limit():
    """The issue's case: a constant [1, 1, 1] on k=1500,phi=-90 pushed a joint 7.3 deg past its
    limit; docs/robot.md promises at most 1.5 deg. Checked at every 20 ms tick."""
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    env = FlexibleExtractionMujocoEnv("k=1500,phi=-90")
    arm = env.arm
    lo, hi = arm.joint_range[:, 0], arm.joint_range[:, 1]
    past, drive = [], arm._drive

    def checked(*args, **kwargs):
        drive(*args, **kwargs)
        q = arm.controller.joint_positions
        past.append(float(np.max(np.maximum(lo - q, q - hi))))

    arm._drive = checked
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        for _ in range(50):
            *_, term, trunc, info = env.step(np.ones(3))
            if term or trunc:
                break
    assert info["max_torque_ratio"] >= 0.99  # the element does out-pull the joints here
    assert math.degrees(max(past)) <= 1.5, math.degrees(max(past))
