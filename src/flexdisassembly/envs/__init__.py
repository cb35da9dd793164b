"""Gymnasium environments of the extraction task.

The env ids are plain text here; the env classes are imported on first use (a module
``__getattr__``), so that registering the ids (``import flexdisassembly``) does not load
the envs."""

import importlib
from typing import Any

ENV_ID = "flexdisassembly/FlexibleExtraction-v0"
#: The same task on the simulated KUKA LBR iiwa 14 (``envs/mujoco_env.py``, imported lazily).
MUJOCO_ENV_ID = "flexdisassembly/FlexibleExtractionMujoco-v0"

#: The package's env classes, each loaded from its module on first use: name -> module.
_LAZY = {"FlexibleExtractionEnv": "flexdisassembly.envs.extraction",
         "FlexibleExtractionVectorEnv": "flexdisassembly.envs.vector"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["ENV_ID", "MUJOCO_ENV_ID", "FlexibleExtractionEnv", "FlexibleExtractionVectorEnv"]
