"""The controller's status as ``diagnostic_msgs/DiagnosticArray``: one ``DiagnosticStatus``
(level, the state as message, key/values), the form diagnostic aggregators, ``rqt`` and
fleet monitors read. ``to_dict`` is the inverse the demo and the tests use.

Keys: ``state`` (``idle``, ``running``, ``hold``, ``done``, ``stopped``, ``error``),
``lifecycle`` (``unconfigured``, ``inactive``, ``active``), ``steps``, ``force_N`` (the last
sensed force), ``force_limit_N`` (0: shield off), ``shield_margin_N`` (limit - force;
empty when off), ``shield_interventions``, ``reason`` (why it holds), ``policy``,
``refused_wrench``, ``refused_pose`` (non-finite messages refused), ``hold_since``,
``time`` (monotonic s) and, with ``done``, ``timing`` (JSON: the loop's per-step times).
"""

from __future__ import annotations

import json
from typing import Any

from flexdisassembly.ros2.topics import set_stamp

#: DiagnosticStatus levels (diagnostic_msgs/DiagnosticStatus: OK=0, WARN=1, ERROR=2).
LEVEL = {"idle": 0, "running": 0, "done": 0, "stopped": 0, "hold": 1, "error": 2}


def message(node_name: str, hardware_id: str, values: dict[str, Any], stamp_ns: int):
    """A DiagnosticArray of one status named after the node."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    state = str(values["state"])
    status = DiagnosticStatus(level=bytes([LEVEL.get(state, 2)]), name=f"{node_name}: extraction",
                              message=state if not values.get("reason") else f"{state}: {values['reason']}",
                              hardware_id=hardware_id)
    status.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    set_stamp(msg, stamp_ns)
    return msg


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (dict, list)):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def to_dict(msg) -> dict[str, Any]:
    """The first status of ``msg`` as a dict (numbers and JSON parsed back)."""
    out: dict[str, Any] = {"level": int.from_bytes(msg.status[0].level, "little") if isinstance(msg.status[0].level, bytes)
                           else int(msg.status[0].level)}
    for kv in msg.status[0].values:
        out[kv.key] = _value(kv.key, kv.value)
    return out


def _value(key: str, text: str) -> Any:
    if text == "":
        return None
    if key == "timing":
        return json.loads(text)
    if key in ("steps", "shield_interventions", "refused_wrench", "refused_pose"):
        return int(text)
    if key in ("force_N", "force_limit_N", "shield_margin_N", "hold_since", "time"):
        return float(text)
    return text
