"""Physics of the flexible element: the force model shared by every simulator (the
analytic env, its JAX twin, the MuJoCo robot) and so by both agent backends."""

from flexdisassembly.physics.force import (
    DEFAULT_CONSTRAINT_FORCE,
    ForceState,
    force_components,
    force_on_gripper,
    force_state,
    ideal_path_force,
    interaction_force,
    off_axis_force,
    preferred_direction,
    pull_components,
    sensed_force,
)

__all__ = [
    "DEFAULT_CONSTRAINT_FORCE",
    "ForceState",
    "force_components",
    "force_on_gripper",
    "force_state",
    "ideal_path_force",
    "interaction_force",
    "off_axis_force",
    "preferred_direction",
    "pull_components",
    "sensed_force",
]
