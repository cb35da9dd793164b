"""The sim-gap suite on a tiny budget: same episodes for every controller, table, JSON, figure."""

import json

import numpy as np
import pytest

from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.simgap import parse_cells, run_suite, table_rows
from flexdisassembly.task import TaskConfig


def test_parse_cells():
    assert [c.name for c in parse_cells("noise=0.5,2")] == ["noise 0.5", "noise 2"]
    assert parse_cells("noise=0.5,2")[1].task == {"force_noise_std": 2.0}
    assert parse_cells("delay=2")[0].task == {"force_delay": 2}
    assert parse_cells("robot")[0].sim == "mujoco"
    with pytest.raises(ValueError, match="unknown perturbation 'wind'"):
        parse_cells("wind")
    with pytest.raises(ValueError, match="^force_lag: must be"):
        parse_cells("lag=1.5")


def test_suite_numbers_are_the_evaluations():
    cells = parse_cells("clean") + parse_cells("noise=2") + parse_cells("friction=1")
    result = run_suite(["force_feedback", "ideal"], cells, ["k=100,phi=30"], 6, seed=5)
    for cell in cells:
        cfg = TaskConfig(**cell.task)
        m, _ = evaluate_policy(make_controller("ideal", cfg), "k=100,phi=30", 6, seed=5, config=cfg)
        got = result["results"]["ideal"]["k=100,phi=30"][cell.name]
        assert got["success_rate"] == m["success_rate"] and got["force_ratio_ideal"] == m["force_ratio_ideal"]
    # ideal's path ignores the sensor: same forces clean and noisy; friction adds 1 N on each of its steps
    ideal = result["mean"]["ideal"]
    assert ideal["noise 2"]["mean_force"] == pytest.approx(ideal["clean"]["mean_force"])
    assert ideal["friction 1"]["mean_force"] == pytest.approx(ideal["clean"]["mean_force"] + 1.0)
    cols, rows = table_rows(result)
    assert cols == ["controller | element", "clean", "noise 2", "friction 1"] and len(rows) == 4


def test_simgap_command(tmp_path):
    from flexdisassembly.cli.main import main

    out, fig, md = tmp_path / "s.json", tmp_path / "s.png", tmp_path / "s.md"
    assert main(["simgap", "--controller", "force_feedback", "--controller", "pretrained:universal", "--perturb", "clean",
                 "--perturb", "lag=0.5", "--elements", "k=300,phi=-45", "--episodes", "4", "--json", str(out),
                 "--figure", str(fig), "--markdown", str(md), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert set(data["results"]) == {"force_feedback", "pretrained:universal"}
    assert data["cells"][1]["task"] == {"force_lag": 0.5}
    assert fig.stat().st_size > 10_000
    lines = md.read_text().splitlines()
    assert lines[0] == "| controller | element | clean | lag 0.5 |" and lines[2].startswith("| force_feedback | mean | 1.00 / ")
    assert lines[1] == "|---|---|---|---|"  # one delimiter per rendered column, or Markdown drops the table


def test_suite_robot_column():
    pytest.importorskip("mujoco")
    result = run_suite(["ideal"], parse_cells("clean") + parse_cells("robot"), ["k=300,phi=0"], 1, seed=0)
    got = result["results"]["ideal"]["k=300,phi=0"]
    assert got["clean"]["success_rate"] == 1.0
    assert got["robot"]["mean_force"] != got["clean"]["mean_force"]  # the arm's own force, not the model's
    assert np.isfinite(got["robot"]["force_ratio_ideal"])


def test_a_robust_runs_training_ranges_are_not_its_test_task(tmp_path):
    from flexdisassembly.agents.run_config import RunConfig
    from flexdisassembly.evaluation.runs import evaluation_config

    rc = RunConfig(algo="ppo", task={"force_noise_std": [0.0, 2.0], "force_lag": 0.2, "horizon": 40})
    cfg = evaluation_config(rc)
    assert (cfg.force_noise_std, cfg.force_lag, cfg.horizon) == (0.0, 0.2, 40)
    assert evaluation_config(rc, task={"force_bias_std": 1.0}).force_bias_std == 1.0


def test_robot_mean_leaves_out_infeasible_elements():
    """An element the feasibility map calls infeasible is marked in the table and left out of
    the robot cell's mean; the analytic cells keep every element."""
    from flexdisassembly.evaluation.simgap import mean_over_elements

    def m(s, f, **extra):
        return dict(success_rate=s, force_ratio_ideal=f, mean_reward=0.0, mean_force=1.0, max_force=2.0, **extra)

    results = {"ideal": {"k=300,phi=0": {"clean": m(1.0, 1.0), "robot": m(1.0, 1.1)},
                         "k=1500,phi=-85": {"clean": m(1.0, 1.0), "robot": m(0.0, 1.5, infeasible=True)}}}
    mean = mean_over_elements(results)["ideal"]
    assert mean["robot"]["success_rate"] == 1.0 and mean["robot"]["force_ratio_ideal"] == pytest.approx(1.1)
    assert mean["clean"]["success_rate"] == 1.0
    result = {"controllers": ["ideal"], "cells": [{"name": "clean"}, {"name": "robot"}], "results": results, "mean": {
        "ideal": mean}}
    rows = table_rows(result)[1]
    assert rows[1] == ["ideal | k=1500,phi=-85", "1.00 / 1.00", "0.00 / 1.50 (infeasible)"]


def test_motion_cell_is_the_identified_offset():
    (cell,) = parse_cells("motion")
    assert cell.task == {"force_motion_gain": -40.0} and cell.name == "motion -40"
