"""The controller's ROS parameters: one table that declares them (type, range, when a
change takes effect), checks values the descriptor cannot express, and writes the
parameter table of docs/deployment.md and the shipped parameters YAML.

A parameter is either

* ``live``: a change takes effect at the controller's next tick, also mid-extraction
  (the shield limit, the rate, the watchdog); or
* ``idle``: a change is accepted while no extraction runs and applied at once (the policy
  is rebuilt; if it cannot be, the change is refused and the old value kept); during an
  extraction it is refused with that reason.

Out-of-range values are refused by rclpy through each parameter's descriptor
(``FloatingPointRange``/``IntegerRange``) before the node sees them; the old value stays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from flexdisassembly.ros2 import topics as I


@dataclass(frozen=True)
class Spec:
    name: str
    kind: str  # double, integer, string, bool, double_array
    default: Any
    when: str  # live, idle
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    doc: str = ""

    def range_text(self) -> str:
        if self.lo is not None:
            return f"[{self.lo:g}, {self.hi:g}]" + (f" {self.unit}" if self.unit else "")
        return CONSTRAINTS.get(self.name, "")


CONTROLLER: tuple[Spec, ...] = (
    Spec("policy", "string", "", "idle", doc="run folder, pretrained:NAME, controller name, .npz or .onnx"),
    Spec("force_limit", "double", 600.0, "live", 0.0, 10_000.0, "N",
         "force shield limit; 0: off (not allowed during an extraction)"),
    Spec("control_rate", "double", I.CONTROL_RATE_HZ, "live", 0.1, 1000.0, "Hz", "control ticks per second"),
    Spec("watchdog_timeout", "double", I.WATCHDOG_S, "live", 0.01, 10.0, "s", "hold when sensor data is older"),
    Spec("step_size", "double", 0.05, "idle", 0.001, 0.1, "m", "largest move per axis per tick (the env's max_step)"),
    Spec("horizon", "integer", 50, "idle", 1, 10_000, "targets", "targets per extraction"),
    Spec("phi_deg", "double", float("nan"), "idle", unit="deg",
         doc="the element's direction, for the privileged ideal/deg45 only"),
    Spec("grasp_point", "double_array", list(I.GRASP_POINT), "idle", unit="m", doc="grasp point G in frame_id"),
    Spec("frame_id", "string", I.FRAME_ID, "idle", doc="frame of poses and targets"),
    Spec("wait_for_ack", "bool", True, "idle", doc="one target per acknowledged move (the sim); false on a real cell"),
)
BY_NAME = {s.name: s for s in CONTROLLER}
CONSTRAINTS = {"phi_deg": "NaN (not given) or [-90, 90] deg", "grasp_point": "3 finite numbers, m",
               "frame_id": "not empty", "policy": "loadable (load_policy)"}


def check(name: str, value: Any) -> str | None:
    """The reason ``value`` is refused for ``name`` beyond the descriptor's range, or None."""
    if name == "phi_deg" and not (math.isnan(value) or -90.0 <= value <= 90.0):
        return f"phi_deg: {value!r} is out of range; allowed: {CONSTRAINTS['phi_deg']}"
    if name == "grasp_point" and (len(value) != 3 or not all(math.isfinite(v) for v in value)):
        return f"grasp_point: {list(value)!r} is refused; allowed: {CONSTRAINTS['grasp_point']}"
    if name in ("frame_id", "policy") and not str(value).strip():
        return f"{name}: must not be empty"
    return None


def markdown_table() -> str:
    """The parameter table of docs/deployment.md."""
    lines = ["| parameter | type | default | range | change |", "|---|---|---|---|---|"]
    for s in CONTROLLER:
        change = "live (next tick)" if s.when == "live" else "between extractions (refused during one)"
        default = "required" if s.name == "policy" else f"`{yaml_value(s.default)}`"
        lines.append(f"| `{s.name}` | {s.kind} | {default} | {s.range_text()} | {change} |")
    return "\n".join(lines)


def yaml_value(value: Any) -> str:
    """``value`` as a ROS parameter YAML scalar (floats stay floats: ``600.0``, NaN ``.nan``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return ".nan" if math.isnan(value) else repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_value(float(v)) for v in value) + "]"
    if isinstance(value, int):
        return str(value)
    return "'" + str(value).replace("'", "''") + "'"


def ros_overrides(values: dict[str, Any]) -> list[str]:
    """``-p name:=value`` for each value given (None: not given), to append to ``--ros-args``:
    the command's flags then win over a ``--params-file``, as a later ``-p`` does."""
    out = []
    for name, value in values.items():
        if value is not None:
            out += ["-p", f"{name}:={yaml_value(value)}"]
    return out


#: The sim's settings (read-only parameters of ``flexdis ros2 sim``) and their defaults.
SIM_DEFAULTS = {"scenario": "S", "robot": False, "seed": 1_000_000, "sensor_rate": I.SENSOR_RATE_HZ}


def yaml_text() -> str:
    """The shipped parameters file (``flexdisassembly/data/ros2/cell.yaml``), from the tables above."""
    lines = ["# Parameters of a flexdisassembly ROS 2 cell (a --params-file for `flexdis ros2 cell|sim|controller`).",
             "# Written by flexdisassembly.ros2.params.yaml_text(); ranges and live/between-extractions in",
             "# docs/deployment.md. Command-line flags win over this file. The controller's policy has no",
             "# default: give it with --policy (or add `policy: ...` below).",
             "/**/" + I.CONTROLLER_NODE + ":", "  ros__parameters:"]
    for s in CONTROLLER:
        if s.name != "policy":
            lines.append(f"    {s.name}: {yaml_value(s.default)}  # {s.range_text() or s.kind}, {s.when}")
    lines += ["/**/" + I.SIM_NODE + ":", "  ros__parameters:"]
    lines += [f"    {k}: {yaml_value(v)}" for k, v in SIM_DEFAULTS.items()]
    return "\n".join(lines) + "\n"
