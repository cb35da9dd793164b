"""One evaluation: a policy on a test scenario."""

from __future__ import annotations

from typing import Any, Callable

from flexdisassembly.evaluation.metrics import summarize
from flexdisassembly.evaluation.rollout import Rollout, rollout
from flexdisassembly.task import TaskConfig

#: Default seed of test episodes: far from the training seeds (0..N) so test elements
#: are not the ones an agent saw first in training.
TEST_SEED = 1_000_000


def evaluate_policy(
    policy: Any,
    scenario: Any,
    episodes: int = 100,
    *,
    seed: int = TEST_SEED,
    config: TaskConfig | None = None,
    make_env: Callable[..., Any] | None = None,
) -> tuple[dict[str, Any], Rollout]:
    """Metrics (:func:`~flexdisassembly.evaluation.metrics.summarize`) of ``policy`` on
    ``episodes`` elements of ``scenario``, and the rollout they came from."""
    cfg = config or TaskConfig()
    ro = rollout(policy, scenario, episodes, seed=seed, config=cfg, make_env=make_env)
    return summarize(ro), ro
