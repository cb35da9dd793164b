"""The ``ray`` executor: the same jobs as ``local``, submitted to a Ray cluster.

* ``address=None`` starts a private local cluster (``workers`` CPUs, no dashboard) on
  the first :meth:`RayExecutor.map` and stops it in :meth:`RayExecutor.close`;
  ``address="auto"`` or ``"ray://head:10001"`` joins a running cluster (left running).
* Each job is one task of one CPU. A task whose worker process dies (killed, out of
  memory, node lost) is resubmitted up to ``max_retries`` times; jobs persist their own
  results and resume from their checkpoints, so a retry redoes only the lost part. A
  Python exception raised by the job is *not* retried (it would raise again): it comes
  back as a :class:`~flexdisassembly.experiments.executor_common.JobFailure`, like ``local``.
* What travels: the pickled job (a run's config and its folder path, well under 1 kB)
  out, the job's small return value (``result.json``'s content) back. The run folders
  themselves are written by the workers where the path points, so on a multi-node
  cluster ``--out`` must be on a filesystem every node mounts at the same path.
* Tasks run in the driver's working directory when it exists on the node (relative
  ``--out`` paths mean the same thing as with ``local``).

``ray`` is imported lazily: nothing here costs anything unless ``--executor ray``.
"""

from __future__ import annotations

import os
import traceback
from typing import Any, Callable, Sequence

from flexdisassembly.experiments.executor_common import JobFailure, JobProgress, default_workers

#: Resubmissions of a task whose worker process died (Ray's ``max_retries``).
DEFAULT_MAX_RETRIES = 3


def _run_in(cwd: str, fn: Callable[[Any], Any], job: Any) -> Any:
    """What a Ray task runs: ``fn(job)`` in the driver's working directory."""
    if cwd and os.path.isdir(cwd):
        os.chdir(cwd)
    return fn(job)


class RayExecutor:
    """Run jobs as Ray tasks (one CPU each), results in job order.

    Args:
        workers: CPUs of the local cluster this executor starts (default: all cores);
            with ``address``, the most tasks in flight at once (default: no cap, the
            cluster schedules them).
        address: a running cluster to join (``auto``, ``ray://host:10001``, ``host:6379``);
            ``None`` starts a local one.
        max_retries: resubmissions of a task whose worker died (>= 0).
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None,
                 max_retries: int = DEFAULT_MAX_RETRIES):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise ValueError(f"--workers: must be an integer >= 1, got {workers!r}")
        if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
            raise ValueError(f"max_retries: must be an integer >= 0, got {max_retries!r}")
        self.workers = workers
        self.address = address or None
        self.max_retries = max_retries
        self._started = False

    # -- cluster ----------------------------------------------------------------------
    def _ray(self):
        try:
            import ray
        except ImportError:  # pragma: no cover - ray is in the `tune` extra
            raise ValueError("--executor: ray is not installed; pip install -e '.[tune]'") from None
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, log_to_driver=False, configure_logging=False)
            else:
                ray.init(num_cpus=self.workers or default_workers(), include_dashboard=False,
                         log_to_driver=False, configure_logging=False)
                self._started = True
        return ray

    def close(self) -> None:
        """Stop the local cluster this executor started (a joined cluster stays up)."""
        if self._started:
            import ray

            ray.shutdown()
            self._started = False

    def __enter__(self) -> "RayExecutor":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- jobs -------------------------------------------------------------------------
    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any], label: str = "jobs") -> list[Any]:
        results: list[Any] = [None] * len(jobs)
        if not jobs:
            return results
        ray = self._ray()
        task = ray.remote(num_cpus=1, max_retries=self.max_retries, retry_exceptions=False)(_run_in)
        fn_ref = ray.put(fn)
        cwd = os.getcwd()
        cap = self.workers if self.address and self.workers else len(jobs)
        queue = list(range(len(jobs)))
        pending: dict[Any, int] = {}
        progress = JobProgress(label, len(jobs))

        def submit() -> None:
            while queue and len(pending) < cap:
                i = queue.pop(0)
                pending[task.remote(cwd, fn_ref, jobs[i])] = i

        submit()
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    i = pending.pop(ref)
                    name = getattr(jobs[i], "name", str(jobs[i]))
                    try:
                        results[i] = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:  # the job raised
                        results[i] = JobFailure(name, str(exc))
                    except ray.exceptions.RayError as exc:  # worker died more than max_retries times
                        results[i] = JobFailure(name, f"{type(exc).__name__} after {self.max_retries} retries: "
                                                      f"{exc}\n{traceback.format_exc(limit=0)}")
                    progress.done(name)
                submit()
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        return results
