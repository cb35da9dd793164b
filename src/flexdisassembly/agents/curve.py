"""The learning curve of a run (``curve.csv``), shared by both agent backends.

Each row summarises the *training* episodes that finished in one logging interval:
``step`` (env steps so far, all parallel envs), ``episodes``, ``mean_reward`` (mean
per-step normalised reward of those episodes, the paper's yardstick) and
``success_rate``.
"""

from __future__ import annotations

import csv
import io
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
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(CURVE_COLUMNS))
        writer.writeheader()
        for row in self.rows:
            writer.writerow(row)
        return atomic_write_text(Path(run_dir) / CURVE_FILE, buf.getvalue())

    @staticmethod
    def load_rows(run_dir: str | Path) -> list[dict[str, float]]:
        path = Path(run_dir) / CURVE_FILE
        if not path.is_file():
            return []
        with path.open() as fh:
            return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]
