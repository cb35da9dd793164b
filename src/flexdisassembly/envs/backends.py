"""Which simulator runs an evaluation: ``--env {analytic, mujoco}`` on the CLI.

``env_factory(name)`` returns what :func:`flexdisassembly.evaluation.rollout` takes as
``make_env``: ``None`` for the analytic task (all episodes at once in the native vector
env) or a factory ``make_env(scenario, **task_settings) -> gymnasium.Env`` of a single
env with the same observation, action and info keys (``mujoco``: the simulated KUKA
LBR iiwa 14, :class:`~flexdisassembly.envs.mujoco_env.FlexibleExtractionMujocoEnv`).
"""

from __future__ import annotations

from typing import Any, Callable

ENV_BACKENDS = ("analytic", "mujoco")


def make_mujoco_env(scenario: Any, **settings: Any):
    """A :class:`~flexdisassembly.envs.mujoco_env.FlexibleExtractionMujocoEnv` (task and
    robot settings as keywords); MuJoCo is imported here, not before."""
    try:
        from flexdisassembly.envs.mujoco_env import FlexibleExtractionMujocoEnv
    except ImportError as exc:  # mujoco missing
        raise ImportError(
            f"--env mujoco needs the MuJoCo extra: pip install -c constraints.txt -e '.[mujoco]' ({exc})"
        ) from exc
    return FlexibleExtractionMujocoEnv(scenario, **settings)


def env_factory(name: str) -> Callable[..., Any] | None:
    if name == "analytic":
        return None
    if name == "mujoco":
        return make_mujoco_env
    raise ValueError(f"--env: unknown simulator {name!r}; allowed: {', '.join(ENV_BACKENDS)}")
