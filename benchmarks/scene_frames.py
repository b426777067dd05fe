"""Seconds per frame of the shipped scenes (median over frames, after a warm-up frame).

    python benchmarks/scene_frames.py [--frames 5] [scenes/...toml ...]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from phyxel import Simulation, load_scene

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", type=Path)
    parser.add_argument("--frames", type=int, default=5)
    args = parser.parse_args()
    scenes = args.scenes or sorted((ROOT / "scenes").glob("*.toml"))
    table = Table(title=f"seconds per frame (median of {args.frames} frames)")
    for column in ("scene", "nodes", "surfels", "steps/frame", "s/frame", "node-steps/s",
                   "setup s"):
        table.add_column(column, justify="right")
    for path in scenes:
        try:
            start = time.perf_counter()
            sim = Simulation(load_scene(path))
            setup = time.perf_counter() - start
        except Exception as error:  # a missing shared mesh folder, for instance
            table.add_row(path.stem, "-", "-", "-", f"skipped: {error}"[:40], "-", "-")
            continue
        sim.advance(sim.model.frame_time)  # warm-up (compilation)
        walls = []
        for _ in range(args.frames):
            start = time.perf_counter()
            for _ in range(sim.model.substeps):
                sim.step()
            walls.append(time.perf_counter() - start)
        per_frame = statistics.median(walls)
        table.add_row(path.stem, f"{sim.nodes.count:,}", f"{sim.surfels.count:,}",
                      str(sim.model.substeps), f"{per_frame:.3f}",
                      f"{sim.nodes.count * sim.model.substeps / per_frame / 1e6:.2f} M",
                      f"{setup:.1f}")
    Console().print(table)


if __name__ == "__main__":
    main()
