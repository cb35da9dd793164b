"""The scripted controllers on a protocol's test elements: the rows beside the agents.

Evaluated in this process (no training, a fraction of a second each) and cached in
``OUT/baselines/<controller>__<test>.json`` with their traces beside them (``.npz``);
a cached entry is used only if it was made with the same episodes, seed and test, and
its HMAC verifies (:mod:`flexdisassembly.evaluation.cache`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation import cache as eval_cache
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.runs import load_rollout
from flexdisassembly.task import TaskConfig


def baseline_path(proto: Any, name: str, test: str) -> Path:
    text = scenarios.parse(test).canonical().replace("=", "").replace(",", "_").replace(":", "to")
    return proto.out / "baselines" / f"{name}__{text}.json"


def baseline_metrics(proto: Any, name: str, test: str) -> dict[str, Any]:
    """Controller ``name`` on the protocol's test elements of ``test`` (cached)."""
    path = baseline_path(proto, name, test)
    key = {"episodes": proto.episodes, "seed": proto.test_seed, "test": scenarios.parse(test).canonical()}
    key["controller"] = name
    cached = eval_cache.read_entry(path, key)  # signed as the runs' entries: an edited one is recomputed
    if cached is not None:
        return cached
    metrics, ro = evaluate_policy(make_controller(name, TaskConfig()), test, proto.episodes, seed=proto.test_seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    ro.save(str(path.with_suffix(".npz")))
    eval_cache.write_entry(path, key, metrics, {})
    return metrics


def baseline_rollout(proto: Any, name: str, test: str) -> dict[str, np.ndarray]:
    """The traces :func:`baseline_metrics` kept (call it first)."""
    return load_rollout(baseline_path(proto, name, test).with_suffix(".npz"))
