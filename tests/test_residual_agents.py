"""The estimate_line controller, the local_residual features built on it, and the per-episode
training noise range (docs/generalisation.md, issue 10)."""

import numpy as np
import pytest

from flexdisassembly.observation.features import LocalFrameResidual, line_pull_action, make_features
from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation import evaluate_policy
from flexdisassembly.task import TaskConfig

CFG = TaskConfig()


@pytest.mark.parametrize("element", ["S", "k=300,phi=-90", "k=50,phi=-60"])
def test_estimate_line_pulls_with_less_force_than_force_feedback(element):
    ours, _ = evaluate_policy(make_controller("estimate_line", CFG), element, 20, config=CFG)
    ff, _ = evaluate_policy(make_controller("force_feedback", CFG), element, 20, config=CFG)
    assert ours["success_rate"] == 1.0
    assert ours["force_ratio_ideal"] < ff["force_ratio_ideal"] - 0.05, (ours["force_ratio_ideal"], ff["force_ratio_ideal"])


def test_line_pull_goes_back_onto_the_estimated_line_in_one_step():
    pos = np.array([[0.02, 0.03, 0.01]])
    psi = np.radians([-60.0])
    a = line_pull_action(pos, psi, np.array([5.0]), CFG.max_step, CFG.extraction_distance)
    new = pos + CFG.max_step * a
    p = np.array([np.cos(psi[0]), np.sin(psi[0]), 0.0])
    assert np.max(np.abs(a)) == pytest.approx(1.0)  # a whole step
    assert np.linalg.norm(np.cross(new[0], p)) < 1e-9 and new[0] @ p > pos[0] @ p  # on the line, farther out
    probe = line_pull_action(np.zeros((1, 3)), psi, np.array([1.0]), CFG.max_step, CFG.extraction_distance)
    assert np.linalg.norm(CFG.max_step * probe[0]) == pytest.approx(0.015)  # second probe point, 1.5 cm out


def test_zero_residual_is_the_base_and_the_estimate_freezes():
    feats = make_features({"type": "local_residual", "freeze_step": 4})
    assert isinstance(feats, LocalFrameResidual)
    obs = np.array([[0.001, -0.002, 0.0, 0.5, 0.0022]])
    feats.reset(obs)
    psis = []
    rng = np.random.default_rng(0)
    for t in range(8):
        base = feats.base_action(feats.pos, feats.psi, feats.t)
        np.testing.assert_allclose(feats.to_world(np.zeros((1, 3))), np.clip(base, -1, 1), atol=1e-6)
        e = feats.pos[:, 0] + CFG.max_step * rng.uniform(-1, 1, (1, 3))
        feats.push(np.concatenate([e, [[200.0 * np.linalg.norm(e) * rng.uniform(1, 2), np.linalg.norm(e)]]], axis=1))
        psis.append(float(feats.psi[0]))
    assert len(set(psis[3:])) == 1 and len(set(psis[:4])) > 1  # moves until step 4, then fixed


@pytest.mark.parametrize("spec, match", [
    ({"type": "local_residual", "probe_radius": 0.005}, "probe_radius: must be in"),
    ({"type": "local_residual", "residual_scale": -1}, "residual_scale: must be in"),
    ({"type": "local_residual", "freeze_step": 0}, "freeze_step: must be an integer"),
    ({"type": "local_residual", "probe": [[1, 0]]}, "probe: must be a list of 3-vectors"),
    ({"type": "local_residual", "residual_steps": 0}, "residual_steps: must be an integer >= 1 or null"),
    ({"type": "local_residual", "round_actions": True}, "round_actions: not available with local_residual"),
])
def test_bad_residual_settings_are_named(spec, match):
    with pytest.raises(ValueError, match=match):
        make_features(spec)


def test_training_noise_range():
    jax = pytest.importorskip("jax")
    from flexdisassembly.agents.jax_backend.feature_env import FeatureEnv
    from flexdisassembly.agents.run_config import RunConfig
    from flexdisassembly.envs.jax_env import JaxExtractionEnv
    from flexdisassembly.observation.relative_noise import noise_range

    assert noise_range(0.02) == (0.02, 0.02) and noise_range([0, 0.02]) == (0.0, 0.02)
    for bad in ([0.03, 0.01], "0.02", True, [0, 2], -0.1, [0.01]):
        with pytest.raises(ValueError, match=r"force_noise_rel: must be a number in \[0, 1\] or a range"):
            noise_range(bad)
    for key, value in (("force_noise_rel", [0.0, 0.02]), ("force_shaping", 0.5)):  # refused once, at the run
        with pytest.raises(ValueError, match=f"{key}: needs agent-side features"):
            RunConfig(algo="ppo", backend="jax", hyperparameters={key: value})
    env = FeatureEnv(JaxExtractionEnv("S"), make_features({"type": "local_delta"}), force_noise_rel=[0.0, 0.02])
    keys = jax.random.split(jax.random.PRNGKey(0), 40)
    levels = np.asarray(jax.jit(jax.vmap(env.reset))(keys)[1].feat.sigma)
    assert levels.min() >= 0 and levels.max() <= 0.02 and levels.std() > 0.003  # one level per episode, spread
    with pytest.raises(ValueError, match="features.max_step: 0.1 differs from the task's 0.05"):
        FeatureEnv(JaxExtractionEnv("S"), make_features({"type": "local_residual", "max_step": 0.1}))


def test_shipped_universal_policy_evaluates_loads_and_exports(tmp_path):
    """pretrained:universal (a local_residual policy) through evaluate, load_policy and ONNX."""
    import flexdisassembly
    from flexdisassembly.cli.main import main

    assert main(["evaluate", "pretrained:universal", "--test", "SS", "--test", "k=300,phi=-90", "--episodes", "5"]) == 0
    policy = flexdisassembly.load_policy("pretrained:universal")
    metrics, _ = evaluate_policy(policy, "k=300,phi=-90", 10, config=CFG)
    assert metrics["success_rate"] == 1.0 and metrics["force_ratio_ideal"] < 1.2
    pytest.importorskip("onnxruntime")
    out = tmp_path / "universal.onnx"
    assert main(["export", "pretrained:universal", "--out", str(out)]) == 0
    onnx_metrics, _ = evaluate_policy(flexdisassembly.load_policy(str(out)), "k=300,phi=-90", 10, config=CFG)
    assert onnx_metrics["force_ratio_ideal"] == pytest.approx(metrics["force_ratio_ideal"], rel=1e-4)


def test_sb3_wrapper_refuses_a_base_for_another_task_geometry():
    from flexdisassembly.observation.features import FeatureWrapper
    from flexdisassembly.envs import FlexibleExtractionEnv

    with pytest.raises(ValueError, match="features.extraction_distance: 0.5 differs from the task's"):
        FeatureWrapper(FlexibleExtractionEnv("S"), make_features({"type": "local_residual", "extraction_distance": 0.5}))
    wrapped = FeatureWrapper(FlexibleExtractionEnv("S"), make_features({"type": "local_residual"}))
    x, _ = wrapped.reset(seed=0)
    assert x.shape == (make_features({"type": "local_residual"}).dim,)
