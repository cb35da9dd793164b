"""The robot does what the analytic env assumes: it goes where it is told, at fixed
orientation, within its joint limits, and its F/T sensor reads the model force."""

from __future__ import annotations

import numpy as np
import pytest

import flexdisassembly.robot  # noqa: E402,F401  (headless MUJOCO_GL default, before mujoco loads)

pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed (pip install -e '.[mujoco]')")

from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv  # noqa: E402
from flexdisassembly.physics.force import force_on_gripper, force_state  # noqa: E402

# Unit Cartesian steps (one control step each, 5 cm per axis at full action) around G:
# out along the door normal, sideways, up and down, diagonals and back.
STEPS = [(1, 0, 0), (1, 0, 0), (0, 1, 0), (0, -1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1), (0, 0, -1),
         (1, 1, 1), (-1, -1, -1), (-1, 0, 0), (1, 0.5, -0.5)]


@pytest.fixture(scope="module")
def env_s():
    env = FlexibleExtractionMujocoEnv("S")
    yield env
    env.close()


def test_controller_tracks_cartesian_steps_at_fixed_orientation(env_s):
    obs, _ = env_s.reset(seed=0, options={"offset": [0.0, 0.0, 0.0]})
    for a in STEPS:
        target = obs[:3].astype(np.float64) + 0.05 * np.asarray(a, dtype=np.float64)
        obs, _, _, _, info = env_s.step(np.asarray(a, dtype=np.float32))
        # Settled at the end of the control step, with the element pulling (k = 200 N/m).
        assert info["tracking_error"] < 2e-3, (a, info["tracking_error"])
        assert np.linalg.norm(obs[:3] - target) < 2e-3
        assert info["orientation_error_deg"] < 1.0
    obs, _, _, _, info = env_s.step(np.zeros(3, dtype=np.float32))  # one more step to settle fully
    assert info["tracking_error"] < 2e-4
    assert info["orientation_error_deg"] < 0.05


@pytest.mark.parametrize("scenario, direction_deg, distances", [
    ("S", 0.0, (0.1, 0.2, 1 / 3)),
    ("k=450,phi=20", 20.0, (0.15, 0.3)),
    ("U", 60.0, (0.2, 1 / 3)),
    ("S", 180.0, (0.03,)),  # into the constrained zone: F = a + 2 k d
    ("k=450,phi=20", 65.0, (0.2,)),  # 45 deg off p
])
def test_sensed_force_equals_model_force_at_quasi_static_pulls(scenario, direction_deg, distances):
    env = FlexibleExtractionMujocoEnv(scenario)
    obs, info = env.reset(seed=1, options={"offset": [0.0, 0.0, 0.0]})
    u = np.array([np.cos(np.radians(direction_deg)), np.sin(np.radians(direction_deg)), 0.0])
    for d in distances:
        for _ in range(60):  # slow pull: at most 1 cm per step, then hold
            delta = d * u - obs[:3].astype(np.float64)
            a = np.clip(delta / 0.05, -0.2, 0.2)
            obs, _, _, _, info = env.step(a.astype(np.float32))
            if np.linalg.norm(delta) < 1e-4:
                break
        for _ in range(2):
            obs, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
        assert info["distance"] == pytest.approx(d, abs=2e-3)
        assert info["force"] > 5.0
        assert abs(info["sensed_force"] - info["force"]) <= 0.05 * info["force"], (d, info)
        assert obs[3] == pytest.approx(info["sensed_force"], rel=1e-6)
    env.close()


def test_element_force_is_the_spec_force_vector_at_the_tcp():
    env = FlexibleExtractionMujocoEnv("k=450,phi=-25")
    env.reset(seed=2)
    rng = np.random.default_rng(3)
    tool, tcp = env._tool, env._tcp
    for _ in range(5):
        env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        env._apply_element_force()
        e = env.data.site_xpos[tcp] - env._G
        expected = force_on_gripper(e, np.array(env._p), env._k, env.config.constraint_force)
        wrench = env.data.xfrc_applied[tool]
        assert wrench[:3] == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert np.linalg.norm(wrench[:3]) == pytest.approx(float(force_state(e, np.array(env._p), env._k).total))
        # Applied at the TCP: the torque about the tool's centre of mass is r x F.
        r = env.data.site_xpos[tcp] - env.data.xipos[tool]
        assert wrench[3:] == pytest.approx(np.cross(r, wrench[:3]), abs=1e-9)
    env.close()


def test_joint_limits_are_never_exceeded_in_random_episodes():
    env = FlexibleExtractionMujocoEnv("O")
    lo, hi = env._joint_range[:, 0], env._joint_range[:, 1]
    seen = []
    update = env.controller.update

    def checked_update(x_ref, v_ref=(0.0, 0.0, 0.0)):  # every IK tick (10 physics steps)
        q = env.controller.joint_positions
        seen.append(float(np.min(np.minimum(q - lo, hi - q))))
        update(x_ref, v_ref)

    env.controller.update = checked_update
    rng = np.random.default_rng(4)
    for ep in range(3):
        env.reset(seed=10 + ep)
        done = False
        while not done:
            # Full-scale random actions push the arm to the edges of its workspace.
            _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            done = term or trunc
            q = info["joint_pos"]
            assert np.all(q >= lo) and np.all(q <= hi)
            # The commanded joint speeds respect the data sheet (an arm backdriven by a
            # pull beyond its torque limits may still move faster: info["max_torque_ratio"]).
            rate = env.data.ctrl[env.controller._servo]
            assert np.all(np.abs(rate) <= np.radians([85, 85, 100, 75, 130, 135, 135]) + 1e-9)
    assert len(seen) >= 3 * 50 * 10 and min(seen) > 0.0
    env.close()
