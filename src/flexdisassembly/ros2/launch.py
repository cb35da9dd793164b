"""Starting the node processes as a launch file would, so that none outlives its starter.

Every process started here dies with the process that started it, however that one ends:
``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (:func:`flexdisassembly.experiments.lifeline.die_with_parent`)
runs in the child before it execs, and survives the exec chain ``unshare`` -> ``sh`` ->
``python``. So ``kill -9`` of ``flexdis ros2 demo`` takes the inner demo, the sim and the
controller with it, and SIGTERM unwinds each level's cleanup first (:func:`stop`).

:func:`cell_commands` are the two nodes of one cell (``flexdis ros2 cell``, the demo), with
the shipped parameters file (:data:`PARAMS_FILE`) and the cell's namespace.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from importlib import resources
from pathlib import Path
from typing import IO

from flexdisassembly.experiments.lifeline import die_with_parent

#: The shipped parameters of the sim and the controller (a ROS 2 ``--params-file``).
PARAMS_FILE = Path(str(resources.files("flexdisassembly") / "data" / "ros2" / "cell.yaml"))
BASE = [sys.executable, "-m", "flexdisassembly.cli.main", "ros2"]


def start(cmd: list[str], out: IO | int | None = None, env: dict[str, str] | None = None) -> subprocess.Popen:
    """``cmd`` as a child that is killed when this process dies (Linux: PDEATHSIG)."""
    parent = os.getpid()
    return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT if out is not None else None, env=env,
                            preexec_fn=lambda: die_with_parent(parent))


def stop(procs: list[subprocess.Popen], timeout: float = 5.0) -> None:
    """End node processes as Ctrl-C would (SIGINT: they shut rclpy down and hold the cell);
    kill any still running after ``timeout`` seconds."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def wait(proc: subprocess.Popen, timeout: float = 5.0) -> int:
    """Wait for ``proc``; if this process is told to stop (SIGTERM -> SystemExit, Ctrl-C),
    pass SIGTERM on, give it ``timeout`` s to clean up, then kill it."""
    try:
        return proc.wait()
    except BaseException:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        raise


def cell_commands(namespace: str, sim: list[str], controller: list[str], params_file: str | Path | None = PARAMS_FILE,
                  ros_args: list[str] | None = None) -> dict[str, list[str]]:
    """The sim and controller command lines of one cell in ``namespace`` ('' for none)."""
    extra = ["--ros-args"]
    if namespace:
        extra += ["-r", f"__ns:={namespace}"]
    if params_file:
        extra += ["--params-file", str(params_file)]
    extra += list(ros_args or [])
    return {"sim": BASE + ["sim", *sim, *extra], "controller": BASE + ["controller", *controller, *extra]}
