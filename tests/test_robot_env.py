"""The MuJoCo env is a drop-in for the analytic env: same spaces, same elements from the
same seed, same info keys, works with the evaluation code and the CLI."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flexdisassembly.robot  # noqa: E402,F401  (headless MUJOCO_GL default, before mujoco loads)

pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed (pip install -e '.[mujoco]')")

import flexdisassembly  # noqa: E402,F401  (registers the env ids)
from flexdisassembly.baselines.controllers import make_controller  # noqa: E402
from flexdisassembly.cli.main import main as cli  # noqa: E402
from flexdisassembly.envs.simulators import SIMULATORS, simulator_factory  # noqa: E402
from flexdisassembly.envs.extraction import FlexibleExtractionEnv  # noqa: E402
from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv, RobotConfig  # noqa: E402
from flexdisassembly.evaluation.evaluate import evaluate_policy  # noqa: E402
from flexdisassembly.task import TaskConfig  # noqa: E402


def test_gymnasium_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("flexdisassembly/FlexibleExtractionMujoco-v0", scenario="O", horizon=5)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_same_spaces_and_info_keys_as_the_analytic_env():
    robot = gym.make("flexdisassembly/FlexibleExtractionMujoco-v0", scenario="U", horizon=3)
    analytic = FlexibleExtractionEnv("U", horizon=3)
    assert robot.observation_space == analytic.observation_space
    assert robot.action_space == analytic.action_space
    _, info_r = robot.reset(seed=5)
    _, info_a = analytic.reset(seed=5)
    assert set(info_a) <= set(info_r)
    for _ in range(3):
        _, _, term_r, trunc_r, info_r = robot.step(np.array([1.0, 0.5, 0.0], dtype=np.float32))
        _, _, term_a, trunc_a, info_a = analytic.step(np.array([1.0, 0.5, 0.0], dtype=np.float32))
    assert (term_r, trunc_r) == (term_a, trunc_a) == (False, True)
    assert set(info_a) <= set(info_r)
    extra = {"orientation_error_deg", "tracking_error", "joint_pos", "joint_vel", "min_joint_margin_deg"}
    assert extra <= set(info_r)
    assert info_r["joint_pos"].shape == (7,) and info_r["joint_vel"].shape == (7,)
    robot.close()


@pytest.mark.parametrize("scenario", ["O", "k=200:700,phi=-30:30"])
def test_same_seed_gives_the_same_element_as_the_analytic_env(scenario):
    robot = FlexibleExtractionMujocoEnv(scenario)
    analytic = FlexibleExtractionEnv(scenario)
    ks = set()
    for seed in range(6):
        obs_r, info_r = robot.reset(seed=seed)
        obs_a, info_a = analytic.reset(seed=seed)
        assert info_r["k"] == info_a["k"] and info_r["phi_deg"] == info_a["phi_deg"]
        # The start offset is the same draw; the arm holds it within a fraction of a mm.
        assert np.linalg.norm(obs_r[:3] - obs_a[:3]) < 1e-3
        ks.add(info_r["k"])
    assert len(ks) == 6  # the draws really vary with the seed
    # Sequential resets without a seed continue the same random stream on both.
    for _ in range(20):
        assert robot.reset()[1]["k"] == analytic.reset()[1]["k"]
    robot.close()


def test_ideal_succeeds_on_s_o_and_u_on_the_robot():
    cfg = TaskConfig()
    for scenario in ("S", "O", "U"):
        metrics, ro = evaluate_policy(make_controller("ideal", cfg), scenario, 2, seed=1_000_000, config=cfg,
                                      make_env=simulator_factory("mujoco"))
        assert metrics["success_rate"] == 1.0, scenario
        # Along p the force is k d: the robot's mean force stays near the ideal path's.
        assert metrics["force_ratio_ideal"] == pytest.approx(1.0, abs=0.05), scenario


def test_deg45_fails_and_costs_more_force_on_the_robot_too():
    cfg = TaskConfig()
    metrics, _ = evaluate_policy(make_controller("deg45", cfg), "S", 1, seed=1_000_000, config=cfg,
                                 make_env=simulator_factory("mujoco"))
    assert metrics["success_rate"] == 0.0
    assert metrics["force_ratio_ideal"] > 1.5


def test_env_factory_knows_both_simulators():
    assert SIMULATORS == ("analytic", "mujoco")
    assert simulator_factory("analytic") is None
    with pytest.raises(ValueError, match="--sim: unknown simulator 'gazebo'"):
        simulator_factory("gazebo")


def test_settings_are_validated_naming_the_field():
    with pytest.raises(ValueError, match="control_dt"):
        RobotConfig(control_dt=0.013)
    with pytest.raises(ValueError, match="move_time"):
        RobotConfig(move_time=0.5)
    with pytest.raises(ValueError, match="ik_every"):
        RobotConfig(ik_every=0)
    with pytest.raises(ValueError, match="camera"):
        RobotConfig(camera="side")
    with pytest.raises(TypeError, match="horizn: not a task setting"):
        FlexibleExtractionMujocoEnv("S", horizn=10)
    with pytest.raises(ValueError, match="render_mode"):
        FlexibleExtractionMujocoEnv("S", render_mode="human")


def test_baseline_command_runs_on_the_robot(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert cli(["baseline", "ideal", "--sim", "mujoco", "--scenario", "S", "--episodes", "1", "--json", str(out)]) == 0
    import json

    data = json.loads(out.read_text())
    assert data["env"] == "mujoco" and data["scenarios"]["SS"]["success_rate"] == 1.0
    assert "on mujoco" in capsys.readouterr().out


def _gl_or_skip():
    from flexdisassembly.robot.render import gl_backend_available

    ok, why = gl_backend_available()
    if not ok:
        pytest.skip(f"no offscreen OpenGL backend for MuJoCo here ({why}); install libegl1/libosmesa6, see README")


@pytest.fixture(scope="module")
def gl():
    _gl_or_skip()


def test_rgb_array_render_shows_the_arm_and_the_element(gl):
    env = FlexibleExtractionMujocoEnv("S", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    before = env.render()
    for _ in range(4):
        env.step(np.array([1.0, 0.0, 0.0], dtype=np.float32))
    after = env.render()
    env.close()
    assert before.shape == after.shape == (120, 160, 3) and before.dtype == np.uint8
    assert before.std() > 10  # not a blank frame
    assert np.mean(np.any(before != after, axis=-1)) > 0.005  # the arm moved
    # The element (yellow, G to gripper) is drawn once stretched.
    yellow = (after[..., 0] > 180) & (after[..., 1] > 150) & (after[..., 2] < 80)
    assert yellow.sum() > 3


def test_render_command_writes_a_gif(gl, tmp_path):
    out = tmp_path / "ideal.gif"
    assert cli(["render", "ideal", "--scenario", "S", "--out", str(out), "--horizon", "4",
                "--width", "96", "--height", "72", "--substeps", "2"]) == 0
    from PIL import Image

    with Image.open(out) as im:
        assert im.size == (96, 72) and im.n_frames == 1 + 4 * 2


def test_render_command_rejects_bad_input(tmp_path, capsys):
    assert cli(["render", "ideal", "--out", str(tmp_path / "x.avi")]) == 2
    assert "--out" in capsys.readouterr().err
    assert cli(["render", str(tmp_path / "nope"), "--out", str(tmp_path / "x.gif")]) == 2
    assert "is neither a run folder, pretrained:NAME" in capsys.readouterr().err
