"""Run folders: one result.json schema for both agent backends, old folders still read,
the same-run guard (issue 13, part 2)."""

import json
import math

import pytest
import yaml

from flexdisassembly.agents import load_run_policy
from flexdisassembly.agents.pretrained import list_pretrained, resolve_run_dir
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import (
    RESULT_FIELDS,
    check_same_run,
    is_finished,
    make_result,
    read_result,
    upgrade_result,
    write_result,
)
from flexdisassembly.cli.main import main

MEASURED = {"steps": 128, "wall_s": 2.0, "steps_per_s": 64.0, "train_s": 2.0, "compile_s": None, "seeds_in_program": 1,
            "aggregate_steps_per_s": 64.0, "resumed_from": None, "final_training_success_rate": 0.5,
            "final_training_mean_reward": 0.25}


def test_make_result_has_every_field_in_order_and_no_nan():
    rc = RunConfig(algo="ppo", scenario="k=200,phi=0", steps=128, seed=3, backend="jax")
    r = make_result(rc, **{**MEASURED, "final_training_success_rate": float("nan"), "resumed_from": 0})
    assert list(r) == list(RESULT_FIELDS)
    assert (r["algo"], r["scenario"], r["seed"], r["backend"]) == ("ppo", "SS", 3, "jax")
    assert r["final_training_success_rate"] is None and r["resumed_from"] is None  # never NaN; 0: not resumed
    with pytest.raises(ValueError, match="^result: missing train_s"):
        make_result(rc, **{k: v for k, v in MEASURED.items() if k != "train_s"})
    with pytest.raises(ValueError, match="^result: unknown resumed_from_step"):
        make_result(rc, **MEASURED, resumed_from_step=5)


def test_written_result_reads_back_equal(tmp_path):
    rc = RunConfig(algo="sac", scenario="O", steps=128, seed=0)
    rc.save(tmp_path)
    r = make_result(rc, **{**MEASURED, "resumed_from": 64})
    assert not is_finished(tmp_path)
    write_result(tmp_path, r)
    assert is_finished(tmp_path) and read_result(tmp_path) == r


def test_old_results_read_in_todays_schema(tmp_path):
    # an SB3 result of an earlier version: five keys, nothing about the run itself
    RunConfig(algo="ddpg", scenario="k=200,phi=0", steps=64, seed=7).save(tmp_path)
    (tmp_path / "run.yaml").write_text((tmp_path / "run.yaml").read_text().replace("scenario: SS", "scenario: k=200,phi=0"))
    (tmp_path / "result.json").write_text(json.dumps(
        {"steps": 64, "wall_s": 1.0, "steps_per_s": 64.0, "resumed_from": None, "backend": "sb3"}))
    r = read_result(tmp_path)
    assert list(r) == list(RESULT_FIELDS)
    assert (r["algo"], r["scenario"], r["seed"], r["backend"], r["steps"]) == ("ddpg", "SS", 7, "sb3", 64)
    assert r["compile_s"] is None and r["resumed_from"] is None
    # a JAX result of an earlier version: resumed_from_step (0 when fresh)
    assert upgrade_result({"resumed_from_step": 4_096})["resumed_from"] == 4_096
    assert upgrade_result({"resumed_from_step": 0})["resumed_from"] is None
    assert "resumed_from_step" not in upgrade_result({"resumed_from_step": 0, "extra": 1})
    assert upgrade_result({"extra": 1})["extra"] == 1  # keys outside the schema are kept


@pytest.mark.parametrize("name", list_pretrained())
def test_shipped_pretrained_folders_still_load(name):
    d = resolve_run_dir(f"pretrained:{name}")
    raw = json.loads((d / "result.json").read_text())
    r = read_result(d)  # shipped by an earlier version (resumed_from_step): read in today's schema
    assert "resumed_from_step" not in r
    assert list(r)[: len(RESULT_FIELDS)] == list(RESULT_FIELDS)
    assert r["resumed_from"] is None and r["backend"] == "jax" and r["steps"] == raw["steps"]
    assert RunConfig.load(d).scenario.canonical() == r["scenario"]
    assert load_run_policy(f"pretrained:{name}") is not None


def test_same_run_guard(tmp_path):
    rc = RunConfig(algo="ppo", scenario="S", steps=100, seed=0)
    check_same_run(tmp_path / "new", rc)  # no run.yaml: a new folder
    rc.save(tmp_path)
    check_same_run(tmp_path, RunConfig(algo="ppo", scenario="k=200,phi=0", steps=100, seed=0))  # the same scenario
    with pytest.raises(ValueError, match="holds a different run"):
        check_same_run(tmp_path, RunConfig(algo="ppo", scenario="O", steps=100, seed=0))


def test_sb3_writes_the_schema(tmp_path):
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.agents import train

    rc = RunConfig(algo="ppo", scenario="S", steps=64, seed=0,
                   hyperparameters={"n_envs": 1, "n_steps": 64, "batch_size": 32, "n_epochs": 1})
    r = train(rc, tmp_path, progress=False)
    assert list(r) == list(RESULT_FIELDS)
    assert (r["backend"], r["seeds_in_program"], r["compile_s"], r["resumed_from"]) == ("sb3", 1, None, None)
    assert r["steps"] >= 64 and r["train_s"] == r["wall_s"] > 0
    assert 0 <= r["final_training_success_rate"] <= 1 and math.isfinite(r["final_training_mean_reward"])
    assert train(rc, tmp_path, progress=False) == r  # finished: read back, equal


def test_train_reports_that_a_jax_run_resumed(tmp_path, capsys):
    """`flexdis train` said "resumed from N" only for SB3 (JAX wrote another key); a
    finished JAX folder of an earlier version (resumed_from_step) is read as resumed too."""
    pytest.importorskip("jax")
    pytest.importorskip("optax")
    out = tmp_path / "run"
    argv = ["train", "--algo", "ppo", "--backend", "jax", "--steps", "4096", "--out", str(out), "--quiet"]
    rc = RunConfig(algo="ppo", scenario="SS", steps=4096, seed=0, backend="jax")
    out.mkdir()
    rc.save(out)
    (out / "policy.npz").write_bytes(b"")
    old = {"algo": "ppo", "scenario": "SS", "seed": 0, "backend": "jax", "steps": 4096, "wall_s": 2.0,
           "steps_per_s": 2048.0, "resumed_from_step": 2048}
    (out / "result.json").write_text(json.dumps(old))
    assert main(argv) == 0
    assert "resumed from 2,048" in capsys.readouterr().out
    assert yaml.safe_load((out / "run.yaml").read_text()) == rc.to_dict()
