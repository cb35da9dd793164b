"""Progress of long commands, in a terminal and in a log file.

One reporter for every long command (``train`` on either backend, ``reproduce``, ``tune``,
``render``, ``disassemble``): on a terminal a rich progress bar; otherwise (a log file, CI)
one status line every ``FLEXDIS_PROGRESS_EVERY`` seconds (default 30) with the count, the
rate, the latest status (e.g. the training success rate) and the time left, so an
18-minute run is not 18 minutes of silence. ``--quiet`` (:func:`set_quiet`) silences it,
and worker processes inherit that through the environment.

One command, one status line per interval, whatever its number of workers: the command
(``flexdis``) calls :func:`share_interval` first, and every reporter of it and of the
processes it starts claims the interval's one line (a file created exclusively in a
folder they share) before printing. Reporters inside jobs (:func:`nested`, set by the
executors' job progress) draw no bar of their own on a terminal, where the jobs' bar is,
and print no final line in a log.

    with Progress("train ppo OO", total=300_000) as p:
        for step in ...:
            p.update(step, success=0.42)
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
import time
from contextlib import contextmanager
from typing import IO, Any, Iterator

QUIET_ENV = "FLEXDIS_QUIET"
EVERY_ENV = "FLEXDIS_PROGRESS_EVERY"
#: The folder of interval claims a command shares with its worker processes.
SLOTS_ENV = "FLEXDIS_PROGRESS_SLOTS"
#: Set while jobs run: reporters inside them are nested in the jobs' progress.
NESTED_ENV = "FLEXDIS_PROGRESS_NESTED"
DEFAULT_EVERY_S = 30.0
#: The terminal bar's label is cut to this many characters, so the bar fits 80 columns.
BAR_LABEL_CHARS = 18


def set_quiet(quiet: bool) -> None:
    """Silence (or not) every reporter of this process and of the processes it starts."""
    if quiet:
        os.environ[QUIET_ENV] = "1"
    else:
        os.environ.pop(QUIET_ENV, None)


def is_quiet() -> bool:
    return os.environ.get(QUIET_ENV, "") not in ("", "0")


def say(line: str, stream: IO[str] | None = None) -> None:
    """One message line on stderr, unless quiet; inside a job, only in a free interval."""
    if not is_quiet() and (not is_nested() or claim_interval(_every_s())):
        print(line, file=stream or sys.stderr, flush=True)


def share_interval() -> None:
    """Make this process a command whose processes share one status line per interval."""
    if os.environ.get(SLOTS_ENV):
        return
    folder = tempfile.mkdtemp(prefix="flexdis-progress-")
    os.environ[SLOTS_ENV] = folder
    atexit.register(shutil.rmtree, folder, True)


def claim_interval(every_s: float) -> bool:
    """Whether the caller may print this interval's status line (first claim wins).

    Without a shared folder (library use, a Ray worker on another machine) every
    reporter keeps its own interval, as if alone.
    """
    folder = os.environ.get(SLOTS_ENV)
    if not folder or every_s <= 0:
        return True
    try:
        fd = os.open(os.path.join(folder, str(int(time.time() // every_s))), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return False
    except OSError:
        return True
    os.close(fd)
    return True


def is_nested() -> bool:
    return os.environ.get(NESTED_ENV, "") not in ("", "0")


@contextmanager
def nested() -> Iterator[None]:
    """Reporters made inside (here and in processes started here) are nested in a job."""
    before = os.environ.get(NESTED_ENV)
    os.environ[NESTED_ENV] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(NESTED_ENV, None)
        else:
            os.environ[NESTED_ENV] = before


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


def _fmt_status(status: dict[str, Any], short: bool = False) -> str:
    """``training success 0.42``; ``short`` (the bar): ``success 0.42``."""
    parts = []
    for key, value in status.items():
        if value is None:
            continue
        name = key.split("_")[-1] if short else key.replace("_", " ")
        parts.append(f"{name} {value:.2f}" if isinstance(value, float) else f"{name} {value}")
    return ", ".join(parts)


def _compact(n: float) -> str:
    """``22000`` -> ``22k``, ``1_500_000`` -> ``1.5M``: counts that fit a bar's column."""
    for size, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(n) >= size:
            return f"{n / size:.1f}".rstrip("0").rstrip(".") + suffix
    return f"{n:.0f}" if n >= 10 else f"{n:.2g}"


def _fmt_rate(rate: float, label: str, compact: bool = False) -> str:
    if rate != rate:
        return ""
    if rate >= 10:
        return f"{_compact(rate) if compact else f'{rate:,.0f}'} {label}"
    if rate >= 0.1:
        return f"{rate:.2f} {label}"
    return f"{1.0 / rate:,.0f} s each" if rate > 0 else ""


