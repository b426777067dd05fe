"""Share of the step spent in the contact stage (obstacles and part–part contact, with the
parts' bookkeeping), per frame, for a scene with touching parts (default: the block stack).

    python benchmarks/contact_share.py [scenes/block_stack.toml] [--frames 8] [--clock cpu]

Run it with PHYXEL_THREADS=1. ``--clock cpu`` (the default) times with the process's CPU
clock, which on one thread is the work done whatever else runs on the machine; ``--clock
wall`` with the wall clock (on a shared machine it mostly measures the others' load).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

import phyxel.simulation as simulation_module
from phyxel import Simulation, load_scene

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path,
                        default=ROOT / "scenes" / "block_stack.toml")
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    args = parser.parse_args()
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    sim = Simulation(load_scene(args.scene))
    spent = [0.0]
    stage = simulation_module.contact_stage

    def timed(world):
        start = clock()
        stage(world)
        spent[0] += clock() - start

    simulation_module.contact_stage = timed
    table = Table(title=f"{args.scene.stem}: contact stage share of the step")
    for column in ("frame", "nodes", "parts", "contact nodes", "pairs", "ms/step",
                   "contact ms/step", "share"):
        table.add_column(column, justify="right")
    shares, steps_ms, contact_ms = [], [], []
    for frame in range(1, args.frames + 1):
        spent[0] = 0.0
        start = clock()
        for _ in range(sim.model.substeps):
            sim.step()
        wall = clock() - start
        steps = sim.model.substeps
        contact = sim._world.contact
        shares.append(spent[0] / wall)
        steps_ms.append(1e3 * wall / steps)
        contact_ms.append(1e3 * spent[0] / steps)
        table.add_row(str(frame), f"{sim.nodes.count:,}", str(contact.topology.part_count),
                      f"{len(contact.topology.candidates):,}", f"{contact.pair_count:,}",
                      f"{1e3 * wall / steps:.2f}", f"{1e3 * spent[0] / steps:.3f}",
                      f"{spent[0] / wall:.0%}")
    console = Console()
    console.print(table)
    console.print(f"medians ({args.clock} clock): step {statistics.median(steps_ms):.3f} ms, "
                  f"contact {statistics.median(contact_ms):.3f} ms, share "
                  f"{statistics.median(shares):.0%}")


if __name__ == "__main__":
    main()
