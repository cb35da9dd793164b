"""ROS 2 nodes (extra ``[ros]``): the controller that runs a policy on a cell, a
simulated cell behind the same topics, a cell brought up as a launch file would, and a
demo that runs them over DDS.

* :mod:`~flexdisassembly.ros2.topics`: topic and service names (relative), QoS, frames,
  rates, and the conversions between messages and the observation ``[ex, ey, ez, F, d]``;
* :mod:`~flexdisassembly.ros2.params`: the controller's parameters (type, range, live or
  between extractions), the docs' table and the shipped parameters file;
* :class:`~flexdisassembly.ros2.controller_node.ControllerNode` (``flexdis ros2 controller``), a
  lifecycle node; its policy and shield: :mod:`~flexdisassembly.ros2.policy_runtime`; its
  status: :mod:`~flexdisassembly.ros2.status` (``diagnostic_msgs/DiagnosticArray``);
* :class:`~flexdisassembly.ros2.sim.SimNode` (``flexdis ros2 sim``);
* :mod:`~flexdisassembly.ros2.launch`: node processes that die with their starter
  (``flexdis ros2 cell``, the demo); :mod:`~flexdisassembly.ros2.supervisor`: the operator
  of one cell; :func:`~flexdisassembly.ros2.demo.run_demo` (``flexdis ros2 demo``);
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


def init(ros_args: list[str] | None = None) -> None:
    """``rclpy.init`` with ``--ros-args`` (remaps, ``__ns``, ``-p``, ``--params-file``) and
    without rclpy's signal handlers: SIGINT and SIGTERM are handled by :func:`spin_until_interrupted`
    (and by the demo's own loop), never raised inside an rclpy call."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=["flexdis", "--ros-args", *ros_args] if ros_args else None,
               signal_handler_options=SignalHandlerOptions.NO)


def spin_until_interrupted(node, close=None) -> int:
    """Spin ``node`` until SIGINT or SIGTERM, then ``close()`` (if given), destroy it and
    shut rclpy down: the main loop of ``flexdis ros2 controller|sim``. The signals only set
    a flag that the loop reads every 0.1 s (a KeyboardInterrupt raised inside an rclpy call
    surfaces as a RuntimeError traceback)."""
    import signal
    import threading

    import rclpy

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        while not stop.is_set() and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        if close is not None:
            close()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
