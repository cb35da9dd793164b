"""Executors run a list of jobs and return their results in order.

``local`` is a pool of worker processes on this machine; ``ray``
(:mod:`flexdisassembly.experiments.ray_executor`) submits the same jobs to a Ray
cluster. Jobs persist their own results, so an interrupted run keeps every job that
finished; failures are collected and reported after the other jobs are done, never
silently dropped. Every executor has ``map(fn, jobs, label)`` and ``close()``.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import traceback
from typing import Any, Callable, Sequence

from flexdisassembly.experiments.executor_common import JobFailure, JobProgress, default_workers
from flexdisassembly.experiments.lifeline import die_with_parent, terminate_workers
from flexdisassembly.experiments.ray_executor import DEFAULT_MAX_RETRIES, RayExecutor

__all__ = ["EXECUTORS", "LocalExecutor", "make_executor"]


def _call(fn: Callable[[Any], Any], job: Any) -> Any:
    return fn(job)


class LocalExecutor:
    """Run jobs in ``workers`` processes (``workers=1``: in this process, no pool).

    Used as a context manager (as the commands do), one pool serves every :meth:`map`
    until the ``with`` block ends, so the workers start (and import torch) once per
    command instead of once per stage; otherwise each :meth:`map` has its own pool.
    """

    name = "local"

    def __init__(self, workers: int | None = None):
        workers = default_workers() if workers is None else workers
        if not isinstance(workers, int) or workers < 1:
            raise ValueError(f"--workers: must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self._keep = False
        self._pool: cf.ProcessPoolExecutor | None = None

    def close(self, wait: bool = True) -> None:
        """Stop the kept pool's workers (if any); ``wait=False`` (an error, SIGTERM,
        Ctrl-C) terminates running jobs instead of waiting for them."""
        if self._pool is not None:
            if wait:
                self._pool.shutdown(wait=True, cancel_futures=True)
            else:
                terminate_workers(self._pool)
            self._pool = None

    def __enter__(self) -> "LocalExecutor":
        self._keep = True
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        self._keep = False
        self.close(wait=exc_type is None)

    def _new_pool(self, size: int) -> cf.ProcessPoolExecutor:
        # workers die with this process, even on kill -9 (experiments.lifeline)
        return cf.ProcessPoolExecutor(max_workers=size, mp_context=mp.get_context("spawn"),
                                      initializer=die_with_parent, initargs=(os.getpid(),))

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any], label: str = "jobs") -> list[Any]:
        results: list[Any] = [None] * len(jobs)
        if not jobs:
            return results
        progress = JobProgress(label, len(jobs))
        if self.workers == 1 or (len(jobs) == 1 and self._pool is None):
            for i, job in enumerate(jobs):
                try:
                    results[i] = fn(job)
                except KeyboardInterrupt:
                    raise
                except Exception:
                    results[i] = JobFailure(getattr(job, "name", str(job)), traceback.format_exc())
                progress.done(getattr(job, "name", ""))
            return results
        if self._keep:
            if self._pool is None:
                self._pool = self._new_pool(self.workers)
            pool, own = self._pool, False
        else:
            pool, own = self._new_pool(min(self.workers, len(jobs))), True
        broken = False
        try:
            futures = {pool.submit(_call, fn, job): i for i, job in enumerate(jobs)}
            try:
                for fut in cf.as_completed(futures):
                    i = futures[fut]
                    try:
                        results[i] = fut.result()
                    except Exception as exc:
                        broken = broken or isinstance(exc, cf.process.BrokenProcessPool)
                        results[i] = JobFailure(getattr(jobs[i], "name", str(jobs[i])), traceback.format_exc())
                    progress.done(getattr(jobs[i], "name", ""))
            except BaseException:  # Ctrl-C, SIGTERM (SystemExit): stop the workers, not only the queue
                for fut in futures:
                    fut.cancel()
                if own:
                    terminate_workers(pool)
                else:
                    self.close(wait=False)
                own = False
                raise
        finally:
            if own:
                pool.shutdown(wait=True)
            elif broken:  # a worker died: the next map gets a fresh pool
                self.close(wait=False)
        return results


EXECUTORS = ("local", "ray")


def make_executor(name: str = "local", workers: int | None = None, *, ray_address: str | None = None,
                  max_retries: int | None = None):
    """An executor by name: ``local`` (a process pool) or ``ray`` (a Ray cluster;
    ``ray_address=None`` starts a local one). Use it as a context manager, or call
    ``close()``, so a Ray cluster it started is stopped."""
    if name == "local":
        if ray_address:
            raise ValueError("--ray-address: only with --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, ray_address, DEFAULT_MAX_RETRIES if max_retries is None else max_retries)
    raise ValueError(f"--executor: unknown executor {name!r}; allowed: {', '.join(EXECUTORS)}")