class Progress:
    """Progress of one long task of ``total`` units (``update`` takes the absolute count).

    ``rate_scale`` multiplies the shown rate and ``rate_label`` names it in a log line,
    ``bar_rate_label`` on the bar (the JAX trainer counts steps per seed and shows the env
    steps of all seeds per second, labelled aggregate).
    ``tty``: force the bar (True) or the status lines (False); default: whether
    ``stream`` is a terminal.
    """

    def __init__(self, label: str, total: int, *, unit: str = "steps", stream: IO[str] | None = None,
                 tty: bool | None = None, every_s: float | None = None, rate_scale: float = 1.0,
                 rate_label: str | None = None, bar_rate_label: str | None = None, start: int = 0,
                 enabled: bool = True):
        self.label, self.total, self.unit = label, int(total), unit
        self.stream = stream or sys.stderr
        self.nested = is_nested()
        self.tty = (hasattr(self.stream, "isatty") and self.stream.isatty()) if tty is None else tty
        # inside a job on a terminal the jobs' bar is drawn: a second bar would tear it
        self.enabled = enabled and not is_quiet() and not (self.nested and self.tty)
        self.every_s = _every_s() if every_s is None else every_s
        self.rate_scale = rate_scale
        self.rate_label = rate_label or f"{unit}/s"
        self.bar_rate_label = bar_rate_label or f"{unit.split()[0]}/s"
        self.done = self.start = int(start)
        self.status: dict[str, Any] = {}
        self._t0 = time.perf_counter()
        self._last_line = self._t0
        self._bar = None
        self._closed = False
        self._printed = -1
        if self.enabled and self.tty:
            self._bar = self._make_bar()

    def _make_bar(self) -> Any:
        """A rich bar whose columns fit 80 terminal columns (label and info cut with ...)."""
        from rich.console import Console
        from rich.progress import BarColumn, Progress as RichProgress, TextColumn, TimeRemainingColumn
        from rich.table import Column

        def cut(width: int) -> Column:
            return Column(max_width=width, no_wrap=True, overflow="ellipsis")

        bar = RichProgress(TextColumn("{task.description}", table_column=cut(BAR_LABEL_CHARS)), BarColumn(bar_width=10),
                           TextColumn("{task.fields[count]}", table_column=cut(11)),
                           TextColumn("{task.fields[info]}", table_column=cut(28)), TimeRemainingColumn(),
                           console=Console(file=self.stream), transient=False)
        self._task = bar.add_task(self.label, total=self.total, completed=self.done, info="", count=self._count())
        bar.start()
        return bar

    def _count(self) -> str:
        return f"{_compact(self.done)}/{_compact(self.total)}"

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

    def restart_clock(self) -> None:
        """Count rate and time left from now (after a compile phase, say)."""
        self._t0 = self._last_line = time.perf_counter()
        self.start = self.done

    def line(self) -> str:
        """The one-line status: count, rate, status fields, time left."""
        pct = 100.0 * self.done / self.total if self.total else 100.0
        parts = [f"{self.label}: {self.done:,}/{self.total:,} {self.unit} ({pct:.0f}%)"]
        rate = _fmt_rate(self.rate(), self.rate_label)
        if rate:
            parts.append(rate)
        status = _fmt_status(self.status)
        if status:
            parts.append(status)
        parts.append(f"ETA {format_duration(self.eta_s())}" if self.done < self.total
                     else f"took {format_duration(time.perf_counter() - self._t0)}")
        return ", ".join(parts)

    # -- reporting ------------------------------------------------------------------
    def note(self, message: str | None) -> None:
        """A phase with no count to show (compiling): the bar's info on a terminal, one
        line in a log (inside a job, only in a free interval); ``None`` clears it."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(self._task, info=message or "")
        elif message and (not self.nested or claim_interval(self.every_s)):
            print(f"{self.label}: {message}", file=self.stream, flush=True)

    def update(self, done: int, **status: Any) -> None:
        self.done = min(int(done), self.total) if self.total else int(done)
        self.status.update(status)
        if not self.enabled:
            return
        if self._bar is not None:
            info = ", ".join(x for x in (_fmt_rate(self.rate(), self.bar_rate_label, compact=True)
                                         if self.done > self.start else "", _fmt_status(self.status, short=True)) if x)
            self._bar.update(self._task, completed=self.done, info=info, count=self._count())
            return
        now = time.perf_counter()
        if now - self._last_line >= self.every_s and claim_interval(self.every_s):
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
        elif self.done > self.start and self._printed != self.done and not self.nested:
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
