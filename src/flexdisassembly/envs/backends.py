"""Old name of :mod:`flexdisassembly.envs.simulators` (analytic / mujoco are simulators,
not backends: "backend" means the agent backend, sb3 / jax). Kept so that code importing
it keeps working."""

from flexdisassembly.envs.simulators import SIMULATORS, make_mujoco_env, simulator_factory

ENV_BACKENDS = SIMULATORS
env_factory = simulator_factory

__all__ = ["ENV_BACKENDS", "env_factory", "make_mujoco_env"]
