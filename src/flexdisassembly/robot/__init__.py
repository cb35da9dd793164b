"""The simulated KUKA LBR iiwa 14 R820: MJCF model, reference kinematics, Cartesian controller,
and the one run-time arm (:mod:`flexdisassembly.robot.runtime`: data, controller, F/T tare and
sensed force, the element's wrench, minimum-jerk moves, renderer, clock) that the MuJoCo
extraction env and the door cell both drive.

Importing this package does not import MuJoCo; the functions that need it do. On a
Linux machine without a display it defaults ``MUJOCO_GL`` to ``egl`` (headless
rendering; ``osmesa`` is the software fallback), which only takes effect if MuJoCo has
not been imported yet.
"""

import os
import sys

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")
