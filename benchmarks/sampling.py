"""Seconds to sample volumes and surfaces (median of repeats), for BENCHMARKS.md.

    python benchmarks/sampling.py
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from phyxel.geometry import MeshShape, SphereShape
from phyxel.sampling import sample_surface, sample_volume

MESHES = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"


def _median_seconds(call, *args, repeats=3):
    call(*args)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main():
    shapes = {"sphere r=0.5": SphereShape(0.5)}
    holey = MESHES / "holey_sculpture.obj"
    if holey.is_file():
        shapes["holey_sculpture (unit diagonal)"] = MeshShape.from_file(holey, scale=1 / 4.8)
    table = Table(title="sampling, seconds (median of 3)")
    for column in ("shape", "what", "count", "seconds"):
        table.add_column(column, justify="right")
    for name, shape in shapes.items():
        for level in (5, 6):
            nodes = sample_volume(shape, level, np.random.default_rng(0)).count
            seconds = _median_seconds(sample_volume, shape, level, np.random.default_rng(0))
            table.add_row(name, f"volume, level {level}", f"{nodes:,} nodes", f"{seconds:.2f}")
        seconds = _median_seconds(sample_surface, shape, 20_000, np.random.default_rng(0))
        table.add_row(name, "surface", "20,000 surfels", f"{seconds:.2f}")
        points = np.random.default_rng(0).uniform(*shape.bounds, (100_000, 3))
        seconds = _median_seconds(shape.signed_distance, points)
        table.add_row(name, "signed distance", "100,000 points", f"{seconds:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
