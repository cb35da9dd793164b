"""Shipped policies: ``pretrained:NAME`` wherever a run folder is accepted, and the card script."""

import json
import subprocess
import sys
from fnmatch import fnmatch
from pathlib import Path

import numpy as np
import pytest
import tomllib

from flexdisassembly.agents import load_run_policy
from flexdisassembly.agents.pretrained import (
    PretrainedError,
    card_summary,
    is_packaged,
    list_pretrained,
    pretrained_path,
    pretrained_root,
    resolve_run_dir,
)
from flexdisassembly.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
NAME = "ppo_paper_OO"


def _snapshot(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*")}


def test_shipped_policy_is_listed_and_resolves():
    assert NAME in list_pretrained()
    d = pretrained_path(NAME)
    assert sorted(p.name for p in d.iterdir()) == ["card.md", "policy.npz", "result.json", "run.yaml"]
    assert resolve_run_dir(f"pretrained:{NAME}") == d and is_packaged(d)
    assert resolve_run_dir("runs/x") == Path("runs/x") and not is_packaged(ROOT)
    assert card_summary(NAME).startswith("PPO, paper observation")


def test_unknown_name_lists_the_available_ones(capsys):
    with pytest.raises(PretrainedError) as info:
        load_run_policy("pretrained:nope")
    assert str(info.value) == f"pretrained: unknown policy 'nope'; available: {', '.join(list_pretrained())}"
    assert main(["evaluate", "pretrained:nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"flexdis evaluate: error: pretrained: unknown policy 'nope'; available: {', '.join(list_pretrained())}"


def test_pretrained_loads_and_evaluates_without_writing_into_the_package(tmp_path):
    before = _snapshot(pretrained_root())
    policy = load_run_policy(f"pretrained:{NAME}")
    policy.reset(2)
    a = policy(np.zeros((2, 5), dtype=np.float32), {})
    assert a.shape == (2, 3) and np.all(np.abs(a) <= 1)
    out = tmp_path / "eval.json"
    assert main(["evaluate", f"pretrained:{NAME}", "--test", "SS", "--test", "heldout", "--episodes", "5",
                 "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    (per_test,) = res["runs"].values()
    assert len(per_test) == 10 and 0.0 <= per_test["SS"]["success_rate"] <= 1.0
    # the same numbers as evaluating the policy directly, and nothing cached in the package
    from flexdisassembly.evaluation.evaluate import evaluate_policy

    direct, _ = evaluate_policy(load_run_policy(f"pretrained:{NAME}"), "SS", 5)
    assert per_test["SS"]["mean_reward"] == pytest.approx(direct["mean_reward"])
    assert _snapshot(pretrained_root()) == before


def test_render_and_local_planner_accept_pretrained():
    """``render``, the door planner and ROS 2 resolve names through the one resolver."""
    from flexdisassembly.cli import cmd_render
    from flexdisassembly.deployment.policy import load_policy
    from flexdisassembly.planning.local_planner import make_local_planner
    from flexdisassembly.ros2 import policy_runtime

    assert cmd_render.load_policy is load_policy and policy_runtime.load_policy is load_policy
    lp = make_local_planner(f"pretrained:{NAME}")
    assert lp.kind == "agent" and lp.name == NAME  # the door JSON names the run folder, as before
    obs = np.zeros((1, 5), np.float32)
    lp.reset()
    np.testing.assert_array_equal(lp.policy(obs), load_policy(f"pretrained:{NAME}")(obs))
    assert make_local_planner("force_feedback").name == "force_feedback"
    with pytest.raises(FileNotFoundError, match=r"^--local-planner: 'nowhere' is neither"):
        make_local_planner("nowhere")
    with pytest.raises(PretrainedError, match="available"):
        make_local_planner("pretrained:nope")


def test_flexdis_pretrained_lists_with_card_line(capsys):
    assert main(["pretrained"]) == 0
    out = capsys.readouterr().out
    assert f"pretrained:{NAME}" in out and "PPO" in out


def test_package_data_globs_ship_the_policy_files():
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["flexdisassembly"]
    pkg = ROOT / "src" / "flexdisassembly"
    for f in pretrained_path(NAME).iterdir():
        rel = f.relative_to(pkg).as_posix()
        assert any(fnmatch(rel, g) for g in globs), rel


def test_card_script_copies_only_the_needed_files_and_tabulates_every_scenario(tmp_path):
    src = tmp_path / "run"
    src.mkdir()
    for f in pretrained_path(NAME).iterdir():
        (src / f.name).write_bytes(f.read_bytes())
    (src / "curve.csv").write_text("step,x\n")  # must not be shipped
    dest = tmp_path / "pretrained"
    r = subprocess.run([sys.executable, str(ROOT / "studies" / "pretrained_card.py"), "--run", str(src), "--name",
                        "tiny", "--episodes", "3", "--dest", str(dest)], capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    shipped = dest / "tiny"
    assert sorted(p.name for p in dest.iterdir()) == ["tiny"]
    assert sorted(p.name for p in shipped.iterdir()) == ["card.md", "policy.npz", "result.json", "run.yaml"]
    assert (shipped / "policy.npz").read_bytes() == (src / "policy.npz").read_bytes()
    card = (shipped / "card.md").read_text()
    from flexdisassembly.scenarios import SCENARIO_SETS

    for s in SCENARIO_SETS["table2"] + SCENARIO_SETS["heldout"]:
        assert f"| {s} |" in card
    assert "flexdis train --algo ppo --scenario OO --steps 300000 --seed 0 --backend jax" in card
    assert "2% noise" in card
    from flexdisassembly.evaluation.evaluate import evaluate_policy

    m, _ = evaluate_policy(load_run_policy(shipped), "UU", 3)
    assert f"| table2 | UU | {m['success_rate']:.2f} | {m['mean_reward']:.3f} | {m['force_ratio_ideal']:.2f} |" in card
    bad = subprocess.run([sys.executable, str(ROOT / "studies" / "pretrained_card.py"), "--run", str(tmp_path),
                          "--name", "x", "--dest", str(dest)], capture_output=True, text=True, timeout=120, check=False)
    assert bad.returncode != 0 and "not a finished run folder" in bad.stderr


def test_evaluate_run_never_caches_a_shipped_policy():
    from flexdisassembly.evaluation.runs import evaluate_run

    before = _snapshot(pretrained_root())
    m = evaluate_run(f"pretrained:{NAME}", "OO", 3)
    assert set(m) >= {"success_rate", "mean_reward", "force_ratio_ideal"}
    with pytest.raises(ValueError, match="is a shipped policy"):
        evaluate_run(f"pretrained:{NAME}", "OO", 3, keep_rollout=True)
    assert _snapshot(pretrained_root()) == before


def test_card_sim_gap_section_and_its_table_stays_out_of_the_header(tmp_path):
    """A robust policy's card carries the sim-gap suite's table and command; the metadata
    header is read from the evaluation table only."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("pretrained_card", ROOT / "studies" / "pretrained_card.py")
    card = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(card)
    md = tmp_path / "simgap.md"
    md.write_text("| controller | element | clean |\n|---|---|\n| x | mean | 1.00 / 1.07 |\n")
    section = card.simgap_section(str(md), "flexdis simgap --controller x")
    assert section[1] == "## Sim gap" and "flexdis simgap --controller x" in section and section[-1].endswith("1.07 |")
    assert card.simgap_section(None, "") == []
    body = ("| set | scenario | success | mean reward | force / ideal | success, 2% noise |\n|---|---|---|---|---|---|\n"
            "| table2 | SS | 1.00 | 0.900 | 1.05 | 0.98 |\n\n" + "\n".join(section) + "\n")
    assert card.table_rows(body) == [("table2", "SS", {"success_rate": 1.0, "mean_reward": 0.9, "force_ratio_ideal": 1.05,
                                                         "success_rate_noise": 0.98})]
