"""Gymnasium environments of the extraction task."""

from flexdisassembly.envs.extraction import FlexibleExtractionEnv
from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

ENV_ID = "flexdisassembly/FlexibleExtraction-v0"
#: The same task on the simulated KUKA LBR iiwa 14 (``envs/mujoco_env.py``, imported lazily).
MUJOCO_ENV_ID = "flexdisassembly/FlexibleExtractionMujoco-v0"

__all__ = ["ENV_ID", "MUJOCO_ENV_ID", "FlexibleExtractionEnv", "FlexibleExtractionVectorEnv"]
