"""Share of the step spent in the fracture stage (crack bookkeeping), per frame, for a
scene that breaks (default: the plate dropped on a sphere), with the stage's own profile.

    python benchmarks/fracture_share.py [scenes/plate_drop.toml] [--frames 12]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

import phyxel.simulation as simulation_module
from phyxel import Simulation, load_scene

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=ROOT / "scenes" / "plate_drop.toml")
    parser.add_argument("--frames", type=int, default=12)
    args = parser.parse_args()
    sim = Simulation(load_scene(args.scene))
    spent = [0.0]
    stage = simulation_module.fracture_stage

    def timed(world, dt):
        start = time.perf_counter()
        stage(world, dt)
        spent[0] += time.perf_counter() - start

    simulation_module.fracture_stage = timed
    table = Table(title=f"{args.scene.stem}: fracture stage share of the step")
    for column in ("frame", "nodes", "surfels", "fronts", "crack nodes", "fragments",
                   "s/frame", "fracture s", "share"):
        table.add_column(column, justify="right")
    profile = cProfile.Profile()
    for frame in range(1, args.frames + 1):
        spent[0] = 0.0
        start = time.perf_counter()
        profile.enable()
        for _ in range(sim.model.substeps):
            sim.step()
        profile.disable()
        wall = time.perf_counter() - start
        table.add_row(str(frame), f"{sim.nodes.count:,}", f"{sim.surfels.count:,}",
                      str(len(sim.crack_fronts)), str(sum(f.count for f in sim.crack_fronts)),
                      str(int(sim.fragments().max() + 1)), f"{wall:.2f}", f"{spent[0]:.2f}",
                      f"{spent[0] / wall:.0%}")
    console = Console()
    console.print(table)
    text = io.StringIO()
    pstats.Stats(profile, stream=text).sort_stats("tottime").print_stats(12)
    console.print(text.getvalue())


if __name__ == "__main__":
    main()
