"""The learning curve of a run (``curve.csv``), shared by both agent backends.

Each row summarises the *training* episodes that finished in one logging interval:
``step`` (env steps so far, all parallel envs), ``episodes``, ``mean_reward`` (mean
per-step normalised reward of those episodes, the paper's yardstick) and
``success_rate``. :func:`write_rows` is the one writer of the file (both backends);
numbers are written with 6 significant digits, a row without a finished episode is
left out.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable
from pathlib import Path

from flexdisassembly.agents.run_folder import CURVE_COLUMNS, CURVE_FILE
from flexdisassembly.io import atomic_write_text


class Curve:
    """Accumulates finished episodes and closes a row every ``log_every`` steps."""

    def __init__(self, log_every: int = 5_000, rows: list[dict[str, float]] | None = None):
        if log_every < 1:
            raise ValueError(f"log_every: must be >= 1, got {log_every}")
        self.log_every = log_every
        self.rows: list[dict[str, float]] = list(rows or [])
        self._rewards: list[float] = []
        self._successes: list[float] = []
        self._next = (int(self.rows[-1]["step"]) if self.rows else 0) + log_every

    def add_episode(self, mean_step_reward: float, success: bool) -> None:
        self._rewards.append(float(mean_step_reward))
        self._successes.append(float(success))

    def tick(self, step: int, force: bool = False) -> bool:
        """Close a row if ``step`` passed the next logging point; True if one was added."""
        if step < self._next and not force:
            return False
        if not self._rewards:
            self._next = step + self.log_every
            return False
        n = len(self._rewards)
        self.rows.append(
            {
                "step": int(step),
                "episodes": n,
                "mean_reward": sum(self._rewards) / n,
                "success_rate": sum(self._successes) / n,
            }
        )
        self._rewards.clear()
        self._successes.clear()
        self._next = step + self.log_every
        return True

    def until(self, step: int) -> "Curve":
        """The rows up to ``step`` (what a checkpoint at ``step`` had seen)."""
        return Curve(self.log_every, [r for r in self.rows if r["step"] <= step])

    def save(self, run_dir: str | Path) -> Path:
        return write_rows(Path(run_dir) / CURVE_FILE, [tuple(r[c] for c in CURVE_COLUMNS) for r in self.rows])

    @staticmethod
    def load_rows(run_dir: str | Path) -> list[dict[str, float]]:
        path = Path(run_dir) / CURVE_FILE
        if not path.is_file():
            return []
        with path.open() as fh:
            return [{k: float(v) if v != "" else math.nan for k, v in row.items()} for row in csv.DictReader(fh)]


def write_rows(path: str | Path, rows: Iterable[tuple[float, float, float, float]]) -> Path:
    """Write ``curve.csv`` at ``path``: one ``(step, episodes, mean_reward, success_rate)``
    row per logging interval that saw a finished episode (NaN written as an empty cell)."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(CURVE_COLUMNS)
    for step, episodes, mean_reward, success in rows:
        if not episodes:  # an interval without a finished episode adds no row
            continue
        w.writerow([int(step), int(episodes), _num(mean_reward), _num(success)])
    return atomic_write_text(path, out.getvalue())


def _num(x: float) -> str:
    return "" if not math.isfinite(x) else f"{x:.6g}"
