"""Scripted controllers: reference paths (ideal, deg45) and a force-feedback baseline."""

from flexdisassembly.baselines.controllers import (
    CONTROLLERS,
    ForceFeedbackController,
    StraightLineController,
    make_controller,
    toward,
)

__all__ = ["CONTROLLERS", "ForceFeedbackController", "StraightLineController", "make_controller", "toward"]
