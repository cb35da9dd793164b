"""The typed run spec (agents/run_config.py, agents/agent_config.py): parsed and checked
once, carried by the jobs as typed objects, each config file parsed once per process."""

from __future__ import annotations

import pickle
from collections import Counter
from pathlib import Path

import pytest

from flexdisassembly import validation
from flexdisassembly.agents import run_config
from flexdisassembly.agents.run_config import RunConfig, agent_config_dir
from flexdisassembly.agents.run_folder import RESULT_FIELDS, make_result, write_result


@pytest.fixture
def parses(monkeypatch):
    """Every YAML parse through the checked loader, by the file it came from."""
    seen: Counter[str] = Counter()
    real = validation.parse_yaml

    def counting(text, what, source=""):
        seen[str(Path(source).resolve()) if source else "<text>"] += 1
        return real(text, what, source)

    monkeypatch.setattr(validation, "parse_yaml", counting)
    monkeypatch.setattr(run_config, "_PARSED", {})  # this process's parses start here
    return seen


def _fake_train_seeds(configs, dirs, **kwargs):
    """Write what a finished run writes that the plan and the tables read (run.yaml, result.json)."""
    out = []
    for rc, d in zip(configs, dirs):
        assert isinstance(rc, RunConfig)  # the job carried the typed object
        Path(d).mkdir(parents=True, exist_ok=True)
        rc.save(d)
        (Path(d) / "policy.npz").write_bytes(b"not read: the evaluation is faked too")  # its digest keys the cache
        values = {k: None for k in RESULT_FIELDS if k not in ("algo", "scenario", "seed", "backend")}
        values.update(steps=rc.steps, resumed_from=0)
        write_result(d, make_result(rc, **values))
        out.append(values)
    return out


def test_reproduce_parses_each_config_once_per_process(tmp_path, parses, monkeypatch):
    """`reproduce table2 --quick` (training and evaluation faked, the plan, the jobs and the
    tables' readers real) parses each shipped agent config, and each run's run.yaml, once."""
    from flexdisassembly.agents import jax_backend
    from flexdisassembly.cli.main import main
    from flexdisassembly.experiments import jobs

    monkeypatch.setattr(jax_backend, "train_seeds", _fake_train_seeds, raising=False)
    monkeypatch.setattr(jax_backend, "__getattr__", lambda name: _fake_train_seeds, raising=False)
    monkeypatch.setattr(jobs, "evaluate_run", lambda run_dir, *a, **k: RunConfig.load(run_dir) and {})
    argv = ["reproduce", "table2", "--quick", "--backend", "jax", "--seeds", "2", "--steps", "100",
            "--episodes", "1", "--workers", "1", "--quiet", "--config", "ppo=ppo_tuned", "--out", str(tmp_path / "out")]
    assert main(argv) == 0
    shipped = {str((agent_config_dir() / f"{a}.yaml").resolve()) for a in ("sac", "ddpg", "ppo", "ppo_tuned")}
    run_yamls = {str(p.resolve()) for p in (tmp_path / "out" / "runs").rglob("run.yaml")}
    assert len(run_yamls) == 3 * 2 * 2  # 3 algorithms x 2 training scenarios x 2 seeds
    assert shipped <= set(parses) and run_yamls <= set(parses), set(parses)
    twice = {k: n for k, n in parses.items() if n > 1}
    assert not twice, f"parsed more than once in this process: {twice}"


def test_a_train_job_travels_without_a_parse(tmp_path, parses):
    """A pool worker gets the typed run by pickle: no YAML parsed there to rebuild it."""
    from flexdisassembly.experiments.jobs import TrainJob

    job = TrainJob(((RunConfig(algo="sac", steps=10, backend="jax"), str(tmp_path / "r")),))
    parses.clear()
    again = pickle.loads(pickle.dumps(job))
    assert not parses
    rc = again.runs[0][0]
    assert rc == job.runs[0][0] and rc.hyperparameters.batch_size == 256 and rc.scenario.canonical() == "SS"
    with pytest.raises(TypeError, match="runs: a TrainJob carries RunConfig objects, got dict"):
        TrainJob(((rc.to_dict(), str(tmp_path)),))


def test_a_changed_file_is_parsed_again(tmp_path, parses):
    path = tmp_path / "run.yaml"
    RunConfig(algo="ppo", steps=10).save(tmp_path)
    assert RunConfig.load(path).steps == 10 and RunConfig.load(path).steps == 10
    assert parses[str(path.resolve())] == 1
    RunConfig(algo="ppo", steps=20).save(tmp_path)
    assert RunConfig.load(path).steps == 20 and parses[str(path.resolve())] == 2


def test_run_yaml_writes_back_the_keys_as_written(tmp_path):
    rc = RunConfig(algo="ppo", steps=10, hyperparameters={"gamma": 1, "net_arch": [8]})
    assert rc.hyperparameters.gamma == 1.0 and isinstance(rc.hyperparameters.gamma, float)  # typed: a float
    assert rc.hyperparameters.net_arch == (8,)
    written = rc.to_dict()["hyperparameters"]
    assert written["gamma"] == 1 and isinstance(written["gamma"], int) and written["net_arch"] == [8]  # as written
    assert rc.hyperparameters == written and rc.hyperparameters != {**written, "gamma": 0.5}  # a mapping: as written
    rc.save(tmp_path)
    assert RunConfig.load(tmp_path).same_run(rc)


def test_backend_constraints_are_checked_once_at_the_run():
    with pytest.raises(ValueError, match=r"^hyperparameters: train_freq must be 1 .* on the JAX backend, got 4$"):
        RunConfig(algo="sac", backend="jax", hyperparameters={"train_freq": 4})
    assert RunConfig(algo="sac", backend="sb3", hyperparameters={"train_freq": [4, "step"]}).hyperparameters.train_freq
    with pytest.raises(ValueError, match="'force_shaping' is not a ppo setting .*--backend jax"):
        RunConfig(algo="ppo", backend="sb3", hyperparameters={"force_shaping": 0.1})
    cfg = RunConfig(algo="ddpg", backend="jax").hyperparameters
    assert RunConfig(algo="ddpg", backend="jax", hyperparameters=cfg).hyperparameters is cfg  # not parsed again
    with pytest.raises(ValueError, match="a ddpg config given for algo 'sac'"):
        RunConfig(algo="sac", hyperparameters=cfg)


def test_the_scenario_and_task_fields_are_typed_and_text_only_in_run_yaml(tmp_path):
    """The fields hold a Scenario and a TaskConfig; run.yaml holds the canonical text and
    the task settings that differ from the defaults, and reads back to an equal config."""
    from flexdisassembly.scenarios import Scenario
    from flexdisassembly.task import TaskConfig

    rc = RunConfig(algo="ppo", scenario="k=200,phi=0", steps=10,
                   task={"horizon": 50, "reward": "fixed", "force_lag": [0, 0.5]})
    assert isinstance(rc.scenario, Scenario) and isinstance(rc.task, TaskConfig)
    assert rc.task.reward == "fixed" and rc.task.force_lag == (0.0, 0.5)
    data = rc.to_dict()
    assert data["scenario"] == "SS" and data["task"] == {"reward": "fixed", "force_lag": [0.0, 0.5]}
    rc.save(tmp_path)
    again = RunConfig.load(tmp_path)
    assert again == rc and again.task is not rc.task and again.same_run(rc)
    assert RunConfig(algo="ppo", task=rc.task).task is rc.task  # a typed task is kept as it is
    with pytest.raises(ValueError, match="task: must be a TaskConfig or a mapping"):
        RunConfig(algo="ppo", task=[1])
