"""``report.md``: every table and figure of a ``reproduce all`` run on one page."""

from __future__ import annotations

import datetime as dt
import platform
import sys
from pathlib import Path

from flexdisassembly import __version__
from flexdisassembly.io import atomic_write_text


def write_report(out: Path, command: str, description: str, sections: dict[str, str], failures: list) -> Path:
    order = ("table2", "forces", "fig2", "curves")
    parts = [
        "# flexdisassembly: reproduction of Tapia Sal Paz et al. (2025)\n",
        f"- command: `{command}`",
        f"- protocol: {description}",
        f"- flexdisassembly {__version__}, Python {sys.version.split()[0]}, {platform.machine()}, "
        f"written {dt.datetime.now().isoformat(timespec='seconds')}",
    ]
    if failures:
        parts.append(f"- **{len(failures)} job(s) failed** (rerun the command to retry): " + "; ".join(map(str, failures)))
    parts.append("")
    parts += [sections[k] for k in order if k in sections]
    return atomic_write_text(out / "report.md", "\n".join(parts) + "\n")
