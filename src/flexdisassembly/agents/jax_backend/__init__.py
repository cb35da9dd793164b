"""The JAX training backend: SAC, DDPG and PPO, every seed of a configuration trained
in one ``jax.jit``-compiled, ``jax.vmap``-ed program (docs/agents.md, "JAX backend").

* :func:`train_seeds` trains a group of run configs (identical except seed) and writes
  each seed's run folder (``run.yaml``, ``policy.npz``, ``curve.csv``, ``result.json``);
* :func:`load_jax_policy` returns the batched policy adapter of a finished run that the
  shared evaluation code (:mod:`flexdisassembly.evaluation`) rolls out.
"""

# First, before anything imports jax: it quiets XLA's C++ log of compilation-cache loads.
from flexdisassembly.agents.jax_backend import compile_cache  # noqa: F401  # isort: skip
from flexdisassembly.agents.jax_backend.policy import JaxPolicy, load_jax_policy
from flexdisassembly.agents.jax_backend.trainer import train_seeds

__all__ = ["JaxPolicy", "load_jax_policy", "train_seeds"]
