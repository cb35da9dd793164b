"""Write rendered frames to a video file (filming an episode: :mod:`flexdisassembly.envs.film`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_video(out: str | Path, frames: list[np.ndarray], fps: float) -> Path:
    """Write RGB frames to ``.gif`` (Pillow) or ``.mp4`` (imageio + imageio-ffmpeg)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
        images[0].save(out, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)
    elif suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise ImportError("--out .mp4 needs imageio and imageio-ffmpeg: pip install -e '.[mujoco]'") from exc
        with imageio.get_writer(out, fps=fps, codec="libx264", quality=7, macro_block_size=8) as writer:
            for f in frames:
                writer.append_data(np.asarray(f, dtype=np.uint8))
    else:
        raise ValueError(f"out: {str(out)!r} has suffix {out.suffix!r}; allowed: .mp4, .gif")
    return out
