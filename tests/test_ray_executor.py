"""The ``ray`` executor on a local 2-CPU cluster: same results as ``local`` for the same
seeds, a task whose worker is killed mid-run is retried, failures come back as
JobFailures. One cluster for the module (Ray is slow to start)."""

import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("stable_baselines3")

from flexdisassembly.experiments.executor_common import JobFailure  # noqa: E402
from flexdisassembly.experiments.executors import LocalExecutor, make_executor  # noqa: E402
from flexdisassembly.experiments.protocol import Protocol  # noqa: E402
from flexdisassembly.experiments.ray_executor import RayExecutor  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import this test module
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        yield
    finally:
        ray.shutdown()


def killable_job(folder: str):
    """First attempt: record its pid and hang (the test kills it); later attempts return."""
    d = Path(folder)
    with open(d / "attempts", "a") as fh:
        fh.write(f"{os.getpid()}\n")
    attempts = (d / "attempts").read_text().split()
    if len(attempts) == 1:
        (d / "pid").write_text(str(os.getpid()))
        time.sleep(120)
        return "the first attempt was not killed"
    return {"attempt": len(attempts), "pid": os.getpid()}


def failing_job(folder: str):
    with open(Path(folder) / "attempts", "a") as fh:
        fh.write("x\n")
    raise ValueError("bad job")


def kill_when_started(folder: Path) -> threading.Thread:
    def kill():
        deadline = time.time() + 60
        while not (folder / "pid").exists() and time.time() < deadline:
            time.sleep(0.05)
        os.kill(int((folder / "pid").read_text()), signal.SIGKILL)

    thread = threading.Thread(target=kill, daemon=True)
    thread.start()
    return thread


def test_a_task_killed_mid_run_is_retried(cluster, tmp_path):
    killer = kill_when_started(tmp_path)
    [result] = RayExecutor(2, max_retries=2).map(killable_job, [str(tmp_path)])
    killer.join()
    assert isinstance(result, dict), result
    pids = (tmp_path / "attempts").read_text().split()
    assert result["attempt"] == 2 and len(pids) == 2 and pids[0] != pids[1]


def test_a_task_killed_more_often_than_its_retries_and_a_raising_job_are_reported(cluster, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    killer = kill_when_started(tmp_path / "a")
    killed, raised = RayExecutor(2, max_retries=0).map(
        lambda f: killable_job(f) if f.endswith("a") else failing_job(f), [str(tmp_path / "a"), str(tmp_path / "b")])
    killer.join()
    assert isinstance(killed, JobFailure) and "after 0 retries" in killed.error
    assert isinstance(raised, JobFailure) and "bad job" in str(raised)
    assert (tmp_path / "b" / "attempts").read_text() == "x\n"  # an exception is not retried


def test_ray_gives_the_results_of_the_local_executor_for_the_same_seeds(cluster, tmp_path):
    runs = {}
    for name, executor in (("local", LocalExecutor(2)), ("ray", RayExecutor(2))):
        proto = Protocol(out=tmp_path / name, seeds=1, steps=1024, episodes=5, algos=("ppo",))
        result = proto.run(("table2",), executor)
        assert not result["failures"], result["failures"]
        runs[name] = proto
    local, remote = (Path(p.out) for p in runs.values())
    assert (local / "table2.csv").read_text() == (remote / "table2.csv").read_text()
    evals = sorted(p.relative_to(local) for p in local.glob("runs/*/*/seed_*/eval/*.json"))
    assert len(evals) == 2 * 5  # 2 training scenarios x 5 tests
    import json

    for rel in evals:
        a, b = (json.loads((root / rel).read_text())["metrics"] for root in (local, remote))
        assert a == b, rel
    for rel in sorted(p.relative_to(local) for p in local.glob("runs/*/*/seed_*/curve.csv")):
        assert (local / rel).read_text() == (remote / rel).read_text(), rel


def test_executor_names_and_options_are_checked():
    with pytest.raises(ValueError, match="--executor: unknown executor 'dask'; allowed: local, ray"):
        make_executor("dask")
    with pytest.raises(ValueError, match="--ray-address: only with --executor ray"):
        make_executor("local", 2, ray_address="auto")
    with pytest.raises(ValueError, match="max_retries: must be an integer >= 0"):
        RayExecutor(2, max_retries=-1)
    assert isinstance(make_executor("ray", 2), RayExecutor)  # lazy: starts nothing until map()
