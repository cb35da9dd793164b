"""What a trial measures: train one config on the tuning scenario, score it on held-out
episodes, report intermediate scores to the pruner.

* Objective (maximised): ``mean_reward + success_rate`` on :data:`VALIDATION_SEED`
  episodes of the tuning scenario, the two metrics the paper tunes and reports (its
  Table 2), with equal weight: ``mean_reward`` (mean per-step normalised reward) lies in
  [-1, 1] and ``success_rate`` in [0, 1], so a config that extracts more often wins
  unless the other one's reward is higher by more than the success gap. Both parts are
  kept as the trial's user attributes.
* Validation episodes start at seed 2,000,000: neither the training seeds (below
  1,000,000) nor the test episodes of ``evaluate``/``reproduce`` (1,000,000 and up), so a
  tuned config is not chosen on the episodes it is later reported on.
* Every ``eval_every`` steps the current model (with its current observation
  normalisation, exactly as :class:`~flexdisassembly.agents.sb3_backend.SB3Policy`
  applies it) plays ``eval_episodes`` validation episodes; the score is reported at
  step ``k * eval_every`` and the pruner may stop the trial there. Evaluating does not
  change training (deterministic actions, separate envs).
* A trial trains into ``OUT/trials/trial_NNNN`` (NNNN: the trial's number, or for a
  retry the number of the trial it retries, whose checkpoint it resumes) with seed
  ``seed + NNNN``.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents import train
from flexdisassembly.observation.features import make_features
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.runs import evaluate_run, evaluation_config
from flexdisassembly.io import atomic_write_json
from flexdisassembly.tuning.space import TUNING_BACKEND

VALIDATION_SEED = 2_000_000
TRIALS_DIR = "trials"
PRUNED_FILE = "pruned.json"
#: User attribute of a retry: the number of the trial it redoes (that trial's slot, folder, seed).
RETRY_OF = "retry_of"


def objective_value(metrics: dict[str, Any]) -> float:
    return float(metrics["mean_reward"]) + float(metrics["success_rate"])


def trial_dir(out: str | Path, root: int) -> Path:
    return Path(out) / TRIALS_DIR / f"trial_{root:04d}"


def root_number(trial: Any) -> int:
    """The slot of a trial: its own number, or the one of the trial it retries."""
    return int(trial.user_attrs.get(RETRY_OF, trial.number))


class Pruned(Exception):
    """Raised inside training when the pruner stops the trial."""

    def __init__(self, step: int, value: float):
        super().__init__(f"pruned at step {step} (score {value:.3f})")
        self.step, self.value = step, value


class LivePolicy:
    """The model being trained as a batched deterministic policy: the run's observation
    features and the current normalisation statistics, applied as
    :class:`~flexdisassembly.agents.sb3_backend.SB3Policy` applies the saved ones."""

    def __init__(self, model: Any, rc: Any):
        self.model = model
        self.venv = model.get_vec_normalize_env()
        self._features = make_features(rc.hyperparameters.get("features"), rc.task.horizon)
        self._fresh = True

    def reset(self, n: int) -> None:
        self._fresh = True

    def __call__(self, obs: np.ndarray, info: Any = None) -> np.ndarray:
        x = obs
        if self._features is not None:
            x = self._features.reset(obs) if self._fresh else self._features.push(obs)
        self._fresh = False
        if self.venv is not None:
            x = self.venv.normalize_obs(x)
        actions, _ = self.model.predict(np.asarray(x, dtype=np.float32), deterministic=True)
        actions = np.asarray(actions, dtype=np.float32).reshape(obs.shape[0], 3)
        return actions if self._features is None else self._features.to_world(actions)


def pruning_callback(trial: Any, rc: Any, every: int, episodes: int, seed: int = VALIDATION_SEED):
    """An SB3 callback: evaluate every ``every`` steps, report, raise :class:`Pruned`."""
    from stable_baselines3.common.callbacks import BaseCallback

    cfg = evaluation_config(rc)

    class ReportAndPrune(BaseCallback):
        def _init_callback(self) -> None:
            self.next_k = self.model.num_timesteps // every + 1

        def _on_step(self) -> bool:
            while self.model.num_timesteps >= self.next_k * every and self.next_k * every < rc.steps:
                step = self.next_k * every
                self.next_k += 1
                metrics, _ = evaluate_policy(LivePolicy(self.model, rc), rc.scenario, episodes, seed=seed, config=cfg)
                value = objective_value(metrics)
                trial.report(value, step)
                if trial.should_prune():
                    raise Pruned(step, value)
            return True

    return ReportAndPrune()


def run_trial(trial: Any, job: Any, space: Any) -> float:
    """Train and score the config ``space`` suggests for ``trial`` (``job``: a TuneJob)."""
    import optuna

    root = root_number(trial)
    hp = space.suggest(trial)
    rc = RunConfig(algo=job.algo, scenario=job.scenario, steps=job.steps, seed=job.seed + root, backend=TUNING_BACKEND,
                   hyperparameters=hp, task=dict(job.task))
    run_dir = trial_dir(job.out, root)
    trial.set_user_attr("run_dir", str(run_dir))
    trial.set_user_attr("seed", rc.seed)
    callback = pruning_callback(trial, rc, job.eval_every, job.eval_episodes)
    try:
        train(rc, run_dir, progress=False, checkpoint_every=job.eval_every, callback=callback)
    except Pruned as p:
        atomic_write_json(run_dir / PRUNED_FILE, {"step": p.step, "score": p.value, "trial": trial.number})
        shutil.rmtree(run_dir / "checkpoint", ignore_errors=True)  # never resumed
        raise optuna.TrialPruned(str(p)) from None
    return score_run(trial, run_dir, rc, job)


def score_run(trial: Any, run_dir: Path, rc: RunConfig, job: Any) -> float:
    """A trained trial's score on ``job.episodes`` validation episodes (both backends), kept
    with its two parts as the trial's user attributes."""
    metrics = evaluate_run(run_dir, rc.scenario, job.episodes, seed=VALIDATION_SEED)
    trial.set_user_attr("mean_reward", float(metrics["mean_reward"]))
    trial.set_user_attr("success_rate", float(metrics["success_rate"]))
    return objective_value(metrics)
