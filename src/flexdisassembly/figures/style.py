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


def save_figure(fig, path: str | Path) -> Path:
    """Save ``fig`` as PNG via a temporary file and rename (never a half-written file)."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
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
