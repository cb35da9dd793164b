"""``flexdis ros2 sim``: a simulated cell behind the controller's topics and services.

It holds one single env, the analytic element (:class:`~flexdisassembly.envs.extraction.FlexibleExtractionEnv`)
or, with ``robot=True``, the MuJoCo iiwa 14 with it
(:class:`~flexdisassembly.envs.mujoco_env.FlexibleExtractionMujocoEnv`, whose arm is the
one simulated-arm runtime, :class:`~flexdisassembly.robot.runtime.SimulatedArm`), and

* publishes the F/T wrench and the tool pose at ``sensor_rate`` Hz and right after each
  move, stamped with the stamp of the last target it applied (the controller's ack);
* applies each target it receives as one env step: the move from the tool position to
  the target, clipped to ``max_step`` per axis as the env does;
* ``~/reset``: the next element (episode ``i`` uses seed ``seed + i``, the
  elements ``flexdis evaluate`` meets) with the tool at G plus the start offset;
* ``~/report``: the last episode's trace and outcome as JSON.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.envs.simulators import make_mujoco_env
from flexdisassembly.envs.extraction import FlexibleExtractionEnv
from flexdisassembly.ros2 import topics as I
from flexdisassembly.ros2 import params as P
from flexdisassembly.ros2 import init, require_rclpy, spin_until_interrupted

rclpy = require_rclpy()
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from std_srvs.srv import Trigger


class SimNode(Node):
    """The simulated cell node."""

    def __init__(self, scenario: str, *, robot: bool = False, seed: int = 1_000_000, sensor_rate: float = I.SENSOR_RATE_HZ,
                 grasp_point: tuple[float, float, float] = I.GRASP_POINT, frame_id: str = I.FRAME_ID, **task: Any):
        super().__init__(I.SIM_NODE)
        scenario, robot, seed, sensor_rate = self._declare(scenario=str(scenario), robot=bool(robot), seed=int(seed),
                                                           sensor_rate=float(sensor_rate))
        self.scenario = scenarios.parse(scenario)
        if robot:
            self.env = make_mujoco_env(self.scenario, **task)
        else:
            self.env = FlexibleExtractionEnv(self.scenario, **task)
        self.config = self.env.config
        self.robot = robot
        self.seed = int(seed)
        self.episode, self.resets = 0, 0  # episode i draws its element with seed + i, as evaluate's rollout does
        self.grasp_point = np.asarray(grasp_point, np.float64)
        self.frame_id = frame_id
        self.ack = 0
        self.obs: np.ndarray | None = None
        self.trace: dict[str, list] = {}
        self.done = True
        self.wrench_pub = self.create_publisher(WrenchStamped, I.WRENCH_TOPIC, I.sensor_qos())
        self.pose_pub = self.create_publisher(PoseStamped, I.POSE_TOPIC, I.sensor_qos())
        self.create_subscription(PoseStamped, I.TARGET_TOPIC, self._on_target, I.reliable_qos())
        self.create_service(Trigger, I.SIM_RESET_SERVICE, self._on_reset)
        self.create_service(Trigger, I.SIM_REPORT_SERVICE, self._on_report)
        self.create_timer(1.0 / sensor_rate, self._publish)
        self._reset(0)  # the tool at G of the first element until the first ~/reset (which redraws it)
        self.get_logger().info(f"sim ready: {'iiwa 14 (MuJoCo)' if robot else 'analytic element'}, scenario "
                               f"{self.scenario.name}, sensors at {sensor_rate:g} Hz")

    def _declare(self, **defaults: Any) -> list[Any]:
        """The sim's settings as read-only parameters (``-p``/``--params-file`` win over the
        flags): what the cell runs is visible with ``ros2 param get``, and fixed."""
        out = []
        for name, value in defaults.items():
            desc = ParameterDescriptor(name=name, read_only=True, description="read-only: restart the sim to change it")
            if name == "seed":
                desc.integer_range = [IntegerRange(from_value=0, to_value=I.SEED_MAX, step=1)]
            if name == "sensor_rate":
                desc.floating_point_range = [FloatingPointRange(from_value=0.1, to_value=2000.0, step=0.0)]
            try:
                out.append(self.declare_parameter(name, value, desc).value)
            except ParameterException as exc:
                raise ValueError(f"{name}: refused ({str(exc).split('Reason: ')[-1]})") from None
        return out

    def _reset(self, episode: int) -> dict[str, Any]:
        self.episode = episode
        self.obs, info = self.env.reset(seed=self.seed + self.episode)
        self.k, self.phi_deg = float(info["k"]), float(info["phi_deg"])
        self.trace = {"position": [self.obs[:3].tolist()], "sensed_force": [float(self.obs[3])], "force": [info["force"]],
                      "distance": [info["distance"]], "theta_deg": [info["theta_deg"]], "reward": []}
        self.success = False
        self.done = False
        self._publish()
        return {"episode": self.episode, "seed": self.seed + self.episode, "k": self.k, "phi_deg": self.phi_deg}

    def _publish(self) -> None:
        if self.obs is None:
            return
        e = self.obs[:3].astype(np.float64)
        # the force vector on the tool: the sensed magnitude, pulling back toward G
        d = np.linalg.norm(e)
        f_vec = -e / d * float(self.obs[3]) if d > 0 else np.zeros(3)
        self.wrench_pub.publish(I.wrench_msg(f_vec, self.frame_id, self.ack))
        self.pose_pub.publish(I.pose_msg(self.grasp_point + e, self.frame_id, self.ack))

    def _on_target(self, msg) -> None:
        stamp = I.stamp_ns(msg)
        p = msg.pose.position
        target = np.array([p.x, p.y, p.z], np.float64) - self.grasp_point
        if not np.all(np.isfinite(target)):
            self.get_logger().error("refused a non-finite target")
            return
        if not self.done:
            action = (target - self.obs[:3].astype(np.float64)) / self.config.max_step
            self.obs, reward, term, trunc, info = self.env.step(np.clip(action, -1.0, 1.0))
            for key, value in (("position", self.obs[:3].tolist()), ("sensed_force", float(self.obs[3])),
                               ("force", info["force"]), ("distance", info["distance"]), ("theta_deg", info["theta_deg"]),
                               ("reward", float(reward))):
                self.trace[key].append(value)
            if term or trunc:
                self.done = True
                self.success = bool(info.get("success", False))
        self.ack = stamp
        self._publish()

    def _on_reset(self, request, response):
        response.success, response.message = True, json.dumps(self._reset(self.resets))
        self.resets += 1
        return response

    def _on_report(self, request, response):
        data = {"episode": self.episode, "k": self.k, "phi_deg": self.phi_deg, "done": self.done, "success": self.success,
                "steps": len(self.trace["reward"]), **self.trace}
        response.success, response.message = True, json.dumps(data)
        return response


def spin(ros_args: list[str] | None = None) -> int:
    """Run the sim until interrupted; its settings are parameters (flags arrive as ``-p``)."""
    init(ros_args)
    try:
        node = SimNode(**P.SIM_DEFAULTS)
    except Exception:
        rclpy.shutdown()
        raise
    return spin_until_interrupted(node, close=node.env.close)
