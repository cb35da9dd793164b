"""Gymnasium environments of the extraction task."""

from flexdisassembly.envs.extraction import FlexibleExtractionEnv
from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv

ENV_ID = "flexdisassembly/FlexibleExtraction-v0"

__all__ = ["ENV_ID", "FlexibleExtractionEnv", "FlexibleExtractionVectorEnv"]
