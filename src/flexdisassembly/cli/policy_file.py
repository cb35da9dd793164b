"""An exported ``.onnx`` policy wherever ``evaluate`` takes a run folder.

The file carries what scoring it needs: the whole policy (its graph) and its run's task
settings (metadata ``flexdisassembly.task``, written by ``flexdis export``), so the file and
its run folder are scored on the same task. Its metrics are not cached: there is no run
folder to keep them in.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from flexdisassembly.cli.shield import shielded_metrics
from flexdisassembly.deployment import load_policy
from flexdisassembly.envs.simulators import simulator_factory
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.runs import evaluation_task

SUFFIX = ".onnx"


def split_policy_files(paths: list[str]) -> tuple[list[Path], list[str]]:
    """``(exported .onnx files, the rest)``; a named ``.onnx`` file that is missing is one line."""
    files = [Path(p) for p in paths if str(p).endswith(SUFFIX)]
    for f in files:
        if not f.is_file():
            raise FileNotFoundError(f"runs: {str(f)!r} does not exist (an exported policy, flexdis export)")
    return files, [p for p in paths if not str(p).endswith(SUFFIX)]


def evaluate_file(path: Path, test: Any, episodes: int, *, seed: int, env: str, reward: str,
                  shield: float | None = None, task: dict[str, Any] | None = None) -> dict[str, Any]:
    """Metrics of the exported policy ``path`` on ``test``, on its run's task with the
    evaluation's reward and ``task`` settings (as a run folder's: :func:`evaluation_task`)."""
    policy = load_policy(path)
    cfg = evaluation_task(policy.batched.task, reward, task=task)
    if shield is not None:
        return shielded_metrics(policy, cfg, test, episodes, limit=shield, seed=seed, env=env)
    return evaluate_policy(policy, test, episodes, seed=seed, config=cfg, make_env=simulator_factory(env))[0]


def file_group(path: Path) -> str:
    """The row label of an exported policy (one file: one sample)."""
    return f"{path.name} (onnx)"
