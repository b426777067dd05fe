"""Top view of a Fig. 12 frame, in rest space: the fracture surfels near the slab's top
(black) and near its bottom (blue), over the painted zig-zag and cut (pink).

    python docs/paper/painted_top.py RUN/frames/surfels_0040.ply docs/paper/fig12_painted_top.png
"""

from __future__ import annotations

import sys

from PIL import Image, ImageDraw

from phyxel.io.ply import read_surfels

SIZE = 800
HALF = 0.22  # [m], the slab's half width (0.2) and a margin
ZIGZAG = [(-0.2, -0.06), (-0.1, 0.02), (0.0, -0.06), (0.1, 0.02), (0.2, -0.06)]
CUT_X = 0.08


def _pixel(x: float, z: float) -> tuple[float, float]:
    scale = SIZE / (2 * HALF)
    return (x + HALF) * scale, (z + HALF) * scale


def main(ply: str, out: str) -> None:
    surfels = read_surfels(ply)
    rest, fracture = surfels["rest_position"], surfels["kind"] == 1
    image = Image.new("RGB", (SIZE, SIZE), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    draw.rectangle([_pixel(-0.2, -0.2), _pixel(0.2, 0.2)], outline=(0, 0, 0))
    draw.line([_pixel(*p) for p in ZIGZAG], fill=(255, 150, 150), width=9)
    draw.line([_pixel(CUT_X, -0.2), _pixel(CUT_X, 0.2)], fill=(255, 150, 150), width=9)
    for rows, colour in ((fracture & (rest[:, 1] < 0.015), (150, 150, 255)),
                         (fracture & (rest[:, 1] > 0.045), (0, 0, 0))):
        for x, z in rest[rows][:, [0, 2]]:  # 2 px wide, so a cut reads over the paths
            u, v = _pixel(x, z)
            draw.rectangle([u - 1, v - 1, u, v], fill=colour)
    image.save(out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
