"""Progress of long commands, in a terminal and in a log file.

One reporter for every long command (``train`` on either backend, ``reproduce``, ``tune``,
``render``, ``disassemble``): on a terminal a rich progress bar; otherwise (a log file, CI)
one status line every ``FLEXDIS_PROGRESS_EVERY`` seconds (default 30) with the count, the
rate, the latest status (e.g. the training success rate) and the time left, so an
18-minute run is not 18 minutes of silence. ``--quiet`` (:func:`set_quiet`) silences it,
and worker processes inherit that through the environment.

    with Progress("train ppo OO", total=300_000) as p:
        for step in ...:
            p.update(step, success=0.42)
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO, Any

QUIET_ENV = "FLEXDIS_QUIET"
EVERY_ENV = "FLEXDIS_PROGRESS_EVERY"
DEFAULT_EVERY_S = 30.0


def set_quiet(quiet: bool) -> None:
    """Silence (or not) every reporter of this process and of the processes it starts."""
    if quiet:
        os.environ[QUIET_ENV] = "1"
    else:
        os.environ.pop(QUIET_ENV, None)


def is_quiet() -> bool:
    return os.environ.get(QUIET_ENV, "") not in ("", "0")


def say(line: str, stream: IO[str] | None = None) -> None:
    """One message line on stderr, unless quiet."""
    if not is_quiet():
        print(line, file=stream or sys.stderr, flush=True)


def _every_s() -> float:
    text = os.environ.get(EVERY_ENV)
    if text is None:
        return DEFAULT_EVERY_S
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{EVERY_ENV}: {text!r} is not a number of seconds; allowed: >= 0") from None
    if value < 0:
        raise ValueError(f"{EVERY_ENV}: {value} is out of range; allowed: >= 0")
    return value


def format_duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


def _fmt_status(status: dict[str, Any]) -> str:
    parts = []
    for key, value in status.items():
        if value is None:
            continue
        name = key.replace("_", " ")
        parts.append(f"{name} {value:.2f}" if isinstance(value, float) else f"{name} {value}")
    return ", ".join(parts)


class Progress:
    """Progress of one long task of ``total`` units (``update`` takes the absolute count).

    ``rate_scale`` multiplies the shown rate (the JAX trainer counts steps per seed and
    shows the env steps of all seeds per second). ``tty``: force the bar (True) or the
    status lines (False); default: whether ``stream`` is a terminal.
    """

    def __init__(self, label: str, total: int, *, unit: str = "steps", stream: IO[str] | None = None,
                 tty: bool | None = None, every_s: float | None = None, rate_scale: float = 1.0,
                 start: int = 0, enabled: bool = True):
        self.label, self.total, self.unit = label, int(total), unit
        self.stream = stream or sys.stderr
        self.enabled = enabled and not is_quiet()
        self.tty = (hasattr(self.stream, "isatty") and self.stream.isatty()) if tty is None else tty
        self.every_s = _every_s() if every_s is None else every_s
        self.rate_scale = rate_scale
        self.done = self.start = int(start)
        self.status: dict[str, Any] = {}
        self._t0 = time.perf_counter()
        self._last_line = self._t0
        self._bar = None
        self._closed = False
        self._printed = -1
        if self.enabled and self.tty:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress as RichProgress, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)

            self._bar = RichProgress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                                     console=Console(file=self.stream), transient=False)
            self._task = self._bar.add_task(label, total=self.total, completed=self.done, info="")
            self._bar.start()

    # -- numbers --------------------------------------------------------------------
    def rate(self) -> float:
        """Units per second since this reporter started (times ``rate_scale``)."""
        elapsed = time.perf_counter() - self._t0
        return (self.done - self.start) / elapsed * self.rate_scale if elapsed > 0 else float("nan")

    def eta_s(self) -> float:
        elapsed = time.perf_counter() - self._t0
        if self.done <= self.start or elapsed <= 0:
            return float("nan")
        return (self.total - self.done) * elapsed / (self.done - self.start)

    def line(self) -> str:
        """The one-line status: count, rate, status fields, time left."""
        pct = 100.0 * self.done / self.total if self.total else 100.0
        rate = self.rate()
        parts = [f"{self.label}: {self.done:,}/{self.total:,} {self.unit} ({pct:.0f}%)"]
        if rate == rate:
            parts.append(f"{rate:,.0f} {self.unit}/s" if rate >= 10 else f"{rate:.2f} {self.unit}/s")
        status = _fmt_status(self.status)
        if status:
            parts.append(status)
        parts.append(f"ETA {format_duration(self.eta_s())}" if self.done < self.total
                     else f"took {format_duration(time.perf_counter() - self._t0)}")
        return ", ".join(parts)

    # -- reporting ------------------------------------------------------------------
    def update(self, done: int, **status: Any) -> None:
        self.done = min(int(done), self.total) if self.total else int(done)
        self.status.update(status)
        if not self.enabled:
            return
        if self._bar is not None:
            rate = self.rate()
            info = ", ".join(x for x in (f"{rate:,.0f} {self.unit}/s" if rate == rate and self.done > self.start else "",
                                         _fmt_status(self.status)) if x)
            self._bar.update(self._task, completed=self.done, info=info)
            return
        now = time.perf_counter()
        if now - self._last_line >= self.every_s:
            self._last_line, self._printed = now, self.done
            print(self.line(), file=self.stream, flush=True)

    def advance(self, n: int = 1, **status: Any) -> None:
        self.update(self.done + n, **status)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.stop()
        elif self.done > self.start and self._printed != self.done:
            print(self.line(), file=self.stream, flush=True)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def sb3_callback(label: str, total: int, start: int = 0, curve: Any = None):
    """A Stable-Baselines3 callback driving a :class:`Progress` (the training success
    rate from the run's learning curve, :class:`~flexdisassembly.agents.curve.Curve`)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class ProgressCallback(BaseCallback):
        def _on_training_start(self) -> None:
            self.progress = Progress(label, total, start=start)

        def _on_step(self) -> bool:
            status = {}
            if curve is not None and curve.rows:
                status["training_success"] = float(curve.rows[-1]["success_rate"])
            self.progress.update(self.model.num_timesteps, **status)
            return True

        def _on_training_end(self) -> None:
            self.progress.close()

    return ProgressCallback()
