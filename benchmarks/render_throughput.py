"""Splat renderer throughput at 1280 × 720 (median of repeats), for BENCHMARKS.md.

    python benchmarks/render_throughput.py

A sphere of k surfels (a Fibonacci lattice, radii covering it) filling about half the image
height; "splatting" is setup + tile binning + both visibility passes (what the surfel count
drives) into buffers kept from the previous frame, as when rendering an animation ("new
buffers": allocated for the call), "frame" the whole picture: splatting, a 2048² shadow map,
bump noise, deferred shading of 1280 × 720 pixels, once without supersampling and once with
2 × 2.

    python benchmarks/render_throughput.py --counts 20000,100000 --repeats 9
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from phyxel.render import Ground, Look, SplatFrame, View, render_splats, splat_buffers
from phyxel.render.run import default_lights
from phyxel.render.splat import SplatBuffers

WIDTH, HEIGHT = 1280, 720


def sphere_cloud(count: int, radius: float = 0.5) -> SplatFrame:
    """``count`` surfels on a sphere: a Fibonacci lattice, disc radius 1.6 × the mean
    spacing so the discs cover it."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    rho = np.sqrt(1.0 - z * z)
    normal = np.stack([rho * np.cos(phi), z, rho * np.sin(phi)], axis=1)
    spacing = math.sqrt(4.0 * math.pi * radius**2 / count)
    return SplatFrame.undeformed(radius * normal + [0.0, radius, 0.0], normal, 0.9 * spacing)


def median_seconds(call, *args, repeats: int) -> float:
    call(*args)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(counts=(20_000, 50_000, 100_000, 200_000, 500_000, 1_000_000),
         repeats: int = 5) -> None:
    view = View.look_at([0.0, 1.1, 2.6], [0.0, 0.5, 0.0], 40.0, WIDTH, HEIGHT)
    lights = default_lights(view)
    ground = Ground(np.zeros(3), np.array([0.0, 1.0, 0.0]))
    threads = os.environ.get("PHYXEL_THREADS", "all")
    table = Table(title=f"splat renderer at {WIDTH}×{HEIGHT}, median of {repeats}, "
                        f"threads: {threads}, load {os.getloadavg()[0]:.1f}")
    for column in ("surfels", "splatting [ms]", "M surfels/s", "new buffers [ms]",
                   "frame [ms]", "frame 2×2 SS [ms]"):
        table.add_column(column, justify="right")
    for count in counts:
        frame = sphere_cloud(count)
        albedo = np.tile([0.8, 0.4, 0.3], (count, 1))
        kept = SplatBuffers()
        splat = median_seconds(lambda f=frame, a=albedo, b=kept: splat_buffers(f, a, view,
                                                                                buffers=b),
                               repeats=repeats)
        fresh = median_seconds(splat_buffers, frame, albedo, view, repeats=repeats)
        full = median_seconds(render_splats, frame, albedo, view, lights, ground,
                              Look(supersampling=1), repeats=repeats)
        ss = median_seconds(render_splats, frame, albedo, view, lights, ground,
                            Look(supersampling=2), repeats=max(1, repeats // 2))
        table.add_row(f"{count:,}", f"{1e3 * splat:.0f}", f"{count / splat / 1e6:.2f}",
                      f"{1e3 * fresh:.0f}", f"{1e3 * full:.0f}", f"{1e3 * ss:.0f}")
    Console().print(table)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", help="comma-separated surfel counts")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    main(tuple(int(c) for c in args.counts.split(",")) if args.counts else main.__defaults__[0],
         args.repeats)
