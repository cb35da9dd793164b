"""Successive halving for populations: a batch of trials that report together competes as a whole.

Optuna's ``SuccessiveHalvingPruner`` records a trial's rung value when the trial is asked, and
compares it with the values recorded before: in a population, whose members report the same
step at once and are asked one after another, the first member asked competes with itself
alone (always promoted) and the last with all (the order decides). This pruner reads the
intermediate values instead: at rung ``k`` (env step ``min_resource * reduction_factor ** k``)
a trial competes with every trial of the study (running, complete or pruned) that reported a
value at or past that step, each by its first such value, its batch included. It goes on if
its value is among the top ``1 / reduction_factor`` of them (Optuna's promotion rule: with
fewer than ``reduction_factor`` competitors, only the best), so the decision depends on who
reported, not on the order of asking. Stateless: several workers and resumed studies see the
same rule.
"""

from __future__ import annotations

import math
from typing import Any

from optuna.pruners import BasePruner
from optuna.trial import TrialState


class PopulationHalving(BasePruner):
    """Synchronous-batch successive halving over env steps (see the module doc)."""

    def __init__(self, min_resource: int, reduction_factor: int = 2):
        if min_resource < 1 or reduction_factor < 2:
            raise ValueError(f"pruner: min_resource must be >= 1 and reduction_factor >= 2, got {min_resource} "
                             f"and {reduction_factor}")
        self.min_resource, self.reduction_factor = min_resource, reduction_factor

    def rung_steps(self, up_to: int) -> list[int]:
        """The rungs' env steps up to ``up_to``."""
        out, r = [], self.min_resource
        while r <= up_to:
            out.append(r)
            r *= self.reduction_factor
        return out

    def prune(self, study: Any, trial: Any) -> bool:
        step = trial.last_step
        if step is None:
            return False
        value = trial.intermediate_values[step]
        earlier = [s for s in trial.intermediate_values if s < step]
        crossed = [r for r in self.rung_steps(step) if not any(s >= r for s in earlier)]
        if not crossed:  # no rung reached for the first time at this report
            return False
        if math.isnan(value):
            return True
        rung = crossed[-1]
        competing = [value]
        for t in study.get_trials(deepcopy=False):
            if t.number == trial.number or t.state not in (TrialState.RUNNING, TrialState.COMPLETE, TrialState.PRUNED):
                continue
            past = sorted(s for s in t.intermediate_values if s >= rung)
            if past and math.isfinite(t.intermediate_values[past[0]]):
                competing.append(t.intermediate_values[past[0]])
        keep = max(1, len(competing) // self.reduction_factor)
        best_first = sorted(competing, reverse=study.direction.name == "MAXIMIZE")
        threshold = best_first[keep - 1]
        return value < threshold if study.direction.name == "MAXIMIZE" else value > threshold
