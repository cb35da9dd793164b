"""A sweep: the same training protocol under several variants of the task or agent
settings (e.g. the ``R_min`` strategies), scored on common tests.

Runs live in ``OUT/runs/<algo>-<backend>/<variant>-<train>/seed_000``; every variant
is evaluated with the same yardstick (the evaluation reward and ``R_min`` given
here), so mean rewards are comparable across variants. Resumable like ``reproduce``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import is_finished
from flexdisassembly.evaluation.evaluate import TEST_SEED
from flexdisassembly.evaluation.runs import aggregate, evaluate_run
from flexdisassembly.experiments.executor_common import JobFailure, raise_failures
from flexdisassembly.experiments.executors import LocalExecutor
from flexdisassembly.experiments.jobs import EvalJob, TrainJob, run_job
from flexdisassembly.io import atomic_write_json, atomic_write_text


@dataclass
class Variant:
    """One arm of a sweep: task settings and per-algorithm hyperparameter overrides."""

    name: str
    task: dict[str, Any] = field(default_factory=dict)
    hyperparameters: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass
class Sweep:
    out: Path
    variants: list[Variant]
    algos: tuple[str, ...] = ("sac", "ddpg", "ppo")
    trains: tuple[str, ...] = ("SS", "OO")
    tests: tuple[str, ...] = ("SS", "OO")
    seeds: int = 3
    steps: int = 100_000
    episodes: int = 100
    backend: str = "sb3"
    test_seed: int = TEST_SEED
    eval_reward: str = "adaptive"
    eval_r_min: str = "symmetric"

    def run_dir(self, algo: str, variant: Variant, train: str, seed: int) -> Path:
        return Path(self.out) / "runs" / f"{algo}-{self.backend}" / f"{variant.name}-{train}" / f"seed_{seed:03d}"

    def _cells(self):
        for v in self.variants:
            for algo in self.algos:
                for train in self.trains:
                    yield v, algo, train

    def train_jobs(self) -> list[TrainJob]:
        jobs = []
        for v, algo, train in self._cells():
            runs = []
            for s in range(self.seeds):
                rc = RunConfig(algo=algo, scenario=train, steps=self.steps, seed=s, backend=self.backend,
                               hyperparameters=dict(v.hyperparameters.get(algo, {})), task=dict(v.task))
                runs.append((rc, str(self.run_dir(algo, v, train, s))))
            if self.backend == "jax":
                jobs.append(TrainJob(tuple(runs)))
            else:
                jobs.extend(TrainJob((r,)) for r in runs)
        return [j for j in jobs if not j.finished()]

    def run(self, executor: Any = None) -> dict[str, Any]:
        """Train, evaluate; return ``{"cells": [...], "failures": [...]}`` (aggregated over seeds)."""
        executor = executor or LocalExecutor()
        failures = [r for r in executor.map(run_job, self.train_jobs(), label="train") if isinstance(r, JobFailure)]
        dirs = [self.run_dir(a, v, t, s) for v, a, t in self._cells() for s in range(self.seeds)]
        evals = [EvalJob(str(d), self.tests, self.episodes, self.test_seed, reward=self.eval_reward, r_min=self.eval_r_min)
                 for d in dirs if is_finished(d)]
        failures += [r for r in executor.map(run_job, evals, label="evaluate") if isinstance(r, JobFailure)]
        cells = []
        for v, algo, train in self._cells():
            finished = [self.run_dir(algo, v, train, s) for s in range(self.seeds)]
            finished = [d for d in finished if is_finished(d)]
            for test in self.tests:
                ms = [evaluate_run(d, test, self.episodes, seed=self.test_seed, reward=self.eval_reward,
                                   r_min=self.eval_r_min) for d in finished]
                cells.append({"variant": v.name, "algo": algo, "train": train, "test": test, **aggregate(ms)})
        return {"cells": cells, "failures": failures}


def write_results(out: str | Path, name: str, markdown: str, result: dict[str, Any]) -> None:
    """A study's ``OUT/<name>.md`` and ``.json`` (atomic), the table on stdout, and its
    failures raised last (after everything that finished was written)."""
    atomic_write_text(Path(out) / f"{name}.md", markdown)
    atomic_write_json(Path(out) / f"{name}.json", result["cells"])
    print(markdown)
    raise_failures(result["failures"])
