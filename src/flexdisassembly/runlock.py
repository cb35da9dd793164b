"""One writer per folder: a run folder (``train``) or an output folder (``reproduce``).

The lock is ``filelock.FileLock`` (an OS lock: ``flock`` on Linux), so it dies with its
holder: a process killed with ``kill -9`` leaves no stale lock, the next writer simply
takes it. Who holds it is written beside it (``.flexdis.lock.owner``, pid, host and
command) only to say so when a second writer is refused.
"""

from __future__ import annotations

import json
import os
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LOCK_FILE = ".flexdis.lock"
OWNER_FILE = ".flexdis.lock.owner"


class FolderBusyError(RuntimeError):
    """Another process writes this folder."""


def _holder(folder: Path) -> str:
    try:
        o = json.loads((folder / OWNER_FILE).read_text())
        return f"pid {o['pid']} on {o['host']} ({o['command']})"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


@contextmanager
def folder_lock(folder: str | Path, what: str = "run folder") -> Iterator[Path]:
    """Hold ``folder``'s lock for the ``with`` block; refuse at once if it is held."""
    import filelock

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{what}: {str(folder)!r} is a file, not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    lock = filelock.FileLock(str(folder / LOCK_FILE), timeout=0, thread_local=False)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise FolderBusyError(f"{what}: {str(folder)!r} is being written by {_holder(folder)}; "
                              "wait for it to finish or use another --out") from None
    try:
        owner = {"pid": os.getpid(), "host": socket.gethostname(), "command": " ".join(sys.argv[:3])[:200]}
        (folder / OWNER_FILE).write_text(json.dumps(owner))
        yield folder
    finally:
        try:
            (folder / OWNER_FILE).unlink()
        except OSError:
            pass
        lock.release()
