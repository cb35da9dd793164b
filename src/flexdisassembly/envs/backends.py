"""Which simulator runs an evaluation: ``--env {analytic, ...}`` on the CLI.

``env_factory(name)`` returns what :func:`flexdisassembly.evaluation.rollout` takes as
``make_env``: ``None`` for the analytic task (all episodes at once in the native vector
env) or a factory ``make_env(scenario, **task_settings) -> gymnasium.Env`` of a single
env with the same observation, action and info keys.
"""

from __future__ import annotations

from typing import Any, Callable

ENV_BACKENDS = ("analytic",)


def env_factory(name: str) -> Callable[..., Any] | None:
    if name == "analytic":
        return None
    raise ValueError(f"--env: unknown simulator {name!r}; allowed: {', '.join(ENV_BACKENDS)}")
