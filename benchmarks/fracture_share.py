"""Share of the step spent in the fracture stage (crack bookkeeping), per frame, for a
scene that breaks (default: the plate dropped on a sphere), with the stage's own profile.
The fracture seconds include the frame's deferred surfel re-cuts (``surfel cuts s``).

    PHYXEL_THREADS=1 python benchmarks/fracture_share.py [scenes/plate_drop.toml] [--frames 12]
        [--profile]

Seconds are CPU seconds of this process (``time.process_time``): on one thread they equal
the wall time of a quiet machine and are less disturbed by other jobs on a shared one. The
profile (``--profile``: cProfile, sorted by own time) covers the fracture stage only, from
frame 2 on (frame 1 loads or compiles the kernels); it slows the Python parts, so the shares
of a profiled run are too high.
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
from phyxel.fracture.surfel_cuts import settle_surfel_cuts

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=ROOT / "scenes" / "plate_drop.toml")
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--profile", action="store_true", help="profile the fracture stage")
    parser.add_argument("--sort", default="tottime", help="profile order (cProfile key)")
    parser.add_argument("--lines", type=int, default=16, help="profile lines shown")
    args = parser.parse_args()
    sim = Simulation(load_scene(args.scene))
    spent = [0.0]
    stage = simulation_module.fracture_stage

    profile = cProfile.Profile(time.process_time)
    profiling = [False]

    def timed(world, dt):
        start = time.process_time()
        if profiling[0]:
            profile.enable()
        stage(world, dt)
        if profiling[0]:
            profile.disable()
        spent[0] += time.process_time() - start

    simulation_module.fracture_stage = timed
    table = Table(title=f"{args.scene.stem}: fracture stage share of the step")
    for column in ("frame", "nodes", "surfels", "fronts", "crack nodes", "fragments",
                   "s/frame", "fracture s", "surfel cuts s", "share"):
        table.add_column(column, justify="right")
    for frame in range(1, args.frames + 1):
        spent[0] = 0.0
        profiling[0] = args.profile and frame >= 2
        start = time.process_time()
        for _ in range(sim.model.substeps):
            sim.step()
        settling = time.process_time()
        settle_surfel_cuts(sim._world)  # as ``Simulation.advance`` does once a frame
        settled = time.process_time() - settling
        spent[0] += settled
        wall = time.process_time() - start
        table.add_row(str(frame), f"{sim.nodes.count:,}", f"{sim.surfels.count:,}",
                      str(len(sim.crack_fronts)), str(sum(f.count for f in sim.crack_fronts)),
                      str(int(sim.fragments().max() + 1)), f"{wall:.2f}", f"{spent[0]:.2f}",
                      f"{settled:.2f}", f"{spent[0] / wall:.0%}")
    console = Console()
    console.print(table)
    if not args.profile:
        return
    text = io.StringIO()
    pstats.Stats(profile, stream=text).sort_stats(args.sort).print_stats(args.lines)
    console.print(text.getvalue())


if __name__ == "__main__":
    main()
