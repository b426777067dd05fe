"""Key frames and a small video of rendered runs, for docs/paper/.

    python docs/paper/make_media.py runs/fig11_twisted_bar [more run dirs] [--frames 0,20,40,59]

For each run directory (already rendered: ``render/NNNN.png``) writes
``docs/paper/<run name>.png`` (four key frames side by side, half size) and
``docs/paper/<run name>.mp4`` (every frame at half size, H.264).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from phyxel.render.video import read_png, write_png, write_video

HERE = Path(__file__).resolve().parent


def _half(image: np.ndarray) -> np.ndarray:
    h, w = (image.shape[0] // 4) * 2, (image.shape[1] // 4) * 2  # even sizes for H.264
    rgb = image[: 2 * h, : 2 * w, :3].astype(np.float32)
    return (0.25 * (rgb[0::2, 0::2] + rgb[1::2, 0::2] + rgb[0::2, 1::2] + rgb[1::2, 1::2])
            ).round().astype(np.uint8)


def media(run: Path, keys: list[int] | None, fps: float) -> None:
    frames = sorted((run / "render").glob("[0-9][0-9][0-9][0-9].png"))
    if not frames:
        raise SystemExit(f"{run}: no render/NNNN.png (render the run first)")
    keys = keys or [round(q * (len(frames) - 1)) for q in (0.0, 0.33, 0.66, 1.0)]
    row = np.concatenate([_half(read_png(frames[k])) for k in keys if k < len(frames)], axis=1)
    write_png(HERE / f"{run.name}.png", _half(row) if row.shape[1] > 2400 else row)
    with tempfile.TemporaryDirectory() as scratch:
        small = []
        for frame in frames:
            small.append(Path(scratch) / frame.name)
            write_png(small[-1], _half(read_png(frame)))
        write_video(small, HERE / f"{run.name}.mp4", fps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--frames", help="comma-separated key frames")
    parser.add_argument("--fps", type=float, default=30.0)
    args = parser.parse_args()
    keys = [int(k) for k in args.frames.split(",")] if args.frames else None
    for run in args.runs:
        media(run, keys, args.fps)


if __name__ == "__main__":
    main()
