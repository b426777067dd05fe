"""Wall and CPU seconds per frame of a scene on numba's threading layers, with one thread
and with all, each in a fresh process (a process keeps the layer it started).

    python benchmarks/threads.py [scenes/plate_drop.toml] [--frames 4] [--repeats 3]
        [--layers tbb omp]

Run it once on an idle machine and once with another job holding a core (say, a second
copy of this script): OpenMP's even split waits at every parallel call for its slowest
thread, TBB's tasks do not. The first frame (loading the kernels) is left out.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, sys, time
import numba
from phyxel import Simulation, load_scene
sim = Simulation(load_scene(sys.argv[1]))
sim.advance(sim.model.frame_time)
wall, cpu = [], []
for _ in range(int(sys.argv[2])):
    w, c = time.perf_counter(), time.process_time()
    sim.advance(sim.model.frame_time)
    wall.append(time.perf_counter() - w)
    cpu.append(time.process_time() - c)
print(json.dumps({"layer": numba.threading_layer(), "threads": numba.get_num_threads(),
                  "wall": wall, "cpu": cpu}))
"""


def run(scene: Path, frames: int, layer: str, threads: str | None) -> dict:
    env = dict(os.environ, NUMBA_THREADING_LAYER=layer)
    env.pop("PHYXEL_THREADS", None)
    if threads is not None:
        env["PHYXEL_THREADS"] = threads
    out = subprocess.run([sys.executable, "-c", _CHILD, str(scene), str(frames)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path, default=ROOT / "scenes" / "plate_drop.toml")
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--layers", nargs="+", default=["tbb", "omp"])
    args = parser.parse_args()
    frames = f"frames 2–{args.frames + 1}"
    table = Table(title=f"{args.scene.stem}: s/frame by threading layer ({frames})")
    for column in ("layer", "threads", "wall s/frame (median)", "CPU s/frame (median)",
                   "CPU / wall"):
        table.add_column(column, justify="right")
    for layer in args.layers:
        for threads in ("1", None):
            walls, cpus, used = [], [], None
            for _ in range(args.repeats):
                try:
                    result = run(args.scene, args.frames, layer, threads)
                except subprocess.CalledProcessError as error:
                    last = (error.stderr.strip().splitlines() or ["?"])[-1]
                    sys.exit(f"threads.py: the {layer} layer did not run: {last}")
                used = result
                walls += result["wall"]
                cpus += result["cpu"]
            wall, cpu = statistics.median(walls), statistics.median(cpus)
            table.add_row(used["layer"], str(used["threads"]), f"{wall:.3f}", f"{cpu:.3f}",
                          f"{cpu / wall:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
