"""Door configs on disk: the shipped ones (package data) and YAML files by path."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from flexdisassembly.planning.door_config import DoorConfig, DoorConfigError
from flexdisassembly.validation import load_yaml

def door_config_dir() -> Path:
    """The shipped door configs: package data (``flexdisassembly/data/doors``)."""
    return Path(str(resources.files("flexdisassembly") / "data" / "doors"))


DEFAULT_DOOR = "refrigerator"


def load_door(source: str | Path | Mapping[str, Any] | DoorConfig | None = None) -> DoorConfig:
    """A door config from a YAML path, a shipped name (``refrigerator``, ``small``), a
    mapping, or None (the shipped refrigerator door)."""
    if isinstance(source, DoorConfig):
        return source
    if isinstance(source, Mapping):
        return DoorConfig.from_dict(source)
    source = DEFAULT_DOOR if source is None else str(source)
    path = Path(source)
    if not path.is_file():
        shipped = door_config_dir() / f"{source}.yaml"
        if not shipped.is_file():
            names = sorted(p.stem for p in door_config_dir().glob("*.yaml"))
            raise FileNotFoundError(f"--door: {source!r} is neither a file nor a shipped door ({', '.join(names)})")
        path = shipped
    data = load_yaml(path, "door config") or {}
    try:
        return DoorConfig.from_dict(data)
    except DoorConfigError as exc:
        raise DoorConfigError(f"{path}: {exc}") from None
