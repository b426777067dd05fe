"""Images and video: 8-bit sRGB frames to PNG files and an H.264 ``animation.mp4``
(imageio with the ffmpeg binary of imageio-ffmpeg; nothing to install by hand)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["write_png", "read_png", "write_video"]


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image."""
    import imageio.v3 as iio

    iio.imwrite(Path(path), image, extension=".png")


def read_png(path: str | Path) -> np.ndarray:
    """Read a PNG as an (H, W, 3) uint8 array."""
    import imageio.v3 as iio

    return np.asarray(iio.imread(Path(path)))[:, :, :3]


def _even(image: np.ndarray) -> np.ndarray:
    """Pad to even width and height (yuv420p needs them) by repeating the last row/column."""
    pad_y, pad_x = image.shape[0] % 2, image.shape[1] % 2
    if pad_y or pad_x:
        image = np.pad(image, ((0, pad_y), (0, pad_x), (0, 0)), mode="edge")
    return image


def write_video(frames: list[Path], path: str | Path, fps: float) -> Path:
    """Assemble PNG ``frames`` into an H.264 MP4 (yuv420p, plays everywhere) at ``fps``."""
    import imageio.v2 as iio2

    path = Path(path)
    writer = iio2.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                             quality=8, pixelformat="yuv420p", macro_block_size=1,
                             ffmpeg_log_level="error")
    try:
        for frame in frames:
            writer.append_data(_even(read_png(frame)))
    finally:
        writer.close()
    return path
