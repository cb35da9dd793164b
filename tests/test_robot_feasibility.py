"""The robot's feasibility map (robot/feasibility.py, robot/capacity.py) and the
identification of its sensing and tracking (robot/identification.py)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from flexdisassembly import scenarios
from flexdisassembly.robot.feasibility import SCHEMA, FeasibilityMap, feasible, shipped_map
from flexdisassembly.robot.identification import fit_sensor, fit_tracking, sensor_response


def _doc() -> dict:
    m = shipped_map()
    return {"schema": SCHEMA, "phi_deg": m.phi_deg.tolist(), "distance": m.distance.tolist(),
            "extraction_distance": m.extraction_distance, "success_distance_tol": m.tol, "margin": m.margin,
            "capacity_N": m.capacity.tolist(), "limit": m.limit.tolist(),
            "best_capacity_N": m.best_capacity.tolist(), "best_limit": m.best_limit.tolist()}


def test_shipped_map_matches_its_schema():
    m = shipped_map()
    assert m.phi_deg[0] == -90 and m.phi_deg[-1] == 90
    assert m.distance[-1] == pytest.approx(m.extraction_distance)
    assert m.capacity.shape == (len(m.phi_deg), len(m.distance)) == m.best_capacity.shape
    assert np.all(m.capacity > 0)  # the whole horizontal half-disc out to d_s is reachable
    assert set(np.unique(m.limit)) <= set(range(1, 8))
    # the best swivel never does worse than the controller's posture (same pose, more freedom)
    assert np.all(m.best_capacity >= m.capacity - 1e-6)


@pytest.mark.parametrize("field, value, words", [
    ("schema", "other/1", "schema"),
    ("margin", 1.5, "margin: must be in (0, 1]"),
    ("capacity_N", [[1.0]], "capacity_N: must be a finite"),
    ("limit", "negative-code", "limit codes"),
    ("phi_deg", [0.0, 90.0], "phi_deg: must be increasing and cover"),
    ("extraction_distance", 5.0, "extraction_distance: must be in"),
])
def test_a_bad_map_file_is_refused_naming_the_field(tmp_path, field, value, words):
    doc = copy.deepcopy(_doc())
    if value == "negative-code":
        doc["limit"][0][0] = -3
    else:
        doc[field] = value
    path = tmp_path / "map.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=None) as exc:
        FeasibilityMap.load(path)
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_verdicts_and_bad_elements():
    assert not feasible(1200, -45).feasible and feasible(1200, -45).label == "infeasible (torque J6)"
    assert feasible(50, -60).label == "feasible"
    v = feasible(300, -90)
    assert v.feasible and v.k_max < v.k_max_success  # holding to d_s - tol is easier than to d_s
    for k, phi, field in ((0.0, 0.0, "k"), (float("nan"), 0.0, "k"), (100.0, 95.0, "phi")):
        with pytest.raises(ValueError, match=f"^{field}: must"):
            feasible(k, phi)
    m = shipped_map()
    assert m.label(scenarios.parse("S")) == "feasible"
    assert m.label(scenarios.parse("k=1500,phi=-85")) == "infeasible (torque J6)"
    share, reason = m.infeasible_fraction(scenarios.parse("UO"))  # k 1000, phi -30..30
    assert 0 < share < 1 and reason == "torque J6"


def test_shipped_map_is_what_the_capacity_probe_computes():
    pytest.importorskip("mujoco")
    from flexdisassembly.envs.mujoco_env import TOOL_QUAT, FlexibleExtractionMujocoEnv
    from flexdisassembly.robot.capacity import CapacityProbe

    env = FlexibleExtractionMujocoEnv("S")
    probe = CapacityProbe(env.model, env.home, env._G, TOOL_QUAT)
    m = shipped_map()
    i = int(np.argmin(np.abs(m.phi_deg + 45)))
    line = probe.line(float(m.phi_deg[i]), m.distance)
    np.testing.assert_allclose(line.capacity, m.capacity[i], rtol=1e-3)
    np.testing.assert_array_equal(line.limit, m.limit[i])


def _ideal(k: float, phi: float, episodes: int = 2):
    from flexdisassembly.baselines.controllers import StraightLineController
    from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv

    env = FlexibleExtractionMujocoEnv(f"k={k:g},phi={phi:g}", horizon=12)
    ctl = StraightLineController(env.config)
    out = []
    for ep in range(episodes):
        obs, info = env.reset(seed=1_000_000 + ep)
        ctl.reset(1)
        worst, dist, done = 0.0, [], False
        while not done:
            obs, _, term, trunc, info = env.step(ctl(obs[None], {"phi_deg": np.array([info["phi_deg"]])})[0])
            worst, done = max(worst, info["max_torque_ratio"]), term or trunc
            dist.append(info["distance"])
        out.append((bool(info.get("success")), worst, dist))
    return out


@pytest.mark.parametrize("phi", [-45.0, 60.0])
def test_the_map_edge_holds_on_the_robot(phi):
    """Just inside the edge ``ideal`` extracts without saturating a joint; just outside,
    a joint saturates and the arm cannot hold the element at d_s."""
    pytest.importorskip("mujoco")
    m = shipped_map()
    k_max, _ = m.k_max(phi)
    inside, outside = 0.9 * k_max, 1.25 * k_max
    assert m.verdict(inside, phi).feasible and not m.verdict(outside, phi).feasible
    for ok, worst, dist in _ideal(inside, phi):
        assert ok and worst < 0.999
        assert abs(dist[-1] - m.extraction_distance) < 0.01
    for ok, worst, dist in _ideal(outside, phi):
        assert worst >= 0.999
        assert min(dist[-4:]) < m.extraction_distance - 0.02  # dragged back from d_s


def _synthetic(rng, episodes: int, lag: float, delay: int, bias: float, drift: float, noise: float):
    forces, sensed = [], []
    for _ in range(episodes):
        t = np.arange(51)
        f = rng.uniform(100, 1000) * np.abs(np.minimum(0.05 * t, 1 / 3) + 0.02 * np.sin(t * rng.uniform(0.3, 1.5)))
        s = (sensor_response(f, lag, delay) + rng.normal(0, bias) + np.cumsum(rng.normal(0, drift, t.size))
             + rng.normal(0, noise, t.size))
        forces.append(f)
        sensed.append(s)
    return forces, sensed


def test_sensor_response_is_the_delayed_first_order_lag():
    y = sensor_response(np.array([10.0, 10.0, 10.0, 10.0]), 0.5, 1)
    np.testing.assert_allclose(y, [0.0, 5.0, 7.5, 8.75])


def test_identification_recovers_known_sensor_parameters():
    forces, sensed = _synthetic(np.random.default_rng(0), 40, lag=0.3, delay=1, bias=0.5, drift=0.05, noise=0.2)
    fit = fit_sensor(forces, sensed)
    assert fit.force_delay == 1 and fit.force_lag == pytest.approx(0.3, abs=0.015)
    assert fit.force_noise_std == pytest.approx(0.2, rel=0.1)
    assert fit.force_drift_std == pytest.approx(0.05, rel=0.15)
    assert fit.force_bias_std == pytest.approx(0.5, rel=0.3)
    clean = fit_sensor(*_synthetic(np.random.default_rng(1), 10, lag=0.0, delay=0, bias=0.0, drift=0.0, noise=0.0))
    assert (clean.force_lag, clean.force_delay) == (0.0, 0)
    assert max(clean.force_noise_std, clean.force_drift_std, clean.force_bias_std) < 1e-9


def test_identification_recovers_a_tracking_gain():
    rng = np.random.default_rng(2)
    c = rng.normal(0, 0.03, (400, 3))
    fit = fit_tracking(c, 0.9 * c + rng.normal(0, 0.002, c.shape))
    assert fit["tracking_gain"] == pytest.approx(0.9, abs=0.005)
    with pytest.raises(ValueError, match="^commanded: every displacement is zero"):
        fit_tracking(np.zeros((3, 3)), np.zeros((3, 3)))


def test_the_door_planner_marks_a_point_the_arm_cannot_hold():
    pytest.importorskip("mujoco")
    import dataclasses

    from flexdisassembly.planning.door_config import PointOverride
    from flexdisassembly.planning.door_files import load_door
    from flexdisassembly.planning.global_planner import GlobalPlanner

    door = load_door("small")
    door = dataclasses.replace(door, seal=dataclasses.replace(door.seal, points=(PointOverride(1, k=1500.0),)))
    planner = GlobalPlanner(door)
    plan = planner.plan()
    labels = {i: planner.robot_feasibility(pp, (plan.stations[pp.station].position, plan.stations[pp.station].yaw))
              for i, pp in plan.points.items()}
    assert labels[1].startswith("infeasible (torque J")
    assert all(v == "feasible" for i, v in labels.items() if i != 1)


def test_baseline_on_the_robot_marks_infeasible_elements(tmp_path):
    pytest.importorskip("mujoco")
    from flexdisassembly.cli.main import main

    out = tmp_path / "b.json"
    assert main(["baseline", "ideal", "--sim", "mujoco", "--scenario", "k=1200,phi=-45", "--scenario", "k=50,phi=-60",
                 "--episodes", "1", "--horizon", "12", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["scenarios"]
    bad, good = rows["k=1200,phi=-45"], rows["k=50,phi=-60"]
    assert bad["robot"] == "infeasible (torque J6)" and bad["infeasible_episodes"] == 1
    assert bad["success_rate_feasible"] is None  # nothing left to score
    assert good["robot"] == "feasible" and good["success_rate_feasible"] == good["success_rate"] == 1.0


def test_an_element_beyond_the_edge_holds_the_arm_instead_of_flinging_it():
    """With the element's force held over each 20 ms tick, a saturated wrist let the arm be
    flung 0.6 to 0.9 m from G at up to 2.8 kN (k=1500, phi=-85); refreshed every physics
    step near saturation, the arm stays where joint 6 gives way."""
    pytest.importorskip("mujoco")
    [(ok, worst, dist)] = _ideal(1500.0, -85.0, episodes=1)
    assert worst >= 0.999 and not ok
    assert max(dist) < 0.2


def test_the_shipped_identification_reads_as_task_settings(tmp_path):
    from flexdisassembly.robot.identification import PARAMETERS, identified_parameters
    from flexdisassembly.task import TaskConfig

    params = identified_parameters()
    assert set(params) == set(PARAMETERS)
    assert params["force_delay"] == 0 and 0 <= params["force_lag"] < 0.2 and 0.98 < params["tracking_gain"] <= 1.0
    if {"force_lag", "tracking_gain"} <= {f for f in TaskConfig.__dataclass_fields__}:  # the sim-gap settings
        TaskConfig(**params)
    bad = tmp_path / "id.json"
    bad.write_text(json.dumps({"schema": "flexdisassembly.robot_identification/1", "parameters": dict(params, force_lag=1.5)}))
    with pytest.raises(ValueError, match="parameters.force_lag: must be a number >= 0.0 and < 1.0"):
        identified_parameters(bad)
