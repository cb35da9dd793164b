"""``render_mode="rgb_array"`` of the analytic env: a top view of the episode so far."""

from __future__ import annotations

import numpy as np

from flexdisassembly.figures.style import setup_matplotlib
from flexdisassembly.task import TaskConfig


def render_top_view(trace: np.ndarray, p: tuple[float, float, float], config: TaskConfig,
                    size: tuple[int, int] = (320, 320)) -> np.ndarray:
    """RGB image ``(height, width, 3)`` uint8 for ``size = (width, height)``: G, the
    preferred direction, the success arc and the end-effector path (x right, y up,
    metres scaled to the workspace)."""
    plt = setup_matplotlib()
    fig, ax = plt.subplots(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    r = config.workspace_radius
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_aspect("equal")
    ax.plot([0, config.extraction_distance * p[0]], [0, config.extraction_distance * p[1]], "g--", lw=1)
    ax.add_patch(plt.Circle((0, 0), config.extraction_distance, fill=False, ls=":", color="0.5"))
    ax.plot(trace[:, 0], trace[:, 1], "b-", lw=1.5)
    ax.plot(trace[-1, 0], trace[-1, 1], "ro", ms=5)
    ax.plot([0], [0], "ks", ms=4)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout(pad=0.1)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image
