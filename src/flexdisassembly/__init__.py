"""flexdisassembly: learning low-force robot control for disassembling flexible elements.

Importing the package registers the Gymnasium environments, and nothing more is loaded
until it is used (``import flexdisassembly.physics.force`` loads the force model, not the
agents, deployment or ONNX):

* ``flexdisassembly/FlexibleExtraction-v0``: the analytic task of the seed paper
  (with a native vector env as its ``vector_entry_point``).
* ``flexdisassembly/FlexibleExtractionMujoco-v0``: the same task on a simulated KUKA LBR
  iiwa 14 in MuJoCo (optional extra ``mujoco``; MuJoCo is imported only when the env is
  made).

:func:`load_policy` loads any policy (run folder, ``pretrained:NAME``, scripted
controller, ``.npz`` or exported ``.onnx``) behind one interface, ``act(obs)`` and
``reset()`` (:mod:`flexdisassembly.deployment`). It and the other names below are looked
up on first use (a module ``__getattr__``, PEP 562).
"""

import importlib
from typing import Any

from gymnasium.envs.registration import register, registry

from flexdisassembly.envs import ENV_ID, MUJOCO_ENV_ID

__version__ = "0.1.0"

#: The facade's names, each loaded from its home on first use: name -> module.
_LAZY = {
    "load_policy": "flexdisassembly.deployment.policy",
    "FlexibleExtractionEnv": "flexdisassembly.envs.extraction",
    "FlexibleExtractionVectorEnv": "flexdisassembly.envs.vector",
    "Scenario": "flexdisassembly.scenarios",
    "ScenarioError": "flexdisassembly.scenarios",
    "TaskConfig": "flexdisassembly.task",
}

# entry points as text: gymnasium imports the env's module when the env is made
if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="flexdisassembly.envs.extraction:FlexibleExtractionEnv",
        vector_entry_point="flexdisassembly.envs.vector:FlexibleExtractionVectorEnv",
        disable_env_checker=False,
    )

if MUJOCO_ENV_ID not in registry:
    register(
        id=MUJOCO_ENV_ID,
        entry_point="flexdisassembly.envs.mujoco_env:FlexibleExtractionMujocoEnv",
        disable_env_checker=False,
    )


def __getattr__(name: str) -> Any:
    """The facade's names (:data:`_LAZY`), imported on first use, so that importing the
    package (or any module in it) does not load the agents, deployment and ONNX export."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # looked up once
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["ENV_ID", "MUJOCO_ENV_ID", "FlexibleExtractionEnv", "FlexibleExtractionVectorEnv", "Scenario", "ScenarioError", "TaskConfig", "__version__", "load_policy"]
