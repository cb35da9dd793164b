"""The interface every JAX agent implements: what :mod:`~.trainer` relies on, and nothing more.

An agent is a plain object built from its typed config (:mod:`~.configs`), the (jittable)
env and the run's step budget. Its methods are pure functions of their arguments,
written for ONE seed: the trainer ``jax.vmap``-s :meth:`JaxAgent.init` over seeds and
``jax.lax.scan``-s :meth:`JaxAgent.iteration` inside one ``jax.jit``-compiled chunk, as
rejax's agents (``init`` / ``train_iteration``) and CleanRL's loops read top to bottom.
The implementations: :class:`~.ppo.PPO`, and :class:`~.sac.SAC` and :class:`~.ddpg.DDPG`
on the shared off-policy loop :class:`~.offpolicy.OffPolicyAgent`.
"""

from __future__ import annotations

from typing import Any, Protocol, TypeVar, runtime_checkable

import jax

from flexdisassembly.agents.jax_backend.common import EpisodeStats

State = TypeVar("State", bound="TrainingState")


@runtime_checkable
class TrainingState(Protocol):
    """An agent's whole training state: a ``NamedTuple`` (a pytree the trainer can vmap,
    donate, checkpoint leaf by leaf and restore) with the episode statistics the trainer
    reads and clears between chunks."""

    stats: EpisodeStats

    def _replace(self: State, **changes: Any) -> State: ...  # noqa: PYI019 (typing.Self needs Python 3.11)


@runtime_checkable
class JaxAgent(Protocol[State]):
    """What :func:`~.trainer.train_seeds` needs of an agent.

    The run's budget in iterations: the trainer runs iterations ``0 .. total_iters - 1``
    (``t`` is shared by all seeds, so warm-up switches on ``t`` are real branches), each
    ``steps_per_iter`` env steps of one seed, ``total_steps`` in all (PPO rounds the
    budget up to whole rollouts, as SB3).
    """

    steps_per_iter: int
    """Env steps of one seed per :meth:`iteration` (all parallel envs together)."""
    total_iters: int
    """Iterations of the whole run."""
    total_steps: int
    """``total_iters * steps_per_iter``: the env steps the run trains (``result.json``'s ``steps``)."""
    normalize_obs: bool
    """Whether the saved policy normalises observations (``policy.npz``'s ``normalize_observations``)."""

    def init(self, key: jax.Array, env_params: Any = None) -> State:
        """The initial state of one seed (networks, optimiser, envs reset, statistics).
        ``env_params``: the scenario and reward variant as data
        (:class:`~flexdisassembly.envs.jax_env.EnvParams`; None: the env's own)."""
        ...

    def iteration(self, state: State, t: jax.Array, env_params: Any = None) -> State:
        """One training iteration ``t`` (a scalar int32): collect, update. Pure and jittable.
        ``env_params`` as in :meth:`init` (the trainer passes them, so that one compiled
        program serves every scenario)."""
        ...

    def policy(self, state: State) -> dict[str, jax.Array]:
        """The arrays of ``policy.npz`` (the deterministic actor and the observation statistics),
        without the kind keys the trainer adds (:func:`~.trainer.save_policy`)."""
        ...
