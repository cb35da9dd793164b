"""A protocol's results as its tables read them: the metrics and test traces its
evaluation jobs cached in the run folders (``RUN_DIR/eval/``), and the runs' learning
curves. Nothing here trains or evaluates: each result is looked up by the very
:class:`~flexdisassembly.experiments.jobs.EvalJob` that produced it
(``Protocol.eval_job``), so the tables and the jobs cannot disagree on a setting.

``proto`` is a :class:`~flexdisassembly.experiments.protocol.Protocol`, ``spec`` one of
its :class:`~flexdisassembly.experiments.plan.RunSpec`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents.curve import Curve
from flexdisassembly.agents.run_folder import is_finished
from flexdisassembly.evaluation.runs import load_rollout
from flexdisassembly.experiments.jobs import EvalJob


def finished_dirs(proto: Any, spec: Any) -> list[Path]:
    """Run folders of ``spec``'s finished seeds."""
    return [proto.run_dir(spec, s) for s in range(proto.seeds) if is_finished(proto.run_dir(spec, s))]


def eval_jobs(proto: Any, spec: Any) -> list[EvalJob]:
    """The evaluation job of every finished seed of ``spec``."""
    return [proto.eval_job(spec, s) for s in range(proto.seeds) if is_finished(proto.run_dir(spec, s))]


def metrics(proto: Any, spec: Any, test: str) -> list[dict[str, Any]]:
    """Cached metrics of every finished seed of ``spec`` on ``test`` (a seed whose
    evaluation job failed has none and is left out; ``reproduce`` reports the failure)."""
    out = []
    for job in eval_jobs(proto, spec):
        m = job.result(test)
        if m is not None:
            out.append(m)
    return out


def rollouts(proto: Any, spec: Any, test: str) -> list[dict[str, np.ndarray]]:
    """Kept test traces of ``spec`` on ``test`` (the first ``rollout_seeds`` seeds)."""
    out = []
    for job in eval_jobs(proto, spec):
        path = job.cache_path(test).with_suffix(".npz")
        if path.is_file():
            out.append(load_rollout(path))
    return out


def learning_curves(proto: Any, spec: Any) -> list[list[dict[str, float]]]:
    """The training curve (``curve.csv`` rows) of every finished seed of ``spec``."""
    return [Curve.load_rows(d) for d in finished_dirs(proto, spec)]
