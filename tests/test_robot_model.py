"""The iiwa 14 MJCF against its published kinematics, limits and composability."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import flexdisassembly.robot  # noqa: E402,F401  (headless MUJOCO_GL default, before mujoco loads)

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed (pip install -e '.[mujoco]')")

from flexdisassembly.robot.kinematics import DH_D, JOINT_LIMITS, TORQUE_LIMITS, flange_pose  # noqa: E402
from flexdisassembly.robot.model import (  # noqa: E402
    JOINT_NAMES,
    ROBOT_PREFIX,
    RobotLayout,
    check_model_limits,
    robot_spec,
    scene_spec,
)


@pytest.fixture(scope="module")
def cell():
    model = scene_spec().compile()
    return model, mujoco.MjData(model)


def test_forward_kinematics_matches_dh_at_random_configurations(cell):
    model, data = cell
    flange = model.site(ROBOT_PREFIX + "flange").id
    tcp = model.site(ROBOT_PREFIX + "tcp").id
    qadr = [model.jnt_qposadr[model.joint(ROBOT_PREFIX + j).id] for j in JOINT_NAMES]
    rng = np.random.default_rng(7)
    worst_pos, worst_rot, worst_tcp = 0.0, 0.0, 0.0
    for _ in range(200):
        q = rng.uniform(-JOINT_LIMITS, JOINT_LIMITS)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        ref = flange_pose(q)
        worst_pos = max(worst_pos, np.linalg.norm(ref[:3, 3] - data.site_xpos[flange]))
        worst_rot = max(worst_rot, np.abs(ref[:3, :3] - data.site_xmat[flange].reshape(3, 3)).max())
        worst_tcp = max(worst_tcp, np.linalg.norm(flange_pose(q, 0.15)[:3, 3] - data.site_xpos[tcp]))
    assert worst_pos < 1e-3  # the bound; in fact float round-off
    assert worst_rot < 1e-6
    assert worst_tcp < 1e-3


def test_link_lengths_are_the_spec_values(cell):
    model, data = cell
    qadr = [model.jnt_qposadr[model.joint(ROBOT_PREFIX + j).id] for j in JOINT_NAMES]
    data.qpos[qadr] = 0.0  # the arm straight up: joint centres stacked on the z axis
    mujoco.mj_kinematics(model, data)
    z = [data.xanchor[model.joint(ROBOT_PREFIX + j).id][2] for j in ("joint2", "joint4", "joint6")]
    flange = data.site_xpos[model.site(ROBOT_PREFIX + "flange").id][2]
    assert np.allclose(np.diff([0.0, *z, flange]), [0.36, 0.42, 0.40, 0.126], atol=1e-9)
    assert sum(DH_D) == pytest.approx(1.306)


def test_joint_and_torque_limits_are_the_data_sheet_values(cell):
    model, _ = cell
    check_model_limits(model)  # raises on any difference
    for i, name in enumerate(JOINT_NAMES):
        lo, hi = model.jnt_range[model.joint(ROBOT_PREFIX + name).id]
        assert np.degrees(hi) == pytest.approx([170, 120, 170, 120, 170, 120, 175][i], abs=1e-3)
        assert lo == -hi
    assert TORQUE_LIMITS.tolist() == [320, 320, 176, 176, 110, 40, 40]


def test_link_masses_are_the_cited_values(cell):
    model, _ = cell
    masses = [model.body_mass[model.body(f"{ROBOT_PREFIX}iiwa_link_{i}").id] for i in range(1, 8)]
    assert masses == pytest.approx([5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2])
    assert model.body_mass[model.body(ROBOT_PREFIX + "tool").id] == pytest.approx(1.2)


def test_robot_composes_into_a_bigger_scene_twice():
    # The door scene of a later issue attaches the robot into its own spec.
    scene = mujoco.MjSpec()
    for i, x in enumerate((0.0, 1.5)):
        frame = scene.worldbody.add_frame(pos=[x, 0, 0])
        scene.attach(robot_spec(), frame=frame, prefix=f"arm{i}/")
    model = scene.compile()
    assert model.nu == 28 and model.nsensor == 4
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    a = data.site_xpos[model.site("arm0/tcp").id]
    b = data.site_xpos[model.site("arm1/tcp").id]
    assert b - a == pytest.approx([1.5, 0, 0])


def test_layout_rejects_bad_values_naming_the_field():
    with pytest.raises(ValueError, match="grasp_point"):
        RobotLayout(grasp_point=(0.3, 0.0))
    with pytest.raises(ValueError, match="home_guess_deg"):
        RobotLayout(home_guess_deg=(0, 0, 0, 130, 0, 0, 0))


def test_importing_the_package_does_not_import_mujoco():
    code = "import sys, flexdisassembly, gymnasium as gym; " \
           "assert 'flexdisassembly/FlexibleExtractionMujoco-v0' in gym.registry; " \
           "print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
