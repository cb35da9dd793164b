"""flexdisassembly: learning low-force robot control for disassembling flexible elements.

Importing the package registers the Gymnasium environments:

* ``flexdisassembly/FlexibleExtraction-v0``: the analytic task of the seed paper
  (with a native vector env as its ``vector_entry_point``).
* ``flexdisassembly/FlexibleExtractionMujoco-v0``: the same task on a simulated KUKA LBR
  iiwa 14 in MuJoCo (optional extra ``mujoco``; MuJoCo is imported only when the env is
  made).

:func:`load_policy` loads any policy (run folder, ``pretrained:NAME``, scripted
controller, ``.npz`` or exported ``.onnx``) behind one interface, ``act(obs)`` and
``reset()`` (:mod:`flexdisassembly.deployment`).
"""

from gymnasium.envs.registration import register, registry

from flexdisassembly.deployment.policy import load_policy
from flexdisassembly.envs import ENV_ID, MUJOCO_ENV_ID, FlexibleExtractionEnv, FlexibleExtractionVectorEnv
from flexdisassembly.scenarios import Scenario, ScenarioError
from flexdisassembly.task import TaskConfig

__version__ = "0.1.0"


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

__all__ = ["ENV_ID", "MUJOCO_ENV_ID", "FlexibleExtractionEnv", "FlexibleExtractionVectorEnv", "Scenario", "ScenarioError", "TaskConfig", "__version__", "load_policy"]
