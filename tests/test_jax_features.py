"""Memory features on the JAX backend: the jitted rollout computes the same features as
the numpy classes of the SB3 wrapper on the same trajectory, and a JAX run with
features evaluates through the numpy policy adapter."""

import numpy as np
import pytest

pytest.importorskip("jax")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from flexdisassembly.agents import RunConfig, load_run_policy  # noqa: E402
from flexdisassembly.observation.features import FeatureWrapper, make_features  # noqa: E402
from flexdisassembly.agents.jax_backend import train_seeds  # noqa: E402
from flexdisassembly.agents.jax_backend.feature_env import FeatureEnv, FeatureEnvState  # noqa: E402
from flexdisassembly.envs import FlexibleExtractionEnv  # noqa: E402
from flexdisassembly.envs.jax_env import JaxExtractionEnv  # noqa: E402
from flexdisassembly.evaluation import evaluate_policy  # noqa: E402

SPECS = [
    {"type": "local_history", "history": 4},
    {"type": "local_delta", "history": 6, "clock": False},
    {"type": "local_estimate", "history": 8, "round_actions": True},
    {"type": "local_residual", "history": 8, "freeze_step": 9},
    {"type": "local_residual", "history": 6, "freeze_step": 5, "residual_steps": 3, "residual_scale": 1.0},
]


@pytest.mark.parametrize("spec", SPECS, ids=[f"{s['type']}-{i}" for i, s in enumerate(SPECS)])
@pytest.mark.parametrize("k, phi", [(300.0, 20.0), (1200.0, -70.0)])
def test_jax_features_match_the_sb3_wrapper(spec, k, phi):
    offset = np.array([0.004, -0.003, 0.002])
    wrapped = FeatureWrapper(FlexibleExtractionEnv("S"), make_features(spec))
    x_np, _ = wrapped.reset(seed=0, options={"k": k, "phi_deg": phi, "offset": offset})

    fenv = FeatureEnv(JaxExtractionEnv("S"), make_features(spec))
    obs, es = fenv.env.reset_to(k, phi, offset)
    fs = fenv._start(obs)
    state = FeatureEnvState(es, fs)
    x_jax = fenv.observe(fs)
    step = jax.jit(fenv.step_autoreset)
    rng = np.random.default_rng(1)
    np.testing.assert_allclose(np.asarray(x_jax), x_np, atol=1e-4)
    for t in range(12):
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        a[0] = abs(a[0])  # mostly outwards, so the readings carry information
        x_np, *_ = wrapped.step(a)
        x_jax, state, *_ = step(jax.random.PRNGKey(t), state, jnp.asarray(a))
        np.testing.assert_allclose(np.asarray(x_jax), x_np, atol=2e-3, err_msg=f"step {t + 1}")
        np.testing.assert_allclose(float(state.feat.psi), float(wrapped.features.psi[0]), atol=np.radians(1.01))


def test_direction_estimate_finds_the_element():
    """Probing moves make the local_estimate heading the true direction, for any k."""
    for k, phi in [(10.0, -60.0), (1500.0, 85.0), (600.0, 0.0)]:
        feats = make_features({"type": "local_estimate"})
        env = FlexibleExtractionEnv("S")
        obs, _ = env.reset(seed=0, options={"k": k, "phi_deg": phi, "offset": np.zeros(3)})
        feats.reset(obs[None])
        for a in ([1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0]):
            obs, *_ = env.step(np.asarray(a, np.float32))
            feats.push(obs[None])
        assert abs(np.degrees(feats.psi[0]) - phi) <= 1.0, (k, phi, np.degrees(feats.psi[0]))


def test_jax_run_with_features_evaluates_through_numpy_policy(tmp_path):
    hp = {"features": {"type": "local_delta", "history": 4, "clock": False}, "force_noise_rel": 0.02}
    rcs = [RunConfig(algo="ppo", scenario="S", steps=4_096, seed=s, backend="jax", hyperparameters=hp) for s in (0, 1)]
    dirs = [tmp_path / f"seed_{s}" for s in (0, 1)]
    train_seeds(rcs, dirs, log_every=2_048)
    with np.load(dirs[0] / "policy.npz") as f:
        assert '"local_delta"' in str(f["features"])
        assert f["obs_mean"].shape == (make_features(hp["features"]).dim,)
    policy = load_run_policy(dirs[0])
    metrics, ro = evaluate_policy(policy, "S", 8)
    assert ro.episodes == 8 and np.isfinite(metrics["mean_reward"])


def test_bad_features_are_refused_by_name(tmp_path):
    """Refused where the run spec is built (parsed once), before anything trains or compiles."""
    with pytest.raises(ValueError, match="features: unknown type 'gru'"):
        RunConfig(algo="ppo", scenario="S", steps=2_048, backend="jax", hyperparameters={"features": {"type": "gru"}})


def test_a_shipped_config_name_works_where_a_config_path_does():
    from flexdisassembly.cli.cmd_train import resolve
    from flexdisassembly.cli.options import agent_config_arg
    from flexdisassembly.cli.main import build_parser

    rc = resolve(build_parser().parse_args(["train", "--config", "ppo_memory", "--backend", "jax", "--out", "x"]))
    assert rc.algo == "ppo" and rc.hyperparameters["features"]["type"] == "local_estimate"
    algo, hp = agent_config_arg("ppo=ppo_memory")
    assert algo == "ppo" and hp["features"]["type"] == "local_estimate"
    with pytest.raises(FileNotFoundError, match="shipped: .*ppo_memory"):
        resolve(build_parser().parse_args(["train", "--config", "ppo_nothing", "--out", "x"]))


def test_log_std_init_sets_the_starting_exploration():
    from flexdisassembly.agents.jax_backend.trainer import make_agent

    rc = RunConfig(algo="ppo", scenario="S", steps=2_048, backend="jax", hyperparameters={"log_std_init": -1.0})
    agent = make_agent(rc)
    state = agent.init(jax.random.PRNGKey(0))
    np.testing.assert_allclose(np.asarray(state.params["log_std"]), -1.0)


def test_force_shaping_penalises_only_the_excess_over_the_ideal_path():
    spec = {"type": "local_delta", "history": 4}
    plain = FeatureEnv(JaxExtractionEnv("S"), make_features(spec))
    shaped = FeatureEnv(JaxExtractionEnv("S"), make_features(spec), force_shaping=1.0)
    obs, es = plain.env.reset_to(200.0, 0.0, np.zeros(3))
    state = FeatureEnvState(es, plain._start(obs))
    key = jax.random.PRNGKey(0)
    for action, excess in (([1.0, 0.0, 0.0], False), ([1.0, 1.0, 0.0], True)):  # along p, then 45 deg off
        r0 = float(plain.step_autoreset(key, state, jnp.asarray(action))[2])
        r1 = float(shaped.step_autoreset(key, state, jnp.asarray(action))[2])
        assert (r1 < r0 - 1e-3) if excess else r1 == pytest.approx(r0, abs=1e-6)
