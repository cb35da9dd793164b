"""ROS 2 nodes (extra ``[ros]``): the controller that runs a policy on a cell, a
simulated cell behind the same topics, and a demo that runs both over DDS.

* :mod:`~flexdisassembly.ros2.interface`: topic, service and frame names, rates, and
  the conversions between messages and the observation ``[ex, ey, ez, F, d]``;
* :class:`~flexdisassembly.ros2.controller.ControllerNode` (``flexdis ros2 controller``);
* :class:`~flexdisassembly.ros2.sim.SimNode` (``flexdis ros2 sim``);
* :func:`~flexdisassembly.ros2.demo.run_demo` (``flexdis ros2 demo``);
* :mod:`~flexdisassembly.ros2.netns`: running them in a network namespace holding only
  loopback, so no DDS packet leaves the machine.

rclpy is imported by the node modules only; :func:`require_rclpy` turns its absence into
one line naming the extra (:mod:`flexdisassembly.extras`).
"""

from flexdisassembly.extras import require


def require_rclpy():
    """``rclpy``, or :class:`~flexdisassembly.extras.MissingPiece` naming the extra to install."""
    require("ros")
    import rclpy

    return rclpy


def spin_until_interrupted(node, close=None) -> int:
    """Spin ``node`` until Ctrl-C (or SIGINT from the demo), then ``close()`` (if given),
    destroy it and shut rclpy down: the main loop of ``flexdis ros2 controller|sim``."""
    import rclpy

    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        if close is not None:
            close()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
