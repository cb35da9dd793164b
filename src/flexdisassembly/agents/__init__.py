"""Agents: training runs (SAC, DDPG, PPO) on either agent backend (``sb3``, ``jax``), and
trained policies.

* :func:`train` trains one :class:`RunConfig` into a run folder (resuming if it was
  interrupted, returning at once if it finished).
* :func:`load_run_policy` turns a finished run folder (or ``pretrained:NAME``) into a
  batched, deterministic policy (``reset(n)``, ``policy(obs, info) -> actions``) for
  :mod:`flexdisassembly.evaluation`. Any other name (a scripted controller, a policy
  file) is resolved by :func:`flexdisassembly.load_policy`, which uses this one for
  run folders.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from flexdisassembly.agents import jax_backend, sb3_backend
from flexdisassembly.agents.policy_file import NumpyPolicy, load_npz_policy
from flexdisassembly.agents.pretrained import resolve_run_dir
from flexdisassembly.agents.hyperparams import ALGOS, BACKENDS
from flexdisassembly.agents.run_config import RunConfig, default_hyperparameters
from flexdisassembly.agents.run_folder import POLICY_FILE, RUN_FILE, is_finished, read_result
from flexdisassembly.agents.sb3_export import load_sb3_policy


def fastest_backend() -> str:
    """``jax`` where JAX is installed (the faster backend on the whole protocol, with equal
    results; the measured ratio and its command: docs/benchmarks.md), else ``sb3``."""
    import importlib.util

    return "jax" if importlib.util.find_spec("jax") is not None and importlib.util.find_spec("optax") is not None else "sb3"


def train(rc: RunConfig, run_dir: str | Path, **kwargs: Any) -> dict[str, Any]:
    """Train ``rc`` into ``run_dir`` with its agent backend; returns ``result.json``'s content
    (the same keys on both backends: :data:`flexdisassembly.agents.run_folder.RESULT_FIELDS`)."""
    if rc.backend == "sb3":
        return sb3_backend.train(rc, run_dir, **kwargs)
    if rc.backend == "jax":
        return jax_backend.train_seeds([rc], [Path(run_dir)], **kwargs)[0]
    raise ValueError(f"backend: unknown agent backend {rc.backend!r}; allowed: {', '.join(BACKENDS)}")


def load_run_policy(run_dir: str | Path) -> NumpyPolicy:
    """The trained policy of a finished run folder (or ``pretrained:NAME``), whatever its
    backend: its ``policy.npz`` played by :class:`NumpyPolicy` (SB3's runs with SB3's
    float32 rounding), with the run's horizon for features with a clock."""
    run_dir = resolve_run_dir(run_dir)
    if not (run_dir / RUN_FILE).is_file():
        raise FileNotFoundError(f"run folder: {str(run_dir)!r} has no {RUN_FILE} (not a run folder?)")
    rc = RunConfig.load(run_dir)
    if not is_finished(run_dir):
        raise FileNotFoundError(f"run folder: {str(run_dir)!r} is not finished (no result.json); rerun its train command")
    read_result(run_dir)  # a garbage, null or list result.json is a damaged run: one clear line
    if rc.backend == "sb3":
        return load_sb3_policy(run_dir)
    # unnamed: whoever shows it names it by its run folder (flexdisassembly.deployment.policy)
    return load_npz_policy(run_dir / POLICY_FILE, rc.task.horizon, name="")


__all__ = [
    "ALGOS", "BACKENDS", "RunConfig", "default_hyperparameters", "fastest_backend", "is_finished", "load_run_policy", "train",
]
