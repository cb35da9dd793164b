"""Jobs of an experiment: plain, picklable descriptions of work, and the functions that
do it. Executors (:mod:`flexdisassembly.experiments.executors`) run them anywhere.

A job persists its own result (``result.json`` of a run, the evaluation cache), so a
killed experiment loses only the jobs in flight, and a rerun skips finished ones.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flexdisassembly import agents
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import is_finished
from flexdisassembly.evaluation.runs import cache_path, cached_metrics, evaluate_run


@dataclass(frozen=True)
class TrainJob:
    """Train runs that belong together: one run (SB3) or every seed of one
    (algorithm, scenario) trained in one vectorised program (JAX)."""

    runs: tuple[tuple[RunConfig, str], ...]  # (the typed run, parsed once where the job was planned; run_dir)

    def __post_init__(self) -> None:
        for rc, _ in self.runs:
            if not isinstance(rc, RunConfig):
                raise TypeError(f"runs: a TrainJob carries RunConfig objects, got {type(rc).__name__}")

    @property
    def name(self) -> str:
        rc, run_dir = self.runs[0]
        seeds = f"seed {rc.seed}" if len(self.runs) == 1 else f"{len(self.runs)} seeds"
        return f"train {rc.algo}/{rc.backend} {rc.scenario.canonical()} {seeds}"

    def finished(self) -> bool:
        return all(is_finished(d) for _, d in self.runs)


@dataclass(frozen=True)
class EvalJob:
    """Evaluate one finished run on a list of test scenarios."""

    run_dir: str
    tests: tuple[str, ...]
    episodes: int
    seed: int
    sim: str = "analytic"  # the simulator (analytic, mujoco)
    reward: str = "adaptive"
    r_min: str | None = None  # None: the run's own R_min strategy
    keep_rollout: tuple[str, ...] = field(default_factory=tuple)  # tests whose traces are kept

    @property
    def name(self) -> str:
        return f"evaluate {self.run_dir}"

    def cache_path(self, test: str) -> Path:
        """Where this job's metrics on ``test`` are cached (``.json``; kept traces: ``.npz``)."""
        return cache_path(self.run_dir, test, self.episodes, seed=self.seed, sim=self.sim, reward=self.reward,
                          r_min=self.r_min)

    def result(self, test: str) -> dict[str, Any] | None:
        """This job's metrics on ``test`` as it cached them; None if it has not run (or failed)."""
        return cached_metrics(self.run_dir, test, self.episodes, seed=self.seed, sim=self.sim, reward=self.reward,
                              r_min=self.r_min)


def _limit_threads() -> None:
    """One BLAS/torch thread per job: the executor parallelises across jobs.

    In a pool worker that has not imported JAX yet, XLA's CPU backend is limited to
    one thread too: one vectorised JAX program scales poorly past one core here
    (docs/benchmarks.md), so two programs side by side use two cores better.
    """
    import multiprocessing
    import sys

    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    if multiprocessing.parent_process() is not None and "jax" not in sys.modules:
        os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    try:
        import torch  # lazy: torch (extra `rl`) is heavy and optional

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a core training dependency
        pass


def run_train_job(job: TrainJob) -> list[dict[str, Any]]:
    """Train every run of ``job`` (skipping finished ones); return their results."""
    _limit_threads()
    configs = [rc for rc, _ in job.runs]
    dirs = [Path(d) for _, d in job.runs]
    if configs[0].backend == "jax":
        # lazy: JAX (extra `jax`) is imported after _limit_threads has set XLA_FLAGS
        from flexdisassembly.agents import jax_backend

        return jax_backend.train_seeds(configs, dirs)
    return [agents.train(rc, d, progress=False) for rc, d in zip(configs, dirs)]


def run_eval_job(job: EvalJob) -> dict[str, dict[str, Any]]:
    """Evaluate ``job.run_dir`` on each test; return ``{test: metrics}``.

    :func:`~flexdisassembly.evaluation.runs.evaluate_run` loads the run's policy itself
    (once per test), so the metrics are cached and the kept traces written: what
    :meth:`EvalJob.result` and the tables read back. (Handing it a loaded policy would
    skip the cache: it cannot vouch for a policy object's identity.)
    """
    _limit_threads()
    return {
        test: evaluate_run(job.run_dir, test, job.episodes, seed=job.seed, sim=job.sim, reward=job.reward,
                           r_min=job.r_min, keep_rollout=test in job.keep_rollout)
        for test in job.tests
    }


def run_job(job: TrainJob | EvalJob) -> Any:
    """Entry point executors call (one function for every job kind)."""
    if isinstance(job, TrainJob):
        return run_train_job(job)
    if isinstance(job, EvalJob):
        return run_eval_job(job)
    raise TypeError(f"job: {type(job).__name__} is not a TrainJob or EvalJob")
