"""The JAX training backend: SAC, DDPG and PPO, every seed of a configuration trained
in one ``jax.jit``-compiled, ``jax.vmap``-ed program (docs/agents.md, "JAX backend").

* :func:`train_seeds` trains a group of run configs (identical except seed) and writes
  each seed's run folder (``run.yaml``, ``policy.npz``, ``curve.csv``, ``result.json``);
* the runs it writes are played, as SB3's, by the one numpy player of the policy file
  (:class:`flexdisassembly.agents.policy_file.NumpyPolicy`).

Loading and evaluating a trained policy needs numpy only: the trainer (and with it JAX)
is imported on first use of :func:`train_seeds`, not when this package is imported.
"""

from typing import Any

# First, before anything imports jax: it quiets XLA's C++ log of compilation-cache loads.
from flexdisassembly.agents.jax_backend import compile_cache  # noqa: F401  # isort: skip


def __getattr__(name: str) -> Any:
    if name == "train_seeds":
        # lazy: jax (loading a policy must not import it)
        from flexdisassembly.agents.jax_backend.trainer import train_seeds

        return train_seeds
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["train_seeds"]
