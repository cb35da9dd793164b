"""The paper's experimental protocol as a plan of jobs, and its execution.

``Protocol`` knows which runs each target needs (``table2``, ``fig2``, ``forces``,
``curves``; :mod:`~flexdisassembly.experiments.plan`), where their folders are, which
tests evaluate them and which test traces to keep for the figures. :meth:`Protocol.run`
trains and evaluates through an executor, then hands each target's module
(:mod:`flexdisassembly.experiments.targets`) the protocol to read the results back.
Layout of ``OUT``::

    runs/<algo>-<backend>/<group>/seed_000/   run folders (see agents.run_config)
    baselines/<controller>__<test>.json       scripted controllers on the same tests
    table2.md/.csv, fig2.md/.csv, forces.md, *.png, report.md
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from flexdisassembly.agents.hyperparams import ALGOS
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import is_finished
from flexdisassembly.evaluation.evaluate import TEST_SEED
from flexdisassembly.experiments import paper
from flexdisassembly.experiments.executor_common import JobFailure
from flexdisassembly.experiments.executors import LocalExecutor
from flexdisassembly.experiments.jobs import EvalJob, TrainJob, run_job
from flexdisassembly.experiments.plan import FIG2_TESTS, FIG2_TRAIN, TARGETS, RunSpec
from flexdisassembly.experiments.targets import BUILDERS
from flexdisassembly.scenarios import TABLE2_TEST, TABLE2_TRAIN

__all__ = ["Protocol"]


def _first_of_each_algo_first(jobs: list[TrainJob]) -> list[TrainJob]:
    """JAX jobs, one of each algorithm in turn (``sac SS, ddpg SS, ppo SS, sac OO, ...``).

    The groups of one algorithm share one compiled program (the scenario and reward
    variant are its arguments, :mod:`flexdisassembly.agents.jax_backend.trainer`); in this
    order parallel workers compile different algorithms first, and the later groups find
    their program compiled (in the worker, or in the persistent compilation cache) instead
    of two workers compiling the same one at once. Each job's result is independent of the
    order."""
    queues: dict[str, list[TrainJob]] = {}
    for job in jobs:
        queues.setdefault(job.runs[0][0].algo, []).append(job)
    out: list[TrainJob] = []
    while any(queues.values()):
        for q in queues.values():
            if q:
                out.append(q.pop(0))
    return out


@dataclass
class Protocol:
    """The protocol's sizes and where it writes. Defaults are the paper's."""

    out: Path
    seeds: int = paper.SEEDS
    steps: int = paper.STEPS
    episodes: int = paper.TEST_EPISODES
    algos: tuple[str, ...] = ALGOS
    backend: str = "sb3"
    test_seed: int = TEST_SEED
    rollout_seeds: int = 10
    fig2_algos: tuple[str, ...] = ("ppo",)
    hyperparameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    quick: bool = False

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        for name in ("seeds", "steps", "episodes"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"--{name}: must be an integer >= 1, got {value!r}")
        for algo in tuple(self.algos) + tuple(self.fig2_algos):
            if algo not in ALGOS:
                raise ValueError(f"--algos: unknown algorithm {algo!r}; allowed: {', '.join(ALGOS)}")

    @classmethod
    def quick_preset(cls, out: Path, **overrides: Any) -> "Protocol":
        """A small protocol that finishes in minutes on 2 cores (same code path)."""
        base = cls(out=out, seeds=2, steps=30_000, episodes=20, rollout_seeds=2, quick=True)
        return replace(base, **{k: v for k, v in overrides.items() if v is not None})

    # -- the plan ---------------------------------------------------------------------
    def specs(self, targets: tuple[str, ...]) -> list[RunSpec]:
        wanted: dict[tuple[str, str], RunSpec] = {}
        if {"table2", "forces", "curves"} & set(targets):
            for algo in self.algos:
                for train in TABLE2_TRAIN:
                    if train == "OO" and set(targets) <= {"forces"}:
                        continue
                    keep = ("SS",) if train == "SS" else ("SS", "OO", "UO", "OU", "UU")
                    tests = TABLE2_TEST if {"table2", "curves"} & set(targets) else ("SS",)
                    wanted[(algo, train)] = RunSpec(algo, train, train, tuple(tests), keep)
        if "fig2" in targets:
            for algo in self.fig2_algos:
                for group, scen, reward in FIG2_TRAIN:
                    wanted[(algo, group)] = RunSpec(algo, group, scen, FIG2_TESTS, FIG2_TESTS, (("reward", reward),))
        return list(wanted.values())

    def run_dir(self, spec: RunSpec, seed: int) -> Path:
        return self.out / "runs" / f"{spec.algo}-{self.backend}" / spec.group / f"seed_{seed:03d}"

    def run_config(self, spec: RunSpec, seed: int) -> RunConfig:
        return RunConfig(
            algo=spec.algo, scenario=spec.scenario, steps=self.steps, seed=seed, backend=self.backend,
            hyperparameters=dict(self.hyperparameters.get(spec.algo, {})), task=dict(spec.task),
        )

    def train_jobs(self, specs: list[RunSpec]) -> list[TrainJob]:
        jobs = []
        for spec in specs:
            runs = [(self.run_config(spec, s), str(self.run_dir(spec, s))) for s in range(self.seeds)]
            if self.backend == "jax":  # every seed in one vectorised program
                jobs.append(TrainJob(tuple(runs)))
            else:
                jobs.extend(TrainJob((r,)) for r in runs)
        jobs = [j for j in jobs if not j.finished()]
        return _first_of_each_algo_first(jobs) if self.backend == "jax" else jobs

    def eval_job(self, spec: RunSpec, seed: int) -> EvalJob:
        """The evaluation of one run: what the jobs compute and where the tables read it
        (:mod:`flexdisassembly.experiments.results`)."""
        keep = spec.keep if seed < self.rollout_seeds else ()
        return EvalJob(str(self.run_dir(spec, seed)), spec.tests, self.episodes, self.test_seed, keep_rollout=keep)

    def eval_jobs(self, specs: list[RunSpec]) -> list[EvalJob]:
        return [self.eval_job(spec, s) for spec in specs for s in range(self.seeds) if is_finished(self.run_dir(spec, s))]

    # -- execution ----------------------------------------------------------------------
    def run(self, targets: tuple[str, ...], executor: Any = None) -> dict[str, Any]:
        """Train what is missing, evaluate, and write each target's tables and figures."""
        for t in targets:
            if t not in TARGETS:
                raise ValueError(f"target: unknown {t!r}; allowed: {', '.join(TARGETS)}, all")
        executor = executor or LocalExecutor()
        self.out.mkdir(parents=True, exist_ok=True)
        specs = self.specs(targets)
        train_results = executor.map(run_job, self.train_jobs(specs), label="train")
        eval_results = executor.map(run_job, self.eval_jobs(specs), label="evaluate")
        failures = [r for r in list(train_results) + list(eval_results) if isinstance(r, JobFailure)]
        sections = {name: build(self) for name, build in BUILDERS.items() if name in targets}
        return {"sections": sections, "failures": failures}

    def describe(self) -> str:
        size = "quick preset" if self.quick else "paper-size" if (self.seeds, self.steps, self.episodes) == (
            paper.SEEDS, paper.STEPS, paper.TEST_EPISODES) else "custom size"
        return (f"{size}: {self.seeds} seeds x {self.steps:,} steps per (algorithm, training scenario), "
                f"{self.episodes} test episodes per run and test, backend {self.backend}, algorithms {', '.join(self.algos)}")
