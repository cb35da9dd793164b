"""TPE seeded per trial, so that a resumed study samples what an uninterrupted one would.

A plain ``TPESampler(seed=s)`` restarts its random stream at every process start: a
study stopped after trial 4 and resumed would give trial 5 the parameters an
uninterrupted run gave trial 0's position in the stream. Here trial ``n`` is sampled by
a TPE sampler seeded from ``(seed, n)``, so its parameters depend only on the seed, its
number and the trials finished before it (with one worker, the same history either
way; with several, the history depends on timing, as with any parallel TPE).
"""

from __future__ import annotations

from typing import Any

import optuna
from optuna.samplers import BaseSampler, TPESampler


def trial_seed(seed: int, number: int) -> int:
    return (int(seed) * 1_000_003 + int(number) * 7_919 + 12_345) % (2**32)


class TrialSeededTPE(BaseSampler):
    """Delegates every call for trial ``n`` to ``TPESampler(seed=trial_seed(seed, n), **tpe)``."""

    def __init__(self, seed: int = 0, **tpe: Any):
        self.seed = int(seed)
        self.tpe = dict(tpe)
        self._number: int | None = None
        self._sampler: TPESampler | None = None

    def _for(self, trial: Any) -> TPESampler:
        if self._sampler is None or self._number != trial.number:
            self._sampler = TPESampler(seed=trial_seed(self.seed, trial.number), **self.tpe)
            self._number = trial.number
        return self._sampler

    def infer_relative_search_space(self, study: optuna.Study, trial: Any) -> dict[str, Any]:
        return self._for(trial).infer_relative_search_space(study, trial)

    def sample_relative(self, study: optuna.Study, trial: Any, search_space: dict[str, Any]) -> dict[str, Any]:
        return self._for(trial).sample_relative(study, trial, search_space)

    def sample_independent(self, study: optuna.Study, trial: Any, param_name: str, param_distribution: Any) -> Any:
        return self._for(trial).sample_independent(study, trial, param_name, param_distribution)

    def before_trial(self, study: optuna.Study, trial: Any) -> None:
        self._for(trial).before_trial(study, trial)

    def after_trial(self, study: optuna.Study, trial: Any, state: Any, values: Any) -> None:
        self._for(trial).after_trial(study, trial, state, values)

    def reseed_rng(self) -> None:
        """Seeds come from the trial numbers; nothing to reseed."""
