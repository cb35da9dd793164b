"""Evaluate trained run folders, cache the results, aggregate over seeds.

Every agent is scored with the same yardstick: the test uses the run's own task
settings except the reward, which is the evaluation's (adaptive by default), so a
fixed-reward agent is not judged by the reward it was trained on. Results are cached
in ``RUN_DIR/eval/<key>.json`` (atomic, with an HMAC under the user's signing key), keyed
by the policy file's content and every setting (:mod:`flexdisassembly.evaluation.cache`;
a folder that cannot be written is evaluated uncached), so a rerun of ``reproduce`` or
``evaluate`` reuses them and a changed policy is evaluated afresh; shipped policies
(``pretrained:NAME``) are evaluated afresh, never cached, so nothing is written into
the installed package. A shielded evaluation (``shield=``: the policy behind the force
shield, :mod:`flexdisassembly.safety`) is not cached either: the cache keys plain runs.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.agents import load_run_policy
from flexdisassembly.agents.pretrained import is_packaged, resolve_run_dir
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import EVAL_DIR
from flexdisassembly.deployment.policy import load_policy
from flexdisassembly.envs.simulators import simulator_factory
from flexdisassembly.evaluation import cache as eval_cache
from flexdisassembly.evaluation import intervals
from flexdisassembly.evaluation.evaluate import TEST_SEED, evaluate_policy
from flexdisassembly.evaluation.intervals import bootstrap_ci, iqm, rate_interval
from flexdisassembly.physics.perturbations import LEVEL_FIELDS
from flexdisassembly.safety import ForceShield
from flexdisassembly.safety.margin import for_simulator
from flexdisassembly.task import TaskConfig


def evaluation_config(rc: RunConfig, reward: str = "adaptive", r_min: str | None = None,
                      task: dict[str, Any] | None = None) -> TaskConfig:
    """The run's task settings with the evaluation's reward (:func:`evaluation_task`)."""
    return evaluation_task(rc.task.overrides(), reward, r_min, task)


def evaluation_task(run_task: dict[str, Any], reward: str = "adaptive", r_min: str | None = None,
                    task: dict[str, Any] | None = None) -> TaskConfig:
    """A policy's training task settings ``run_task`` with the evaluation's reward (and its
    ``task`` settings, e.g. the sim-gap perturbations, over the run's). A perturbation the
    run drew per episode from a range (robust training) is left out: the test's task is the
    clean one unless ``task`` says otherwise."""
    settings = {key: value for key, value in run_task.items() if not (key in LEVEL_FIELDS and isinstance(value, list))}
    settings["reward"] = reward
    if r_min is not None:
        settings["r_min"] = r_min
    settings.update(task or {})
    return TaskConfig.from_kwargs(**settings)


def _settings(run_dir: Path, test: str, episodes: int, seed: int, sim: str, cfg: TaskConfig) -> dict[str, Any]:
    return eval_cache.settings(test, episodes, seed, sim, cfg.to_dict(), eval_cache.policy_digest(run_dir))


def cache_path(run_dir: str | Path, test: Any, episodes: int, *, seed: int = TEST_SEED, sim: str = "analytic",
               reward: str = "adaptive", r_min: str | None = None) -> Path:
    """Where :func:`evaluate_run` caches these metrics (``.json``; traces: ``.npz``)."""
    run_dir = resolve_run_dir(run_dir)
    cfg = evaluation_config(RunConfig.load(run_dir), reward, r_min)
    return run_dir / EVAL_DIR / f"{eval_cache.key(_settings(run_dir, scenarios.parse(test).canonical(), episodes, seed, sim, cfg))}.json"


def cached_metrics(run_dir: str | Path, test: Any, episodes: int, *, seed: int = TEST_SEED, sim: str = "analytic",
                   reward: str = "adaptive", r_min: str | None = None) -> dict[str, Any] | None:
    """What :func:`evaluate_run` cached for exactly these settings, or None; never evaluates
    (the tables of ``reproduce`` read the results its evaluation jobs wrote)."""
    run_dir = resolve_run_dir(run_dir)
    cfg = evaluation_config(RunConfig.load(run_dir), reward, r_min)
    s = _settings(run_dir, scenarios.parse(test).canonical(), episodes, seed, sim, cfg)
    return eval_cache.read_entry(run_dir / EVAL_DIR / f"{eval_cache.key(s)}.json", s)


def shielded_metrics(policy: Any, cfg: TaskConfig, test: Any, episodes: int, *, limit: float, seed: int = TEST_SEED,
                     sim: str = "analytic") -> dict[str, Any]:
    """The metrics of ``policy`` behind the force shield at ``limit`` N (with the margin
    of the simulator ``sim``) on task ``cfg``, plus the largest force of any step
    (``max_force``) and ``shield_limit``."""
    shielded = ForceShield(policy, limit, cfg, margin=for_simulator(sim, cfg))
    metrics, ro = evaluate_policy(shielded, test, episodes, seed=seed, config=cfg, make_env=simulator_factory(sim))
    metrics["max_force"] = float(ro.force.max())
    metrics["shield_limit"] = float(limit)
    return metrics


def evaluate_run(
    run_dir: str | Path,
    test: Any,
    episodes: int = 100,
    *,
    seed: int = TEST_SEED,
    sim: str = "analytic",
    reward: str = "adaptive",
    r_min: str | None = None,
    keep_rollout: bool = False,
    policy: Any = None,
    task: dict[str, Any] | None = None,
    shield: float | None = None,
) -> dict[str, Any]:
    """Metrics of one finished run (or ``pretrained:NAME``) on one test scenario (cached,
    except for shipped policies and shielded evaluations). ``sim``: the simulator,
    ``analytic`` or ``mujoco`` (:mod:`flexdisassembly.envs.simulators`), whatever agent
    backend trained the run; ``task``: task settings over the run's (the cache key holds
    the resulting config); ``shield``: a force limit in N, to score the policy behind the
    force shield (:func:`shielded_metrics`: adds ``max_force`` and ``shield_limit``)."""
    run_dir = resolve_run_dir(run_dir)
    rc = RunConfig.load(run_dir)
    scen = scenarios.parse(test)
    cfg = evaluation_config(rc, reward, r_min, task)
    own = policy is None
    policy = policy or load_run_policy(run_dir)  # first: a missing or broken policy is an error, never a cache hit
    if shield is not None:
        if keep_rollout:
            raise ValueError("keep_rollout: a shielded evaluation is not cached, so it keeps no rollout; drop shield")
        return shielded_metrics(policy, cfg, scen, episodes, limit=shield, seed=seed, sim=sim)
    if is_packaged(run_dir):
        if keep_rollout:
            raise ValueError(f"keep_rollout: {str(run_dir)!r} is a shipped policy (read-only); copy it to a run folder first")
        return evaluate_policy(policy, scen, episodes, seed=seed, config=cfg, make_env=simulator_factory(sim))[0]
    make_env = simulator_factory(sim)
    if not own:  # a policy object from the caller: its identity is unknown, nothing is cached
        return evaluate_policy(policy, scen, episodes, seed=seed, config=cfg, make_env=make_env)[0]
    s = _settings(run_dir, scen.canonical(), episodes, seed, sim, cfg)
    cache = run_dir / EVAL_DIR / f"{eval_cache.key(s)}.json"
    rollout_file = cache.with_suffix(".npz")
    cached = eval_cache.read_entry(cache, s)
    if cached is not None and (not keep_rollout or rollout_file.is_file()):
        return cached
    metrics, ro = evaluate_policy(policy, scen, episodes, seed=seed, config=cfg, make_env=make_env)
    about = {"run": str(run_dir), "test": scen.name, "test_text": scen.canonical(), "episodes": episodes, "seed": seed,
             "sim": sim, "task": cfg.to_dict()}
    try:  # the traces first: an entry that exists vouches for them
        if keep_rollout:
            cache.parent.mkdir(parents=True, exist_ok=True)
            ro.save(str(rollout_file))
    except OSError:
        pass  # unwritable folder: write_entry below fails the same way and says so
    eval_cache.write_entry(cache, s, metrics, about)
    return metrics


def evaluate_policy_file(path: str | Path, test: Any, episodes: int, *, seed: int = TEST_SEED, sim: str = "analytic",
                         reward: str = "adaptive", shield: float | None = None,
                         task: dict[str, Any] | None = None) -> dict[str, Any]:
    """Metrics of an exported ``.onnx`` policy on ``test`` (not cached: there is no run
    folder to keep them in). The file carries its run's task settings (metadata
    ``flexdisassembly.task``, written by ``flexdis export``), so it is scored on the task
    its run folder would be, with the evaluation's reward and ``task`` settings
    (:func:`evaluation_task`); ``shield`` as in :func:`evaluate_run`."""
    policy = load_policy(path)
    cfg = evaluation_task(policy.batched.task, reward, task=task)
    if shield is not None:
        return shielded_metrics(policy, cfg, test, episodes, limit=shield, seed=seed, sim=sim)
    return evaluate_policy(policy, test, episodes, seed=seed, config=cfg, make_env=simulator_factory(sim))[0]


def family_key(rc: RunConfig) -> str:
    """Which runs are seeds of one experiment: the same ``run.yaml`` apart from the seed.
    Runs of different families are never averaged (``flexdis evaluate``'s rows)."""
    d = rc.to_dict()
    d.pop("seed")
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


def config_differences(configs: list[RunConfig]) -> list[str]:
    """For each config, its settings (``hyperparameters.gamma=0.9``) that not all of
    ``configs`` share, seed excluded: what tells rows of one algorithm apart."""
    flat = [_flatten({k: v for k, v in rc.to_dict().items() if k != "seed"}) for rc in configs]
    keys = sorted({k for f in flat for k in f})
    varying = [k for k in keys if len({json.dumps(f.get(k), sort_keys=True, default=str) for f in flat}) > 1]
    return [", ".join(f"{k}={_short(f.get(k))}" for k in varying) for f in flat]


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _short(v: Any, width: int = 24) -> str:
    text = json.dumps(v, default=str) if not isinstance(v, str) else v
    return text if len(text) <= width else text[: width - 1] + "…"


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
    half = intervals.t_quantile(level, n - 1) * values.std(ddof=1) / math.sqrt(n)
    return (float(values.mean() - half), float(values.mean() + half))


#: Metrics that are rates in [0, 1]: their intervals stay inside (evaluation/intervals.py).
RATE_METRICS = ("success_rate", "extraction_rate")


def aggregate(per_seed: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean, std (ddof=1) and a 95 % interval over seeds of every numeric metric: for a
    rate a bootstrap over seeds (Wilson over the episodes of a single seed), plus its
    interquartile mean with a bootstrap interval; a Student-t interval otherwise."""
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
