"""Atomic file writes: a result is either absent or whole, never half-written."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any


def current_umask() -> int:
    """This process's umask (read without changing it where /proc tells it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (not thread-safe, but brief)
    os.umask(mask)
    return mask


def user_mode_temp(path: Path) -> tuple[int, str]:
    """A temporary file beside ``path`` (``mkstemp``) with the mode a plain ``open`` would
    give it under the user's umask (0644 under 022), not mkstemp's private 0600, so
    results stay readable by whoever may read the folder."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise
    return fd, tmp


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder + rename;
    the file gets the user's umask (see :func:`user_mode_temp`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = user_mode_temp(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_markdown_section(path: str | Path, heading: str, section: str) -> Path:
    """Replace the ``heading`` section of a Markdown file (up to the next ``## ``) with
    ``section``, or append it; the other sections are kept. ``section`` starts with ``heading``.
    Experiments use it to (re)write their part of docs/results.md."""
    import re

    path = Path(path)
    text = path.read_text() if path.exists() else "# Results\n"
    pattern = re.compile(rf"^{re.escape(heading)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    return atomic_write_text(path, text.rstrip("\n") + "\n")


def write_marked_block(path: str | Path, begin: str, end: str, block: str, new_file: str | None = None) -> Path:
    """Replace the text from the marker line ``begin`` to ``end`` (both kept, ``block``
    starts with ``begin`` and ends with ``end``) in a Markdown file; the rest is kept.
    A missing file starts as ``new_file`` (None: refused). A file without both markers
    is refused with a ValueError naming the file and the markers."""
    path = Path(path)
    if path.exists():
        text = path.read_text()
    elif new_file is not None:
        text = new_file
    else:
        raise ValueError(f"{path}: does not exist")
    if begin not in text or end not in text:
        raise ValueError(f"{path} has no {begin} ... {end} markers")
    head, rest = text.split(begin, 1)
    return atomic_write_text(path, head + block + rest.split(end, 1)[1])


def jsonable(x: Any) -> Any:
    """``x`` as plain JSON values: numpy values converted, NaN/inf as None (JSON null)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if hasattr(x, "item") and getattr(x, "ndim", 1) == 0:
        x = x.item()
    if hasattr(x, "tolist"):
        return jsonable(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """JSON with numpy values converted and NaN/inf written as null."""
    return atomic_write_text(path, json.dumps(jsonable(data), indent=2, sort_keys=False) + "\n")


def read_json(path: str | Path) -> Any:
    return json.loads(Path(path).read_text())
