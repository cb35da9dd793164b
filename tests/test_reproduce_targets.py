"""The reproduce targets read what the evaluation jobs wrote; they never evaluate again.

A shipped policy copied into a run folder stands in for a trained run (no training).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from flexdisassembly.agents.pretrained import pretrained_path
from flexdisassembly.evaluation import runs
from flexdisassembly.experiments import results
from flexdisassembly.experiments.jobs import run_job
from flexdisassembly.experiments.plan import RunSpec
from flexdisassembly.experiments.protocol import Protocol
from flexdisassembly.experiments.targets import table2


class _OneRunProtocol(Protocol):
    """The quick protocol with a single PPO-on-OO run folder (the shipped paper policy)."""

    def specs(self, targets):
        return [RunSpec("ppo", "OO", "OO", ("SS", "OO"), keep=("SS",))]

    def run_dir(self, spec, seed):
        return self.out / "run" / f"seed_{seed:03d}"


@pytest.fixture
def proto(tmp_path: Path) -> Protocol:
    p = _OneRunProtocol(out=tmp_path, seeds=1, steps=1, episodes=4, rollout_seeds=1, algos=("ppo",), backend="jax")
    shutil.copytree(pretrained_path("ppo_paper_OO"), p.run_dir(p.specs(())[0], 0))
    return p


def test_eval_job_caches_what_the_tables_read(proto, monkeypatch):
    spec = proto.specs(())[0]
    job = proto.eval_job(spec, 0)
    assert job.result("SS") is None  # nothing evaluated yet: nothing to read (and nothing evaluated by reading)
    out = run_job(job)
    assert set(out) == {"SS", "OO"}
    for test in ("SS", "OO"):
        cached = job.result(test)
        scalars = {k for k, v in out[test].items() if isinstance(v, (int, float))}
        assert scalars >= {"success_rate", "mean_reward", "force_ratio_deg45"} and set(cached) == set(out[test])
        assert {k: cached[k] for k in scalars} == pytest.approx({k: out[test][k] for k in scalars}, nan_ok=True)
    assert job.cache_path("SS").with_suffix(".npz").is_file()  # kept: SS is in keep
    assert not job.cache_path("OO").with_suffix(".npz").exists()

    def no_evaluation(*a, **k):
        raise AssertionError("a target evaluated a run again")

    monkeypatch.setattr(runs, "evaluate_policy", no_evaluation)
    read = results.metrics(proto, spec, "OO")
    assert len(read) == 1 and read[0]["mean_reward"] == out["OO"]["mean_reward"]
    traces = results.rollouts(proto, spec, "SS")
    assert len(traces) == 1 and traces[0]["force"].shape[0] == proto.episodes
    agents, _ = table2.collect(proto)
    assert [(a.algo, a.train, a.test, a.agg["seeds"]) for a in agents] == [("ppo", "OO", "SS", 1), ("ppo", "OO", "OO", 1)]
    assert agents[1].agg["success_rate"]["mean"] == pytest.approx(out["OO"]["success_rate"])


def test_a_seed_whose_evaluation_is_missing_is_left_out(proto):
    spec = proto.specs(())[0]
    assert results.metrics(proto, spec, "SS") == []
    assert results.rollouts(proto, spec, "SS") == []
    assert len(results.finished_dirs(proto, spec)) == 1


def test_table2_writes_the_agents_and_the_scripted_rows(proto):
    run_job(proto.eval_job(proto.specs(())[0], 0))
    md = table2.build(proto)
    csv = (proto.out / "table2.csv").read_text().splitlines()
    assert csv[0].startswith("algo,backend,train,test,seeds,mean_reward")
    assert sum(line.startswith("ppo,jax,OO,") for line in csv) == 2
    assert sum(line.startswith("force_feedback,scripted,") for line in csv) == 5
    assert "| PPO | OO | OO | 1 |" in md and np.isfinite(float(csv[1].split(",")[5]))
