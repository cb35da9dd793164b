"""Worker processes that do not outlive the command that started them.

A pool worker whose parent is killed (``kill -9 flexdis reproduce``) would be
re-parented to PID 1 and go on training with nobody to collect its result, then hang.
Two measures:

* :func:`die_with_parent` (the pool's initializer): on Linux, ``prctl(PR_SET_PDEATHSIG,
  SIGKILL)`` through ctypes, so the kernel kills the worker when its parent dies,
  however it dies; if the parent is already gone when the worker starts, it exits. On
  other systems a daemon thread polls the parent's pid once a second instead.
  (PDEATHSIG fires when the *thread* that started the worker ends: the pools here are
  started from the command's main thread.)
* :func:`exit_on_sigterm`: SIGTERM raises ``SystemExit`` in the main thread, so the
  ``with executor`` blocks unwind and :func:`terminate_workers` stops the pool before
  the command exits (SIGINT already raises ``KeyboardInterrupt``).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Any

PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Pool initializer: make this process die when ``parent_pid`` does."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            _watch(parent_pid)
    else:
        _watch(parent_pid)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _watch(parent_pid: int) -> None:
    def loop() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=loop, daemon=True, name="parent-watchdog").start()


def terminate_workers(pool: Any, timeout: float = 5.0) -> None:
    """Stop a ``ProcessPoolExecutor``'s workers now (SIGTERM, then SIGKILL), and the pool."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + timeout
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


def _raise_exit(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def exit_on_sigterm() -> None:
    """SIGTERM unwinds the main thread like Ctrl-C does (cleanup handlers run)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_exit)
