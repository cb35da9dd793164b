"""The operator of one cell over ROS 2, as a cell's task sequencer would be: it waits for
the cell's nodes (reporting a node's own error at once if one exits), configures and
activates the controller through its lifecycle services, and runs extractions (reset the
sim, ``start``, wait for ``done`` in the diagnostics, fetch the sim's trace).

Its calls block the calling thread while an executor spins the operator's node in
another, so several cells (one thread each) run side by side.
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

from flexdisassembly.ros2 import topics as I
from flexdisassembly.ros2 import require_rclpy, status

require_rclpy()
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from std_srvs.srv import Trigger


class NodeFailed(RuntimeError):
    """A node process of the cell exited; its own last error line is the message."""


def last_error(log: Path | None) -> str:
    """The last non-empty line of a node's log (its one-line error), or ''."""
    if log is None or not log.exists():
        return ""
    lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1] if lines else ""


class CellClient:
    """The operator's handle on the cell in ``namespace`` ('' for none)."""

    def __init__(self, node: Node, namespace: str, procs: dict[str, subprocess.Popen], logs: dict[str, Path | None]):
        self.node, self.namespace, self.procs, self.logs = node, namespace, procs, logs
        ctl = lambda srv: I.node_service(I.CONTROLLER_NODE, srv, namespace)  # noqa: E731
        sim = lambda srv: I.node_service(I.SIM_NODE, srv, namespace)  # noqa: E731
        self.clients = {"reset": node.create_client(Trigger, sim(I.SIM_RESET_SERVICE)),
                        "report": node.create_client(Trigger, sim(I.SIM_REPORT_SERVICE)),
                        "start": node.create_client(Trigger, ctl(I.START_SERVICE)),
                        "change_state": node.create_client(ChangeState, ctl("change_state")),
                        "get_state": node.create_client(GetState, ctl("get_state"))}
        self.statuses: list[dict[str, Any]] = []
        self.lock = threading.Lock()
        topic = f"{namespace.rstrip('/')}/{I.STATUS_TOPIC}"
        node.create_subscription(DiagnosticArray, topic, self._on_status, I.reliable_qos(50))

    def _on_status(self, msg) -> None:
        with self.lock:
            self.statuses.append(status.to_dict(msg))

    def check_alive(self) -> None:
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                why = last_error(self.logs.get(name)) or f"exit status {proc.returncode}"
                raise NodeFailed(f"the {name} of cell '{self.namespace or '/'}' exited: {why}")

    def wait_ready(self, timeout: float) -> None:
        """Wait until every service is there; a node that exits meanwhile fails at once."""
        deadline = time.monotonic() + timeout
        for client in self.clients.values():
            while not client.service_is_ready():
                self.check_alive()
                if time.monotonic() > deadline:
                    raise TimeoutError(f"ros2 demo: service {client.srv_name} did not appear in {timeout:g} s")
                time.sleep(0.05)

    def call(self, name: str, request=None, timeout: float = 10.0):
        client = self.clients[name]
        fut = client.call_async(request if request is not None else client.srv_type.Request())
        done = threading.Event()
        fut.add_done_callback(lambda _: done.set())
        deadline = time.monotonic() + timeout
        while not done.wait(0.05):
            self.check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError(f"ros2 demo: no answer from {client.srv_name} in {timeout:g} s")
        return fut.result()

    def transition(self, transition_id: int, label: str) -> None:
        """One lifecycle transition of the controller; fails with the node's logged reason."""
        ans = self.call("change_state", ChangeState.Request(transition=Transition(id=transition_id)))
        if not ans.success:
            time.sleep(0.2)  # let the node's log line reach its file
            raise NodeFailed(f"the controller of cell '{self.namespace or '/'}' refused {label}: "
                             f"{last_error(self.logs.get('controller')) or 'see its log'}")

    def bring_up(self, timeout: float) -> None:
        self.wait_ready(timeout)
        self.transition(Transition.TRANSITION_CONFIGURE, "configure")
        self.transition(Transition.TRANSITION_ACTIVATE, "activate")

    def episode(self, horizon: int, rate: float, timeout: float) -> tuple[dict[str, Any], dict[str, Any] | None]:
        """One extraction: the sim's trace and the controller's ``done`` status (None if it never came)."""
        self.call("reset")
        with self.lock:
            self.statuses.clear()
        deadline = time.monotonic() + timeout
        while True:  # the controller starts once it has fresh sensor data
            ans = self.call("start")
            if ans.success or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        if not ans.success:
            raise TimeoutError(f"ros2 demo: the controller did not start: {ans.message}")
        deadline = time.monotonic() + 3 * horizon / rate + 20.0
        done = None
        while done is None and time.monotonic() < deadline:
            with self.lock:  # a `done` after this start's `running` (one publisher: messages keep their order)
                states = [s["state"] for s in self.statuses]
                if "running" in states:
                    first = states.index("running")
                    done = next((s for s in self.statuses[first:] if s["state"] == "done"), None)
            if done is None:
                self.check_alive()
                time.sleep(0.02)
        return json.loads(self.call("report").message), done
