"""One look for every figure, and atomic saving.

matplotlib is imported inside the functions, on first use: it is the slowest import of
a plotting command and most commands never plot (the env's ``render`` included).
"""

from __future__ import annotations

import os
from pathlib import Path

from flexdisassembly.io import user_mode_temp

#: One colour per agent, the same in every figure.
ALGO_COLORS = {"sac": "tab:blue", "ddpg": "tab:orange", "ppo": "tab:green", "force_feedback": "tab:purple"}


def setup_matplotlib():
    """Headless matplotlib with a paper-ready style; returns ``pyplot``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "figure.dpi": 110,
            "savefig.dpi": 150,
            "font.size": 9,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "axes.spines.top": False,
            "axes.spines.right": False,
            "legend.frameon": False,
        }
    )
    return plt


#: Fewer seeds than this and a spread over seeds means little: show the seeds' range.
MIN_SEEDS_FOR_SPREAD = 3


def seed_band(values, axis: int = 0):
    """``(low, high, what)``: the band over seeds that a figure draws and its caption text,
    ``mean ± 1 std over N seeds``, or with fewer than :data:`MIN_SEEDS_FOR_SPREAD` seeds their
    range (``range of the 2 seeds``), so a figure never draws a spread it cannot support."""
    import numpy as np

    v = np.asarray(values, dtype=float)
    n = v.shape[axis]
    if n < MIN_SEEDS_FOR_SPREAD:
        return v.min(axis), v.max(axis), f"range of the {n} seed{'s' if n != 1 else ''} (too few for a standard deviation)"
    m, s = v.mean(axis), v.std(axis)
    return m - s, m + s, f"mean ± 1 std over {n} seeds"


def caption(fig, text: str) -> None:
    """Say under the figure what its bands or error bars are (kept beside the PNG's
    panels by :func:`save_figure`), so the figure explains itself outside report.md."""
    fig._flexdis_caption = text


def save_figure(fig, path: str | Path) -> Path:
    """Save ``fig`` as PNG via a temporary file and rename (never a half-written file)."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = getattr(fig, "_flexdis_caption", None)
    if text:
        lines = text.count("\n") + 1
        bottom = min(0.3, 0.11 * lines / fig.get_figheight())
        fig.tight_layout(rect=(0, bottom, 1, 1))
        fig.text(0.01, 0.01, text, ha="left", va="bottom", fontsize=7, color="0.25")
    else:
        # A figure-level legend under the grid asks for its strip (``_flexdis_bottom``, a fraction).
        fig.tight_layout(rect=(0, getattr(fig, "_flexdis_bottom", 0.0), 1, 1))
    fd, tmp = user_mode_temp(path)  # the user's umask, not mkstemp's 0600
    os.close(fd)
    try:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        plt.close(fig)
    return path
