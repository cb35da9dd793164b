"""A strip of frames from a door run (for docs: a picture one can look at in a page)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def frame_strip(frames: list[np.ndarray], out: str | Path, count: int = 8, columns: int = 4,
                times: list[float] | None = None) -> Path:
    """Tile ``count`` frames, evenly spread over the run, into a grid PNG of ``columns``."""
    from PIL import Image, ImageDraw

    if not frames:
        raise ValueError("frames: nothing was rendered")
    idx = np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)
    h, w = frames[0].shape[:2]
    rows = int(np.ceil(len(idx) / columns))
    sheet = Image.new("RGB", (w * min(columns, len(idx)), h * rows), (255, 255, 255))
    for n, i in enumerate(idx):
        img = Image.fromarray(np.asarray(frames[i], dtype=np.uint8))
        if times is not None:
            ImageDraw.Draw(img).text((8, 8), f"t = {times[i]:.1f} s", fill=(0, 0, 0))
        sheet.paste(img, ((n % columns) * w, (n // columns) * h))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)
    return out
