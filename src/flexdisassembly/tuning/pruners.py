"""Successive halving for populations: a batch of trials that report together competes as a whole.

Optuna's ``SuccessiveHalvingPruner`` records a trial's rung value when the trial is asked, and
compares it with the values recorded before: in a population, whose members report the same
step at once and are asked one after another, the first member asked competes with itself
alone (always promoted) and the last with all (the order decides). This pruner reads the
intermediate values instead. Rungs count reports, not env steps (a population's chunks are
whole iterations, so its reports fall a little before multiples of ``eval_every``): at the
``first_rung * reduction_factor ** k``-th report a trial competes with every trial of the study
(running, complete or pruned) that made at least as many reports, each by its report of that
rank, its batch included. It goes on if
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
    """Synchronous-batch successive halving over evaluations (see the module doc)."""

    def __init__(self, first_rung: int = 1, reduction_factor: int = 2):
        if first_rung < 1 or reduction_factor < 2:
            raise ValueError(f"pruner: the first rung must be >= 1 evaluation and reduction_factor >= 2, got "
                             f"{first_rung} and {reduction_factor}")
        self.first_rung, self.reduction_factor = first_rung, reduction_factor

    def rungs(self, up_to: int) -> list[int]:
        """The rungs (report counts) up to ``up_to`` reports."""
        out, r = [], self.first_rung
        while r <= up_to:
            out.append(r)
            r *= self.reduction_factor
        return out

    def prune(self, study: Any, trial: Any) -> bool:
        steps = sorted(trial.intermediate_values)
        if not steps or len(steps) not in self.rungs(len(steps)):
            return False  # no rung at this report
        rung = len(steps)
        value = trial.intermediate_values[steps[-1]]
        if math.isnan(value):
            return True
        competing = [value]
        for t in study.get_trials(deepcopy=False):
            if t.number == trial.number or t.state not in (TrialState.RUNNING, TrialState.COMPLETE, TrialState.PRUNED):
                continue
            if len(t.intermediate_values) >= rung:
                v = t.intermediate_values[sorted(t.intermediate_values)[rung - 1]]
                if math.isfinite(v):
                    competing.append(v)
        keep = max(1, len(competing) // self.reduction_factor)
        best_first = sorted(competing, reverse=study.direction.name == "MAXIMIZE")
        threshold = best_first[keep - 1]
        return value < threshold if study.direction.name == "MAXIMIZE" else value > threshold
