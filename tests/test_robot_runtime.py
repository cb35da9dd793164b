"""The simulated-arm runtime on its own: its clock, the minimum-jerk time law, the
element's wrench, and the arm (tare, sensed force, moves) in the extraction cell."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexdisassembly.robot  # noqa: F401  (headless MUJOCO_GL default, before mujoco loads)
from flexdisassembly.physics.force import force_on_gripper, force_state
from flexdisassembly.robot.timing import RobotTiming
from flexdisassembly.robot.trajectory import min_jerk
from flexdisassembly.robot.wrench import element_wrench


# -- timing --------------------------------------------------------------------------------------
def test_default_timing_is_2ms_physics_20ms_ticks_and_10_ticks_a_step():
    t = RobotTiming()
    assert t.tick == 0.02 and t.ticks_per_step == 10 and t.ticks(0.1) == 5
    assert (t.control_dt, t.move_time, t.settle_time) == (0.2, 0.15, 0.1)


@pytest.mark.parametrize("field, value, allowed", [
    ("physics_dt", 0.0, r"\(0, 0.005\]"),
    ("physics_dt", 0.01, r"\(0, 0.005\]"),
    ("ik_every", 0, "integer >= 1"),
    ("ik_every", 2.0, "integer >= 1"),
    ("ik_every", True, "integer >= 1"),
    ("control_dt", 0.01, ">= physics_dt \\* ik_every = 0.02 s"),
    ("control_dt", 0.21, "multiple of physics_dt \\* ik_every = 0.02 s"),
    ("move_time", 0.0, r"\(0, control_dt=0.2\]"),
    ("move_time", 0.25, r"\(0, control_dt=0.2\]"),
    ("settle_time", -0.1, r"\[0, 5\]"),
    ("settle_time", "0.1", r"\[0, 5\]"),
])
def test_timing_rejects_bad_values_naming_the_field_and_range(field, value, allowed):
    with pytest.raises(ValueError, match=f"^{field}: must be .*{allowed}"):
        RobotTiming(**{field: value})


def test_the_extraction_env_and_the_door_cell_share_one_clock():
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import RobotConfig
    from flexdisassembly.planning import cell

    assert RobotConfig().timing == RobotTiming() == cell.TIMING
    assert (cell.TICK, cell.CONTROL_DT, cell.MOVE_TIME) == (0.02, 0.2, 0.15)
    rc = RobotConfig(control_dt=0.4, move_time=0.3, ik_every=5)
    assert rc.timing == RobotTiming(control_dt=0.4, move_time=0.3, ik_every=5)
    assert rc.tick == 0.01 and rc.ticks_per_step == 40


# -- minimum jerk -----------------------------------------------------------------------------
def test_min_jerk_starts_and_ends_at_rest_and_is_clipped_outside():
    assert min_jerk(0.0) == (0.0, 0.0)
    assert min_jerk(1.0) == (1.0, 0.0)
    assert min_jerk(-0.5) == (0.0, 0.0)
    assert min_jerk(1.7) == (1.0, 0.0)
    s, rate = min_jerk(0.5)
    assert s == pytest.approx(0.5, abs=1e-15) and rate == pytest.approx(1.875, abs=1e-15)  # peak speed 15/8


def test_min_jerk_is_monotone_symmetric_and_its_rate_is_the_derivative():
    tau = np.linspace(0.0, 1.0, 2001)
    s, rate = min_jerk(tau)
    assert np.all(np.diff(s) > 0)
    assert np.all(rate >= 0) and np.all(rate <= 1.875 + 1e-12)
    np.testing.assert_allclose(s + s[::-1], 1.0, atol=1e-14)
    np.testing.assert_allclose(np.gradient(s, tau)[1:-1], rate[1:-1], atol=1e-5)


def test_min_jerk_scalar_path_equals_the_batched_one():
    tau = np.linspace(-0.2, 1.2, 141)
    s, rate = min_jerk(tau)
    for i, t in enumerate(tau.tolist()):
        st, rt = min_jerk(t)
        assert type(st) is float and type(rt) is float
        assert st == pytest.approx(s[i], rel=1e-15, abs=1e-300) and rt == pytest.approx(rate[i], rel=1e-15, abs=1e-300)


# -- the element's wrench ---------------------------------------------------------------------
def test_element_wrench_is_the_shared_force_model_applied_at_the_tcp():
    rng = np.random.default_rng(0)
    e = rng.uniform(-0.4, 0.4, (64, 3))
    lever = rng.uniform(-0.1, 0.1, (64, 3))
    phi = rng.uniform(-np.pi, np.pi, 64)
    p = np.stack([np.cos(phi), np.sin(phi), np.zeros(64)], axis=-1)
    k = rng.uniform(10, 1500, 64)
    total, w = element_wrench(e.T, lever.T, p.T, k, 5.0)
    f = np.stack(w[:3], axis=-1)
    np.testing.assert_array_equal(f, force_on_gripper(e, p, k, 5.0))
    np.testing.assert_array_equal(total, force_state(e, p, k, 5.0).total)
    np.testing.assert_allclose(np.stack(w[3:], axis=-1), np.cross(lever, f), rtol=1e-12, atol=1e-12)
    # the per-tick scalar path gives the same numbers
    t0, w0 = element_wrench(tuple(e[0].tolist()), tuple(lever[0].tolist()), tuple(p[0].tolist()), float(k[0]), 5.0)
    assert type(t0) is float and (t0, *w0) == (total[0], *(c[0] for c in w))


def test_element_wrench_is_zero_at_the_grasp_point():
    total, w = element_wrench((0.0, 0.0, 0.0), (0.01, 0.02, 0.03), (1.0, 0.0, 0.0), 300.0, 5.0)
    assert total == 0.0 and w == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


# -- the arm ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cell():
    """The extraction cell compiled once: model and home joints (TCP at G, tool along +x)."""
    mujoco = pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import TOOL_QUAT
    from flexdisassembly.robot.controller import solve_ik
    from flexdisassembly.robot.model import JOINT_NAMES, ROBOT_PREFIX, RobotLayout, scene_spec

    layout = RobotLayout()
    model = scene_spec(layout).compile()
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    q, ok = solve_ik(model, mujoco.MjData(model), ROBOT_PREFIX + "tcp", tuple(ROBOT_PREFIX + j for j in JOINT_NAMES),
                     np.asarray(layout.grasp_point), np.array(TOOL_QUAT), np.radians(layout.home_guess_deg),
                     iterations=1000)
    assert ok
    return model, q, np.asarray(layout.grasp_point), TOOL_QUAT


def _arm(cell):
    import copy

    from flexdisassembly.robot.runtime import SimulatedArm

    model, q, g, quat = cell
    arm = SimulatedArm(copy.copy(model), quat)
    arm.reset(q)
    arm.tare()
    return arm, g


def test_tare_zeroes_the_sensor_at_rest(cell):
    import mujoco

    arm, _ = _arm(cell)
    mujoco.mj_forward(arm.model, arm.data)
    raw = arm.data.sensordata[arm._fadr:arm._fadr + 3]
    assert np.linalg.norm(raw) > 1.0  # the tool's weight: the reading a tare removes
    assert arm.sensed_force() == 0.0
    np.testing.assert_array_equal(arm.sensor_force_world(), 0.0)
    arm.hold(0.1)  # holding still, no element: the tared reading stays near zero
    assert arm.sensed_force() < 0.5


@pytest.mark.parametrize("offset, k", [((0.1, 0.0, 0.0), 300.0), ((0.05, 0.08, -0.03), 450.0)])
def test_sensed_force_equals_the_element_wrench_once_at_rest(cell, offset, k):
    from flexdisassembly.robot.runtime import ElementPull

    arm, g = _arm(cell)
    # The element grasped 'offset' away from the TCP: it pulls toward that point.
    origin = g - np.asarray(offset)
    arm.element = ElementPull(tuple(origin), (1.0, 0.0, 0.0), k, 5.0)
    arm.hold(1.0)
    applied = arm.data.xfrc_applied[arm._tool, :3].copy()
    total = arm.apply_element_force()
    e = arm.tcp() - origin
    assert total == pytest.approx(float(force_state(e, np.array([1.0, 0.0, 0.0]), k, 5.0).total), rel=1e-12)
    assert total > 20.0
    # At rest the tool is in equilibrium: link 7 holds it against the pull.
    np.testing.assert_allclose(arm.sensor_force_world(), -applied, rtol=0, atol=0.01 * total)
    assert arm.sensed_force() == pytest.approx(total, rel=0.01)
    assert arm.sensed_force() == pytest.approx(float(np.linalg.norm(arm.sensor_force_world())), rel=1e-12)


def test_move_reaches_its_target_and_can_stop_early(cell):
    arm, g = _arm(cell)
    x1 = g + np.array([0.03, -0.02, 0.04])
    assert arm.move(g, x1, 0.2, sense_every_tick=False) is False
    assert np.linalg.norm(arm.tcp() - x1) < 2e-3
    assert not arm.model.opt.disableflags & arm._no_sensor  # sensing left on
    seen = []
    assert arm.move(x1, g, 0.2, on_tick=lambda i: seen.append(i) or i == 2) is True
    assert seen == [0, 1, 2]


def test_move_stops_the_target_at_the_force_limit(cell):
    from flexdisassembly.robot.runtime import ElementPull

    ends, peaks, stopped = {}, {}, {}
    for limit in (None, 20.0):
        arm, g = _arm(cell)
        arm.element = ElementPull(tuple(g), (1.0, 0.0, 0.0), 1000.0, 5.0)  # along p: F = k d
        arm.after_tick.append(lambda: peaks.__setitem__(limit, max(peaks.get(limit, 0.0), arm.apply_element_force())))
        arm.move(g, g + np.array([0.05, 0.0, 0.0]), 0.2, force_limit=limit)
        ends[limit], stopped[limit] = float(np.linalg.norm(arm.tcp() - g)), arm.stopped_at_limit
    assert ends[None] > 0.045 and not stopped[None]  # the free move gets (nearly) to 5 cm against 50 N
    # with the limit, the target freezes before the predicted force crosses 20 N (2 cm): no tick over it
    assert stopped[20.0] and 0.01 < ends[20.0] <= 0.02 and peaks[20.0] <= 20.0, (ends, peaks)


def test_hooks_run_after_every_tick(cell):
    arm, g = _arm(cell)
    times = []
    arm.after_tick.append(lambda: times.append(arm.data.time))
    arm.hold(0.1)
    arm.move_linear(g + np.array([0.0, 0.0, 0.02]), 0.1, settle_ticks=2)
    np.testing.assert_allclose(np.diff(times), arm.timing.tick, rtol=1e-9)
    assert len(times) == 5 + 5 + 2


def test_arm_refuses_a_scene_on_another_clock_and_a_bad_element(cell):
    import copy

    from flexdisassembly.robot.runtime import ElementPull, SimulatedArm

    model = copy.copy(cell[0])
    model.opt.timestep = 0.001
    with pytest.raises(ValueError, match=r"^timing.physics_dt: 0.002 s differs from the model's physics step 0.001 s"):
        SimulatedArm(model, cell[3])
    assert SimulatedArm(model, cell[3], RobotTiming(physics_dt=0.001, ik_every=20)).nsub == 20
    with pytest.raises(ValueError, match="^p: must be a unit vector"):
        ElementPull((0.0, 0.0, 0.0), (1.0, 1.0, 0.0), 300.0, 5.0)
    with pytest.raises(ValueError, match="^origin: must be 3 finite numbers"):
        ElementPull((0.0, math.nan, 0.0), (1.0, 0.0, 0.0), 300.0, 5.0)
    with pytest.raises(ValueError, match="^k: must be >= 0"):
        ElementPull((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -1.0, 5.0)
