"""What every executor shares: the record of a job that failed, the error that lists
them, progress over finished jobs, and the default worker count.

Its own module so that the local pool (:mod:`~flexdisassembly.experiments.executors`)
and the Ray executor (:mod:`~flexdisassembly.experiments.ray_executor`) both build on
it without importing each other.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from flexdisassembly.progress import Progress, nested


@dataclass
class JobFailure:
    """A job that raised; kept in the results list where its result would be."""

    name: str
    error: str

    def __str__(self) -> str:
        return f"{self.name}: {self.error.strip().splitlines()[-1] if self.error else 'failed'}"


class JobsFailed(RuntimeError):
    def __init__(self, failures: list[JobFailure]):
        self.failures = failures
        lines = "\n".join(f"  - {f}" for f in failures)
        super().__init__(f"{len(failures)} job(s) failed:\n{lines}")


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


class JobProgress:
    """Finished jobs: a bar on a terminal, else a status line per interval with the count,
    the rate and the time left, and one when the last job is done
    (:mod:`flexdisassembly.progress`; silent with ``--quiet``). While it is open, the jobs'
    own reporters (here and in workers started meanwhile) are nested in it. A single job
    has no count worth a bar: its own reporter speaks for the command."""

    def __init__(self, label: str, total: int):
        self._p = Progress(label, total, unit="jobs", enabled=total > 1)
        self._nested = nested() if total > 1 else None
        if self._nested is not None:
            self._nested.__enter__()

    def done(self, name: str) -> None:
        self._p.advance(1, last=name or None)
        if self._p.done >= self._p.total:
            self.close()

    def close(self) -> None:
        self._p.close()
        if self._nested is not None:
            self._nested.__exit__(None, None, None)
            self._nested = None


def raise_failures(results: list[Any]) -> None:
    failures = [r for r in results if isinstance(r, JobFailure)]
    if failures:
        raise JobsFailed(failures)
