"""ROS 2 nodes over DDS, inside a loopback-only network namespace (skipped where one
cannot be made, or without the ros extra)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="the ros extra (rclpy wheels) is not installed")

from flexdisassembly.ros2 import netns

FLAGS, WHY = netns.namespace_flags()
pytestmark = pytest.mark.skipif(FLAGS is None, reason=f"no loopback-only network namespace: {WHY}")
PROBE = Path(__file__).with_name("ros2_probe.py")


def _probe(mode: str) -> dict:
    out = subprocess.run(netns.isolated_command([sys.executable, str(PROBE), mode]), env=netns.isolated_env(),
                         capture_output=True, text=True, timeout=150)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("PROBE ")]
    assert out.returncode == 0 and lines, out.stdout[-3000:] + out.stderr[-3000:]
    return json.loads(lines[-1][len("PROBE "):])


def test_an_extraction_succeeds_over_dds(tmp_path):
    out = tmp_path / "demo.json"
    res = subprocess.run([sys.executable, "-m", "flexdisassembly.cli.main", "ros2", "demo", "--policy", "force_feedback",
                          "--scenario", "k=1500,phi=-85", "--episodes", "2", "--rate", "50", "--json", str(out)],
                         capture_output=True, text=True, timeout=150)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    data = json.loads(out.read_text())
    assert data["metrics"]["success_rate"] == 1.0 and data["metrics"]["episodes"] == 2
    assert data["metrics"]["max_force"] <= 600  # the controller's default shield
    assert data["loop"]["period_ms"]["n"] >= 98 and 0 < data["loop"]["compute_ms"]["p50"] < 20


def test_a_killed_sim_makes_the_controller_hold_within_its_watchdog_time():
    res = _probe("killed-sim")
    assert res["held"], res
    # the watchdog time, plus up to a control period (50 ms at 20 Hz) to notice, plus scheduling on a busy machine
    assert res["delay_s"] <= res["watchdog_s"] + 0.35, res
    assert "no" in res["reason"] and "message" in res["reason"] or "not applied" in res["reason"], res


def test_a_nan_wrench_is_refused_and_the_position_held():
    res = _probe("nan-wrench")
    assert res["held"] and res["moved_before"], res
    assert "non-finite" in res["reason"] and res["refused"]["wrench"] >= 1, res
    assert res["held_target_error_m"] is not None and res["held_target_error_m"] < 1e-9, res
    assert res["resumed"] and res["final_state"] == "running", res


def test_bad_demo_settings_are_refused_before_anything_starts(capsys):
    from flexdisassembly.cli.main import main

    assert main(["ros2", "demo", "--policy", "force_feedback", "--scenario", "S", "--shield", "-5"]) == 2
    assert "--force-limit" in capsys.readouterr().err
    assert main(["ros2", "controller", "--policy", "force_feedback", "--rate", "0"]) == 2
    assert "--rate" in capsys.readouterr().err
