"""Evaluation: roll policies out, compute the paper's metrics."""

from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.metrics import THRESHOLDS_DEG, summarize
from flexdisassembly.evaluation.rollout import Rollout, rollout

__all__ = ["THRESHOLDS_DEG", "Rollout", "evaluate_policy", "rollout", "summarize"]
