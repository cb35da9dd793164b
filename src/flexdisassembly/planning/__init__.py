"""Removing a whole seal: the refrigerator-door cell and its hybrid planning architecture.

The paper's use case (section 4.1.2, its Figure 5): a *global planner* orders the grasp
points along the seal and plans the robot's moves between them, a *local planner* (the
RL policy, or a scripted controller) extracts the seal at each point with low force,
and a *planner manager* switches between the two until every point is done.

Modules, one concept each:

* :mod:`~flexdisassembly.planning.door_config`: the door configuration's sections, validated.
* :mod:`~flexdisassembly.planning.door_files`: shipped door configs and YAML files.
* :mod:`~flexdisassembly.planning.grasp`: the cell design, the seal's path, its grasp points
  with their local frames and element parameters.
* :mod:`~flexdisassembly.planning.scene`: the MJCF scene of the cell.
* :mod:`~flexdisassembly.planning.seal`: the deformable seal (a MuJoCo 1D flex rod held by
  attachments that let go when drawn out) and its runtime state.
* :mod:`~flexdisassembly.planning.calibration`: the seal's pull test and the element fitted to it.
* :mod:`~flexdisassembly.planning.cell`: the simulated cell at run time: arm, mobile base,
  gripper, force source (analytic or deformable), sensing in a grasp point's frame.
* :mod:`~flexdisassembly.planning.global_planner`: point order, robot stations, IK, joint-space
  transfers checked for collisions against the door.
* :mod:`~flexdisassembly.planning.manager`: the planner manager's state machine and event log.
* :mod:`~flexdisassembly.planning.local_planner`: trained agents and scripted controllers as
  local planners.
* :mod:`~flexdisassembly.planning.disassembly`: one whole door, start to finish, and its results.

Importing this package does not import MuJoCo.
"""
