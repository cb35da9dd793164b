"""Writing a target's numbers: CSV files and Markdown tables, one number format."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.io import atomic_write_text


def pm(agg: dict[str, Any], key: str, digits: int = 2) -> str:
    """``mean ± std`` of an aggregated metric, ``-`` when absent or not finite."""
    v = agg.get(key)
    if not isinstance(v, dict) or not np.isfinite(v["mean"]):
        return "-"
    return f"{v['mean']:.{digits}f} ± {v['std']:.{digits}f}"


def fmt(x: Any, digits: int = 2) -> str:
    """A number, ``-`` for None or a non-finite float."""
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}f}"


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    """A Markdown table. The delimiter row counts the header's cells as Markdown splits them,
    so a title holding a ``|`` (the sim gap's ``controller | element``) still renders."""
    top = "| " + " | ".join(header) + " |"
    lines = [top, "|" + "---|" * (top.count("|") - 1)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """``rows`` (dicts with the same keys) as CSV, atomically; nothing for no rows."""
    if not rows:
        return
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())
