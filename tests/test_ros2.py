"""ROS 2 nodes over DDS, inside a loopback-only network namespace (skipped where one
cannot be made, or without the ros extra)."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="the ros extra (rclpy wheels) is not installed")

from flexdisassembly.ros2 import netns
from flexdisassembly.ros2 import params as P
from flexdisassembly.ros2.launch import PARAMS_FILE

FLAGS, WHY = netns.namespace_flags()
pytestmark = pytest.mark.skipif(FLAGS is None, reason=f"no loopback-only network namespace: {WHY}")
PROBE = Path(__file__).with_name("ros2_probe.py")
CLI = [sys.executable, "-m", "flexdisassembly.cli.main"]


def _probe(mode: str) -> dict:
    out = subprocess.run(netns.isolated_command([sys.executable, str(PROBE), mode]), env=netns.isolated_env(),
                         capture_output=True, text=True, timeout=150)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("PROBE ")]
    assert out.returncode == 0 and lines, out.stdout[-3000:] + out.stderr[-3000:]
    assert "Traceback" not in out.stderr, out.stderr[-3000:]  # no node died with one, on the way out either
    return json.loads(lines[-1][len("PROBE "):])


def _demo(tmp_path, *args, timeout=240) -> dict:
    out = tmp_path / "demo.json"
    res = subprocess.run(CLI + ["ros2", "demo", *args, "--json", str(out)], capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return json.loads(out.read_text())


def test_an_extraction_succeeds_over_dds(tmp_path):
    data = _demo(tmp_path, "--policy", "force_feedback", "--scenario", "k=1500,phi=-85", "--episodes", "2", "--rate", "50")
    assert data["metrics"]["success_rate"] == 1.0 and data["metrics"]["episodes"] == 2
    assert data["metrics"]["max_force"] <= 600  # the controller's default shield
    assert data["loop"]["period_ms"]["n"] >= 98 and 0 < data["loop"]["compute_ms"]["p50"] < 20


def test_the_shield_holds_a_privileged_controller_told_the_scenarios_direction(tmp_path):
    data = _demo(tmp_path, "--policy", "deg45", "--scenario", "k=1500,phi=60", "--episodes", "1", "--rate", "50")
    assert 550 < data["metrics"]["max_force"] <= 600, data["metrics"]  # 853.6 N unshielded (docs/deployment.md)


def test_two_cells_in_two_namespaces_run_side_by_side(tmp_path):
    data = _demo(tmp_path, "--policy", "force_feedback", "--scenario", "k=800,phi=45", "--episodes", "2", "--rate", "50",
                 "--cells", "2")
    assert data["cells"] == ["/cell1", "/cell2"] and data["per_cell_success"] == [1.0, 1.0], data["per_cell_success"]
    assert data["metrics"]["episodes"] == 4


@pytest.mark.parametrize("policy", ["pretrained:universal", "onnx"])
def test_the_demo_runs_on_the_mujoco_robot(tmp_path, policy):
    pytest.importorskip("mujoco")
    if policy == "onnx":
        pytest.importorskip("onnxruntime")
        policy = str(tmp_path / "universal.onnx")
        res = subprocess.run(CLI + ["export", "pretrained:universal", "--out", policy], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr[-2000:]
    data = _demo(tmp_path, "--policy", policy, "--scenario", "k=800,phi=45", "--episodes", "1", "--sim", "mujoco")
    assert data["env"] == "mujoco" and data["metrics"]["success_rate"] == 1.0, data["metrics"]
    assert data["metrics"]["max_force"] <= 600


def test_a_killed_sim_makes_the_controller_hold_within_its_watchdog_time():
    res = _probe("killed-sim")
    assert res["held"], res
    # by the controller's own clock: the watchdog time, plus up to a control period (50 ms at 20 Hz) to notice,
    # plus scheduling on a busy machine
    assert res["decided_s"] is not None and res["decided_s"] <= res["watchdog_s"] + 0.35, res
    # the probe's receipt adds the DDS delivery after the killed peer: once in CI 0.995 s against a 0.295 s
    # decision (and up to 3.34 s in the params test's watchdog hold), so it is bounded loosely
    assert res["decided_s"] <= res["delay_s"] <= res["watchdog_s"] + 5.0, res
    assert "no" in res["reason"] and "message" in res["reason"] or "not applied" in res["reason"], res


def test_a_nan_wrench_from_a_best_effort_publisher_is_refused_and_the_position_held():
    res = _probe("nan-wrench")  # the probe publishes with the sensor-data QoS, as an F/T driver does
    assert res["held"] and res["moved_before"], res
    assert "non-finite" in res["reason"] and res["refused"] >= 1, res
    assert res["held_target_error_m"] is not None and res["held_target_error_m"] < 1e-9, res
    assert res["resumed"] and res["final_state"] == "running", res


def test_parameters_set_during_extractions_take_effect_or_are_refused():
    res = _probe("params")
    # the shield limit lowered to 200 N mid-pull (deg45 alone reaches 524 N here): from the change's first tick on
    # (one target may have been in flight), no step's true force exceeds it, and the shield holds it near the limit
    assert res["set_limit"] == [[True, ""]], res
    after = res["force"][res["limit_step"] + 2:]
    assert max(after) <= 200.0 + 1e-6 and max(after) > 0.9 * 200.0, (res["limit_step"], res["force"])
    # out of range: refused by the descriptor, old value kept; shield off and policy settings refused mid-pull
    assert not res["out_of_range"][0][0] and "out of range" in res["out_of_range"][0][1], res
    assert not res["off_mid_pull"][0][0] and "cannot be turned off" in res["off_mid_pull"][0][1], res
    assert not res["idle_mid_pull"][0][0] and "between extractions" in res["idle_mid_pull"][0][1], res
    assert res["limit_after_refusals"] == 200.0 and res["step_size_after_refusal"] == 0.05, res
    # between extractions: a policy that cannot load is refused (the old one kept); a good one runs next
    assert not res["bad_policy"][0] and "cannot load" in res["bad_policy"][1] and res["policy_after_refusal"] == "deg45"
    assert res["new_policy"] == [True, ""] and res["policy_after"] == "force_feedback", res
    # the watchdog raised to 1 s: a killed sim is held after 1 s, not the 0.25 s the controller started with,
    # by the controller's own clock (hold_since; the period at 10 Hz and scheduling on top)
    assert res["watchdog_hold_decided_s"] is not None and 0.95 <= res["watchdog_hold_decided_s"] <= 1.0 + 0.35, res
    # the probe's receipt adds the DDS delivery after the killed peer: up to 3.34 s after the kill in CI (and
    # 2.75 s once in 6 idle runs; not traced further), so it is bounded loosely and from below only by the decision
    assert res["watchdog_hold_decided_s"] <= res["watchdog_hold_delay_s"] <= 1.0 + 5.0, res


def test_the_controller_is_a_lifecycle_node_with_qos_and_diagnostics():
    res = _probe("lifecycle")
    assert res["states"] == ["unconfigured", "inactive", "active", "inactive"], res
    assert "unconfigured" in res["start_unconfigured"] and "inactive" in res["start_inactive"], res
    assert res["targets_before_active"] == 0, res  # commands nothing until activated
    # the rate, live: 20 -> 50 Hz mid-extraction (median period of the targets before and after)
    assert res["set_rate"] == [[True, ""]] and 0.045 < res["period_before_s"] < 0.06, res
    assert 0.015 < res["period_after_s"] < 0.03, res
    # deactivate mid-extraction: one target at the last valid pose, then nothing although sensor data keeps coming
    assert res["hold_target_error_m"] < 1e-9 and res["targets_after_deactivate"] == 0, res
    assert res["after_deactivate"]["state"] == "stopped" and res["after_deactivate"]["lifecycle"] == "inactive", res
    d = res["diagnostics"]
    assert d["state"] == "running" and d["lifecycle"] == "active" and d["level"] == 0, d
    assert abs(d["force_N"] - res["sensor_force_N"]) < 1e-6 and d["force_limit_N"] == 600.0, d
    assert abs(d["shield_margin_N"] - (600.0 - d["force_N"])) < 1e-6, d
    assert res["qos"]["ft_sensor"][0] == res["qos"]["tool_pose"][0] == "BEST_EFFORT", res["qos"]
    assert res["qos"]["target_pose"][0] == res["qos"]["diagnostics"][0] == "RELIABLE", res["qos"]


def test_an_error_in_a_tick_holds_the_cell_and_deactivates_the_controller():
    res = _probe("tick-error")
    assert res["error"] and res["error"]["level"] == 2 and "injected failure" in res["error"]["reason"], res
    assert res["lifecycle"] == "inactive", res
    assert res["hold_target_error_m"] < 1e-9 and res["targets_after"] == 0, res


def test_ros_args_reach_rclpy_and_the_cell_comes_up_as_a_launch_file_would():
    res = _probe("names")  # `ros2 cell ... --ros-args -r __ns:=/cell7 -p force_limit:=300.0 -r target_pose:=...`
    assert res["force_limit"] == 300.0 and res["control_rate"] == 20.0, res  # -p over the shipped params file
    for topic in ("/cell7/ft_sensor", "/cell7/tool_pose", "/arm/cartesian_target", "/cell7/diagnostics"):
        assert topic in res["topics"], res["topics"]
    assert "/cell7/target_pose" not in res["topics"], res["topics"]  # -r target_pose:=/arm/cartesian_target
    assert "/cell7/flexdis_controller/change_state" in res["services"] and "/cell7/flexdis_sim/reset" in res["services"]
    assert res["done"] and res["success"], res
    assert res["cell_exit_s"] < 10, res  # SIGTERM: both nodes and the cell are gone
    last = res["last_status"]  # ... the controller holding the cell first, mid-extraction
    assert last["lifecycle"] == "finalized" and last["state"] == "stopped", last


def test_a_node_that_exits_is_reported_at_once_with_its_own_error():
    res = _probe("node-error")
    assert res["error"] and "horizon" in res["error"] and "allowed: [1, 10000]" in res["error"], res
    assert res["after_s"] < 30, res  # not the 60 s service timeout


def _descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


@pytest.mark.parametrize("command", ["demo", "cell"])
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_no_node_outlives_the_command(command, sig):
    args = ["--policy", "force_feedback", "--scenario", "k=800,phi=45"]
    if command == "demo":
        cmd = CLI + ["ros2", "demo", *args, "--episodes", "100"]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    else:
        cmd = netns.isolated_command(CLI + ["ros2", "cell", *args])
        proc = subprocess.Popen(cmd, env=netns.isolated_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the sim and the controller run
            kids = _descendants(proc.pid)
            lines = [_cmdline(k) for k in kids]
            if any("ros2 sim" in ln for ln in lines) and any("ros2 controller" in ln for ln in lines):
                break
            time.sleep(0.2)
        assert kids, "the nodes did not start"
        time.sleep(3.0)  # let them come up and talk
        kids = _descendants(proc.pid)
        proc.send_signal(sig)
        proc.wait(timeout=30)
        t = time.monotonic()
        while any(_alive(k) for k in kids) and time.monotonic() - t < 10:
            time.sleep(0.1)
        left = [(k, _cmdline(k)) for k in kids if _alive(k)]
        assert not left, f"{command} left after {signal.Signals(sig).name}: {left}"
    finally:
        for k in [proc.pid] + kids:  # only the processes this test started
            if _alive(k):
                try:
                    __import__("os").kill(k, signal.SIGKILL)
                except OSError:
                    pass


@pytest.mark.parametrize("argv, field", [
    (["ros2", "demo", "--policy", "force_feedback", "--scenario", "S", "--seed", "-7"], "--seed"),
    (["ros2", "sim", "--seed", "-1"], "--seed"),
    (["ros2", "demo", "--policy", "GARBAGE", "--scenario", "S"], "policy"),
    (["ros2", "controller", "--policy", "GARBAGE"], "policy"),
    (["ros2", "cell", "--policy", "GARBAGE"], "policy"),
    (["ros2", "demo", "--policy", "force_feedback", "--scenario", "S", "--shield", "-5"], "--force-limit"),
    (["ros2", "controller", "--policy", "force_feedback", "--rate", "0"], "--rate"),
])
def test_bad_settings_are_one_line_at_once(tmp_path, argv, field):
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"\x08\x01not a protobuf" * 20)
    argv = [str(garbage) if a == "GARBAGE" else a for a in argv]
    t = time.monotonic()
    res = subprocess.run(CLI + argv, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert "error:" in last and field in last, res.stderr
    assert time.monotonic() - t < 20, "not at once"


def test_the_shipped_parameters_file_and_the_docs_table_match_the_parameters():
    assert PARAMS_FILE.read_text() == P.yaml_text()
    doc = (Path(__file__).parents[1] / "docs" / "deployment.md").read_text()
    assert P.markdown_table() in doc
