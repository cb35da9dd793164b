"""Evaluate trained run folders, cache the results, aggregate over seeds.

Every agent is scored with the same yardstick: the test uses the run's own task
settings except the reward, which is the evaluation's (adaptive by default), so a
fixed-reward agent is not judged by the reward it was trained on. Results are cached
in ``RUN_DIR/eval/<key>.json`` (atomic), so a rerun of ``reproduce`` or
``evaluate`` reuses them.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.evaluation.evaluate import TEST_SEED, evaluate_policy
from flexdisassembly.io import atomic_write_json, read_json
from flexdisassembly.task import TaskConfig

EVAL_DIR = "eval"


def evaluation_config(rc: RunConfig, reward: str = "adaptive", r_min: str | None = None) -> TaskConfig:
    """The run's task settings with the evaluation's reward."""
    task = dict(rc.task)
    task["reward"] = reward
    if r_min is not None:
        task["r_min"] = r_min
    return TaskConfig.from_kwargs(**task)


def _key(test: str, episodes: int, seed: int, env: str, cfg: TaskConfig) -> str:
    blob = json.dumps({"test": test, "episodes": episodes, "seed": seed, "env": env, "task": cfg.to_dict()}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def cache_path(run_dir: str | Path, test: Any, episodes: int, *, seed: int = TEST_SEED, env: str = "analytic",
               reward: str = "adaptive", r_min: str | None = None) -> Path:
    """Where :func:`evaluate_run` caches these metrics (``.json``; traces: ``.npz``)."""
    run_dir = Path(run_dir)
    cfg = evaluation_config(RunConfig.load(run_dir), reward, r_min)
    return run_dir / EVAL_DIR / f"{_key(scenarios.parse(test).text(), episodes, seed, env, cfg)}.json"


def evaluate_run(
    run_dir: str | Path,
    test: Any,
    episodes: int = 100,
    *,
    seed: int = TEST_SEED,
    env: str = "analytic",
    reward: str = "adaptive",
    r_min: str | None = None,
    keep_rollout: bool = False,
    policy: Any = None,
) -> dict[str, Any]:
    """Metrics of one finished run on one test scenario (cached)."""
    from flexdisassembly.agents import load_policy
    from flexdisassembly.envs.backends import env_factory

    run_dir = Path(run_dir)
    rc = RunConfig.load(run_dir)
    scen = scenarios.parse(test)
    cfg = evaluation_config(rc, reward, r_min)
    cache = cache_path(run_dir, scen, episodes, seed=seed, env=env, reward=reward, r_min=r_min)
    rollout_file = cache.with_suffix(".npz")
    if cache.is_file() and (not keep_rollout or rollout_file.is_file()):
        return read_json(cache)["metrics"]
    make_env = env_factory(env)
    metrics, ro = evaluate_policy(policy or load_policy(run_dir), scen, episodes, seed=seed, config=cfg, make_env=make_env)
    if keep_rollout:
        cache.parent.mkdir(parents=True, exist_ok=True)
        ro.save(str(rollout_file))
    atomic_write_json(cache, {"run": str(run_dir), "test": scen.name, "test_text": scen.text(), "episodes": episodes,
                              "seed": seed, "env": env, "task": cfg.to_dict(), "metrics": metrics})
    return metrics


def load_rollout(path: str | Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def t_interval(values: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Two-sided Student-t confidence interval of the mean (NaN with < 2 values)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    n = len(values)
    if n < 2:
        return (float("nan"), float("nan"))
    from scipy import stats

    half = stats.t.ppf(0.5 + level / 2, n - 1) * values.std(ddof=1) / math.sqrt(n)
    return (float(values.mean() - half), float(values.mean() + half))


#: Metrics that are rates in [0, 1]: their intervals stay inside (evaluation/intervals.py).
RATE_METRICS = ("success_rate", "extraction_rate")


def aggregate(per_seed: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean, std (ddof=1) and a 95 % interval over seeds of every numeric metric: for a
    rate a bootstrap over seeds (Wilson over the episodes of a single seed), plus its
    interquartile mean with a bootstrap interval; a Student-t interval otherwise."""
    from flexdisassembly.evaluation.intervals import bootstrap_ci, iqm, rate_interval

    out: dict[str, Any] = {"seeds": len(per_seed)}
    if not per_seed:
        return out
    for key, value in per_seed[0].items():
        if isinstance(value, dict):
            out[key] = {k: float(np.nanmean([m[key][k] for m in per_seed])) for k in value}
            continue
        # None: a NaN that went through a JSON cache (e.g. steps_to_extraction with no extraction)
        if not (value is None or isinstance(value, (int, float))) or key == "episodes":
            continue
        vals = np.array([m[key] for m in per_seed], dtype=float)
        finite = vals[np.isfinite(vals)]
        out[key] = {
            "mean": float(finite.mean()) if len(finite) else float("nan"),
            "std": float(finite.std(ddof=1)) if len(finite) > 1 else 0.0 if len(finite) == 1 else float("nan"),
            "ci95": t_interval(finite),
        }
        if key in RATE_METRICS:
            episodes = [m.get("episodes", 0) for m in per_seed]
            out[key]["ci95"] = rate_interval(vals, episodes)
            out[key]["iqm"] = iqm(finite) if len(finite) else float("nan")
            out[key]["iqm_ci95"] = bootstrap_ci(finite, lambda a: iqm(a, axis=1))
    return out
