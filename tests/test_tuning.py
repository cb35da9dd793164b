"""`flexdis tune`: search spaces, the trial plan, shared studies (SQLite, PostgreSQL),
resume, retries of interrupted and killed trials, export. Tiny budgets (PPO, 1,024 steps)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

optuna = pytest.importorskip("optuna")
pytest.importorskip("stable_baselines3")

from optuna.trial import TrialState  # noqa: E402

from flexdisassembly.cli.main import build_parser, main  # noqa: E402
from flexdisassembly.experiments.executors import LocalExecutor  # noqa: E402
from flexdisassembly.tuning import storage as st  # noqa: E402
from flexdisassembly.tuning.objective import RETRY_OF  # noqa: E402
from flexdisassembly.tuning.space import SearchSpace, load_space  # noqa: E402
from flexdisassembly.tuning.study import ERROR, INTERRUPTED, open_study, plan, run_worker  # noqa: E402

SPACE = {
    "params": {"learning_rate": {"type": "float", "low": 1.0e-4, "high": 1.0e-2, "log": True}},
    "fixed": {"n_steps": 64},  # 8 envs x 64 = 512-step rollouts
    "sampler": {"n_startup_trials": 2},
    "pruner": {"n_startup_trials": 1, "n_warmup_evaluations": 0},
}


def tune_args(tmp_path, *extra, trials=3, steps=1024, study="s"):
    space = tmp_path / "space.yaml"
    if not space.exists():
        space.write_text(yaml.safe_dump(SPACE))
    return ["tune", "--algo", "ppo", "--scenario", "SS", "--trials", str(trials), "--steps", str(steps),
            "--eval-every", "512", "--eval-episodes", "5", "--episodes", "10", "--space", str(space),
            "--study", study, "--backend", "sb3", *extra]  # this file tests the SB3 path (test_tune_jax.py: jax)


def make_job(argv):
    from flexdisassembly.cli.cmd_tune import build_job

    return build_job(build_parser().parse_args(argv))


def load(job):
    return optuna.load_study(study_name=job.study, storage=st.make_storage(job.storage))


# -- search spaces ------------------------------------------------------------------------
def test_shipped_search_spaces_hold_table_1():
    from flexdisassembly.agents import default_hyperparameters

    for algo in ("sac", "ddpg", "ppo"):
        space = load_space(algo)
        assert space.baseline() == {p.name: default_hyperparameters(algo)[p.name] for p in space.params}
        lr = next(p for p in space.params if p.name == "learning_rate")
        assert lr.log and lr.contains(default_hyperparameters(algo)["learning_rate"])


@pytest.mark.parametrize("params, message", [
    ({"n_epochs": {"type": "int", "low": 1, "high": 5}}, r"params\.n_epochs: not a sac setting; allowed: .*batch_size"),
    ({"learning_rate": {"type": "float", "low": 0.01, "high": 0.001}}, r"low \(0\.01\) must be below high \(0\.001\)"),
    ({"learning_rate": {"type": "float", "low": 0.0, "high": 0.01, "log": True}}, r"learning_rate\.low: 0\.0 must be > 0"),
    ({"learning_rate": {"type": "float", "low": 0.01, "high": 0.1}},
     r"learning_rate: the shipped value 0\.003 .* is outside \[0\.01, 0\.1\]"),
    ({"batch_size": {"type": "choice", "choices": [1]}}, r"batch_size\.type: 'choice'; allowed: float, int, categorical"),
    ({"batch_size": {"type": "categorical", "choices": [64, 128]}}, r"shipped value 256 .* outside one of \[64, 128\]"),
])
def test_search_space_errors_name_the_field(params, message):
    with pytest.raises(ValueError, match=message):
        SearchSpace.from_dict("sac", {"params": params}, "x.yaml")


def test_search_space_reads_yaml_exponents_without_a_dot(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("params:\n  learning_rate: {type: float, low: 1e-4, high: 1e-2, log: true}\nwhatever: 1\n")
    with pytest.raises(ValueError, match="unknown section 'whatever'; allowed: params, fixed, sampler, pruner"):
        load_space("ppo", f)
    f.write_text("params:\n  learning_rate: {type: float, low: 1e-4, high: 1e-2, log: true}\n")
    assert load_space("ppo", f).params[0].low == 1e-4


# -- the plan: exact --trials, retries ------------------------------------------------------------
def fake(number, state, **attrs):
    return SimpleNamespace(number=number, state=state, user_attrs=attrs, params={"learning_rate": 0.001 * (number + 1)})


def test_plan_counts_slots_and_retries_only_what_did_not_end_by_itself():
    C, F, R, W, P = TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING, TrialState.WAITING, TrialState.PRUNED
    assert plan([], 2).action == "new"
    assert plan([fake(0, W)], 1).action == "pop"
    assert plan([fake(0, C), fake(1, R)], 2) is None  # running elsewhere: nothing more to start
    assert plan([fake(0, C), fake(1, P)], 3).action == "new"
    assert plan([fake(0, C), fake(1, F, **{ERROR: "boom"})], 2) is None  # an error keeps its slot, no retry
    p = plan([fake(0, C), fake(1, F, **{INTERRUPTED: True})], 2)
    assert (p.action, p.root, p.params, p.attempt) == ("retry", 1, {"learning_rate": 0.002}, 2)
    p = plan([fake(0, F), fake(1, C)], 2)  # killed (stale heartbeat: no attribute)
    assert (p.action, p.root) == ("retry", 0)
    retried = [fake(0, F), fake(1, C), fake(2, F, **{RETRY_OF: 0}), fake(3, F, **{RETRY_OF: 0})]
    assert plan(retried, 2) is None  # three attempts: give up on slot 0
    assert plan(retried[:3], 2).attempt == 3


# -- shared SQLite study ---------------------------------------------------------------------------
def check_exact(study, n, worker_results=None):
    trials = study.get_trials()
    assert sorted(t.number for t in trials) == list(range(n)), [t.number for t in trials]
    assert all(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in trials), [t.state for t in trials]
    dirs = [t.user_attrs["run_dir"] for t in trials]
    assert len(set(dirs)) == n and all(Path(d, "run.yaml").is_file() for d in dirs)
    for t in trials:
        done = Path(t.user_attrs["run_dir"], "result.json").is_file()
        assert done == (t.state == TrialState.COMPLETE) or t.state == TrialState.PRUNED
    assert sum("baseline" in t.user_attrs for t in trials) == 1
    if worker_results is not None:
        ran = [n for r in worker_results for n in r["trials"]]
        assert sorted(ran) == list(range(n)), worker_results  # each trial run once, by one worker


def test_two_workers_share_one_sqlite_study_without_losing_or_duplicating_a_trial(tmp_path):
    from dataclasses import replace

    job = make_job(tune_args(tmp_path, "--out", str(tmp_path / "out"), trials=6))
    assert job.storage == "sqlite:///" + str(tmp_path / "out" / "study.db")
    open_study(job, create=True)
    results = LocalExecutor(2).map(run_worker, [replace(job, worker=0), replace(job, worker=1)])
    assert all(isinstance(r, dict) for r in results), results
    check_exact(load(job), 6, results)
    assert all(r["trials"] for r in results), results  # both workers took part


def test_rerun_resumes_the_study_and_samples_what_an_uninterrupted_run_samples(tmp_path, capsys):
    straight = tmp_path / "straight"
    assert main(tune_args(tmp_path, "--out", str(straight), trials=4)) == 0
    resumed = tmp_path / "resumed"
    assert main(tune_args(tmp_path, "--out", str(resumed), trials=2)) == 0
    first = {p: p.stat().st_mtime_ns for p in resumed.glob("trials/*/result.json")}
    export = tmp_path / "best.yaml"
    assert main(tune_args(tmp_path, "--out", str(resumed), "--export", str(export), trials=4)) == 0
    assert {p: p.stat().st_mtime_ns for p in first} == first  # finished trials were not retrained
    a, b = (load(make_job(tune_args(tmp_path, "--out", str(d)))) for d in (straight, resumed))
    check_exact(b, 4)
    assert [t.params for t in a.get_trials()] == [t.params for t in b.get_trials()]
    assert [t.value for t in a.get_trials()] == [t.value for t in b.get_trials()]
    assert a.get_trials()[2].params != a.get_trials()[1].params
    # the export is an agent config that train and reproduce accept, holding the best trial
    from flexdisassembly.cli.cmd_train import resolve
    from flexdisassembly.cli.options import agent_config_arg

    best = max((t for t in b.get_trials() if t.state == TrialState.COMPLETE), key=lambda t: t.value)
    rc = resolve(build_parser().parse_args(["train", "--algo", "ppo", "--config", str(export), "--out", "x"]))
    assert rc.hyperparameters["learning_rate"] == best.params["learning_rate"] and rc.hyperparameters["n_steps"] == 64
    algo, hp = agent_config_arg(f"ppo={export}")
    assert algo == "ppo" and hp["learning_rate"] == best.params["learning_rate"]
    # a different budget under the same study name is refused, naming the field
    assert main(tune_args(tmp_path, "--out", str(resumed), trials=4, steps=2048)) == 2
    assert "steps: study has 1024, this command 2048" in capsys.readouterr().err


def test_an_interrupted_trial_is_retried_and_resumes_its_checkpoint(tmp_path, monkeypatch):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from flexdisassembly.tuning import objective

    original = objective.pruning_callback

    class CtrlC(BaseCallback):
        def _on_step(self):
            if self.model.num_timesteps >= 1_100:  # after the checkpoint at 1,024
                raise KeyboardInterrupt
            return True

    monkeypatch.setattr(objective, "pruning_callback", lambda *a, **k: CallbackList([original(*a, **k), CtrlC()]))
    argv = tune_args(tmp_path, "--out", str(tmp_path / "out"), trials=2, steps=2048)
    assert main(argv) == 130  # "interrupted; finished results are kept"
    monkeypatch.setattr(objective, "pruning_callback", original)
    assert main(argv) == 0
    study = load(make_job(argv))
    trials = study.get_trials()
    assert [t.state for t in trials][:1] == [TrialState.FAIL] and trials[0].user_attrs[INTERRUPTED]
    retry = trials[1]
    assert retry.user_attrs[RETRY_OF] == 0 and retry.params == trials[0].params and retry.state == TrialState.COMPLETE
    result = yaml.safe_load(Path(retry.user_attrs["run_dir"], "result.json").read_text())
    assert result["resumed_from"] == 1_024 and retry.user_attrs["run_dir"] == trials[0].user_attrs["run_dir"]
    assert len(trials) == 3 and trials[2].number == 2 and RETRY_OF not in trials[2].user_attrs  # 2 slots in all


def test_a_killed_worker_trial_is_failed_by_heartbeat_and_retried(tmp_path, monkeypatch):
    out = tmp_path / "out"
    argv = tune_args(tmp_path, "--out", str(out), trials=1, steps=4096)
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", *argv]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    ckpt = out / "trials" / "trial_0000" / "checkpoint" / "state.json"
    deadline = time.time() + 120
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert ckpt.exists(), "the trial never checkpointed"
    job = make_job(argv)
    assert [t.state for t in load(job).get_trials()] == [TrialState.RUNNING]  # left behind by the kill
    monkeypatch.setattr(st, "GRACE_S", 1)
    time.sleep(2.5)  # SQLite's clock has whole seconds
    assert main(argv) == 0
    trials = load(job).get_trials()
    assert [t.state for t in trials] == [TrialState.FAIL, TrialState.COMPLETE]
    assert trials[1].user_attrs[RETRY_OF] == 0
    assert yaml.safe_load(Path(trials[1].user_attrs["run_dir"], "result.json").read_text())["resumed_from"] >= 512


# -- PostgreSQL --------------------------------------------------------------------------------------
PG_URL = os.environ.get("FLEXDIS_TEST_POSTGRES_URL")


@pytest.mark.skipif(not PG_URL, reason="FLEXDIS_TEST_POSTGRES_URL is not set (.ci/run starts a PostgreSQL server "
                                       "and sets it; see .ci/postgres.sh)")
def test_two_workers_share_a_postgresql_study(tmp_path):
    from dataclasses import replace

    study = f"pg-{os.getpid()}-{int(time.time())}"
    job = make_job(tune_args(tmp_path, "--out", str(tmp_path / "out"), "--storage", PG_URL, trials=3, study=study))
    assert st.StudyLock(job.storage, job.study).kind == "postgresql"
    open_study(job, create=True)
    results = LocalExecutor(2).map(run_worker, [replace(job, worker=0), replace(job, worker=1)])
    assert all(isinstance(r, dict) for r in results), results
    check_exact(load(job), 3, results)
    optuna.delete_study(study_name=study, storage=st.make_storage(PG_URL))


def test_storage_urls_are_checked():
    with pytest.raises(ValueError, match="in-memory SQLite database; a study needs a file"):
        st.sqlite_path("sqlite:///:memory:")
    with pytest.raises(ValueError, match="is not an SQLAlchemy URL"):
        st.sqlite_path("not a url")
    assert st.normalize("sqlite:///rel/study.db") == "sqlite:///" + str(Path("rel/study.db").resolve())
    assert st.describe("postgresql+psycopg2://u:secret@127.0.0.1:5/db") == "postgresql+psycopg2://u:***@127.0.0.1:5/db"


def test_the_shipped_tuned_config_is_an_agent_config_train_and_reproduce_accept():
    from flexdisassembly.agents import RunConfig
    from flexdisassembly.agents.run_config import agent_config_dir
    from flexdisassembly.cli.options import agent_config_arg

    path = agent_config_dir() / "ppo_tuned.yaml"
    algo, hp = agent_config_arg(f"ppo={path}")
    space = load_space("ppo")
    assert all(p.contains(hp[p.name]) for p in space.params)
    assert RunConfig(algo="ppo", scenario="OO", hyperparameters=hp).hyperparameters == hp


@pytest.mark.parametrize("features", [None, {"type": "local_history"}])
def test_intermediate_evaluation_sees_what_the_saved_policy_sees(tmp_path, features):
    """The pruner's scores come from the live model exactly as SB3Policy plays the saved one."""
    from stable_baselines3 import PPO

    from flexdisassembly.agents import RunConfig, load_run_policy, train
    from flexdisassembly.agents.sb3_backend import make_training_env
    from flexdisassembly.evaluation import evaluate_policy
    from flexdisassembly.tuning.objective import LivePolicy

    hp = {"n_steps": 64} if features is None else {"n_steps": 64, "features": features}
    rc = RunConfig(algo="ppo", scenario="OO", steps=1024, seed=0, hyperparameters=hp)
    train(rc, tmp_path, progress=False)
    from flexdisassembly.agents.sb3_export import load_normalizer

    venv = load_normalizer(tmp_path / "vecnormalize.npz", make_training_env(rc).venv)
    model = PPO.load(tmp_path / "model.zip", env=venv, device="cpu")
    live, _ = evaluate_policy(LivePolicy(model, rc), "OO", 8, seed=2_000_000)
    saved, _ = evaluate_policy(load_run_policy(tmp_path), "OO", 8, seed=2_000_000)
    import numpy as np

    # the saved policy is played in numpy float64 (policy.npz), the live one in torch float32
    assert live.keys() == saved.keys()
    for key in live:
        a, b = live[key], saved[key]
        if isinstance(a, dict):
            np.testing.assert_allclose(list(a.values()), list(b.values()), rtol=1e-6, atol=1e-6)
        else:
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6, equal_nan=True, err_msg=key)
