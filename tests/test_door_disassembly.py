"""A whole door on the simulated cell: global planner, deformable seal, calibration, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import flexdisassembly.robot  # noqa: F401  (headless MUJOCO_GL default, before mujoco loads)

pytest.importorskip("mujoco", reason="the MuJoCo extra is not installed (pip install -e '.[mujoco]')")

from flexdisassembly.cli.main import main as cli  # noqa: E402
from flexdisassembly.planning.disassembly import disassemble  # noqa: E402
from flexdisassembly.planning.door_files import load_door  # noqa: E402
from flexdisassembly.planning.grasp import grasp_points  # noqa: E402
from flexdisassembly.planning.global_planner import GlobalPlanner  # noqa: E402
from flexdisassembly.planning.calibration import fit_element, pull_test  # noqa: E402

SMALL = load_door("small")


@pytest.fixture(scope="module")
def small_plan():
    planner = GlobalPlanner(SMALL)
    return planner, planner.plan()


def test_global_plan_serves_every_point_from_a_station(small_plan):
    import mujoco

    planner, plan = small_plan
    n = len(grasp_points(SMALL))
    assert plan.order == list(range(n))
    assert sorted(i for s in plan.stations for i in s.points) == list(range(n))
    m, d = planner.model, planner.data
    sid = m.site("iiwa/tcp").id
    for i, pp in plan.points.items():
        st = plan.stations[pp.station]
        planner._set_base(st.position, st.yaw)
        d.qpos[planner._qadr] = pp.q_grasp
        mujoco.mj_kinematics(m, d)
        assert np.linalg.norm(d.site_xpos[sid] - pp.point.position) < 1e-3
        assert not planner.collides(pp.q_grasp, fingers=False)
        assert not planner.collides(pp.q_approach)


def test_collision_check_sees_the_door(small_plan):
    planner, plan = small_plan
    pp = plan.points[0]
    st = plan.stations[pp.station]
    below = pp.point.position - np.array([0.0, 0.0, 0.05])  # 5 cm into the door
    q = planner.ik(below, pp.tool_quat, [pp.q_grasp], base=(st.position, st.yaw))
    assert q is not None
    assert planner.collides(q, (st.position, st.yaw), fingers=True)
    # transfers between consecutive points are collision free
    pp1 = plan.points[1]
    segs = planner.transfer(pp.q_approach, (st.position, st.yaw), plan.stations[pp1.station], pp1)
    assert segs and segs[-1].kind == "joints"
    assert np.allclose(segs[-1].target, pp1.q_approach)


def test_small_door_removed_with_ideal_on_the_analytic_seal():
    result, cell = disassemble(SMALL, "ideal", "analytic")
    cell.close()
    assert result.fraction_removed == 1.0
    assert [p.status for p in result.points] == ["extracted"] * len(result.points)
    for p in result.points:
        assert p.retries == 0
        # straight pull along p, stopped in the success window: about k d there
        assert 0.8 * p.k * p.final_distance < p.peak_force < 1.3 * p.k * p.final_distance
        assert 0 < p.mean_force < p.peak_force
    assert result.peak_force == max(p.peak_force for p in result.points)
    assert result.total_time_s > sum(p.extraction_time_s for p in result.points)


def test_force_limit_in_the_simulation_regrasps_once_then_skips():
    # corners (k 550) need about 140 N by the success window, straight runs (k 300) about 80 N
    door = SMALL.replace(process={"force_limit": 110.0})
    result, cell = disassemble(door, "ideal", "analytic")
    cell.close()
    for p in result.points:
        if p.kind == "corner":
            assert p.status == "skipped" and p.attempts == 2 and p.reason.startswith("force limit")
            assert p.peak_force > 110.0
        else:
            assert p.status == "extracted" and p.attempts == 1
    assert result.fraction_removed == pytest.approx(2 / 6)
    assert [e["state"] for e in result.events].count("retry") == 2 * 4


def test_small_door_peeled_off_with_ideal_on_the_deformable_seal():
    result, cell = disassemble(SMALL, "ideal", "deformable")
    n = len(result.points)
    assert result.attachments_total == n
    assert result.attachments_left == 0  # every attachment let go
    assert cell.seal.attached_count == 0
    assert result.fraction_removed == 1.0
    assert all(p.status in ("extracted", "already_free") for p in result.points)
    extracted = [p for p in result.points if p.status == "extracted"]
    assert extracted
    for p in extracted:
        # the force came from the simulated seal: about k times the release distance
        assert 0.6 * p.k * SMALL.seal.release_distance < p.peak_force < 1.6 * p.k * SMALL.seal.release_distance
    # each attachment let go while its own point was being extracted, in seal order
    released = cell.seal.released_at
    assert np.all(np.isfinite(released)) and np.all(np.diff(released) > 0)
    cell.close()


def test_attachment_holds_below_its_threshold_and_lets_go_beyond():
    from flexdisassembly.planning.cell import DoorCell

    planner = GlobalPlanner(SMALL)
    plan = planner.plan()
    pp = plan.points[0]
    st = plan.stations[pp.station]
    cell = DoorCell(SMALL, "deformable")
    cell.reset(pp.q_grasp, st.position, st.yaw, pp.tool_quat)
    cell.hold(0.2)
    ok, why = cell.grasp(pp.point)
    assert ok, why
    assert cell.attached_count() == len(grasp_points(SMALL))
    phi = math.radians(pp.point.element.phi_deg)
    step = np.array([math.cos(phi), math.sin(phi), 0.0])  # full-speed steps along p (0.05 m each)
    forces = []
    for _ in range(4):  # 0.20 m < release distance 0.25 m
        cell.local_step(step / np.max(np.abs(step)))
        forces.append(cell.observe()[0][3])
    assert cell.seal.attached[0]
    assert forces[-1] > forces[0] > 0
    for _ in range(3):  # past 0.25 m
        cell.local_step(step / np.max(np.abs(step)))
    assert not cell.seal.attached[0]
    assert cell.attached_count() == len(grasp_points(SMALL)) - 1
    assert cell.observe()[0][3] < 0.5 * max(forces)  # the pull drops once the seal is out
    cell.close()


def test_calibration_recovers_k_within_20_percent_and_the_direction():
    refs = {"straight": 2, "corner": 1}
    for kind, i in refs.items():
        p = grasp_points(SMALL)[i]
        assert p.kind == kind
        fit = fit_element(pull_test(SMALL, i), p.element.phi_deg)
        assert abs(fit.k / p.element.k - 1) < 0.20, (kind, fit)
        assert abs(fit.phi_deg - p.element.phi_deg) < 10.0, (kind, fit)
    # the check is not vacuous: a wrongly scaled attachment is caught
    wrong = SMALL.replace(seal={"k_scale": {"straight": 2.0 * SMALL.seal.k_scale["straight"]}})
    fit = fit_element(pull_test(wrong, 2), grasp_points(wrong)[2].element.phi_deg)
    assert fit.k / grasp_points(wrong)[2].element.k - 1 > 0.20


def test_cli_disassemble_prints_tables_and_writes_plain_json(tmp_path, capsys):
    out = tmp_path / "door.json"
    assert cli(["disassemble", "--door", "small", "--local-planner", "ideal", "--json", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "per grasp point" in text and "fraction of seal removed" in text
    data = json.loads(out.read_text())
    assert data["fraction_removed"] == 1.0
    assert data["seal"] == "analytic" and data["local_planner"] == "ideal"
    assert len(data["points"]) == len(grasp_points(SMALL))
    assert {"index", "success", "peak_force", "mean_force", "time_s", "retries"} <= set(data["points"][0])
    assert data["events"][0]["state"] == "start"


def test_cli_disassemble_exits_1_when_points_are_left_and_keeps_the_results(tmp_path, capsys):
    # deg45 pulls 45 deg off every element's direction: it extracts none of the small door's points
    out = tmp_path / "door.json"
    assert cli(["disassemble", "--door", "small", "--local-planner", "deg45", "--json", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    n = len(grasp_points(SMALL))
    data = json.loads(out.read_text())
    assert f"{n - data['points_removed']} of {n} grasp points not removed" in err
    assert data["points_removed"] < n


def test_cli_disassemble_refuses_bad_input(capsys):
    assert cli(["disassemble", "--door", "small", "--local-planner", "no-such-run"]) == 2
    assert "--local-planner: 'no-such-run' is neither a run folder, pretrained:NAME" in capsys.readouterr().err
    assert cli(["disassemble", "--door", "small", "--local-planner", "ideal", "--video", "x.avi"]) == 2
    assert "--video" in capsys.readouterr().err


def test_cli_reports_a_door_it_cannot_plan(tmp_path, capsys):
    door = tmp_path / "far.yaml"
    door.write_text("name: far\ncell:\n  standoff: 0.9\n")  # the base too far from the seal to reach it
    assert cli(["disassemble", "--door", str(door), "--local-planner", "ideal", "--no-progress"]) == 2
    assert "no plan for door 'far'" in capsys.readouterr().err


def test_a_trained_agent_is_a_local_planner(tmp_path):
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.agents import RunConfig, train

    run = tmp_path / "ppo"
    train(RunConfig(algo="ppo", scenario="O", steps=1_024, seed=0), run, progress=False)
    door = SMALL.replace(process={"horizon": 3, "retries": 0})
    result, cell = disassemble(door, str(run), "analytic")
    cell.close()
    assert result.local_planner.startswith("ppo")
    assert all(p.extraction_steps >= 1 for p in result.points)
    assert all(p.status in ("extracted", "skipped") for p in result.points)
