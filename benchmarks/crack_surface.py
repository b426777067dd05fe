"""The crack surfaces a scene's fronts sweep: triangles, area and how thin they are, per
frame (a front that moves little per step should not leave a sliver per step).

    PHYXEL_THREADS=1 python benchmarks/crack_surface.py [scenes/paper/fig12_controlled.toml]
        [--frames 3,4,6,10]

Widths are twice a triangle's area over its longest edge, in median node spacings.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from phyxel import Simulation, load_scene

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path,
                        default=ROOT / "scenes" / "paper" / "fig12_controlled.toml")
    parser.add_argument("--frames", default="3,4,6,10", help="comma-separated frames")
    args = parser.parse_args()
    scene = load_scene(args.scene)
    sim = Simulation(scene)
    table = Table(title=f"{args.scene.stem}: crack surfaces")
    for column in ("frame", "fronts", "crack nodes", "triangles", "area m²",
                   "width 10% / 50% / 90% [spacings]"):
        table.add_column(column, justify="right")
    done = 0
    for frame in sorted(int(f) for f in args.frames.split(",")):
        sim.advance((frame - done) / scene.simulation.fps)
        done = frame
        world = sim._world
        tri = np.concatenate([s.triangles for s in world.crack_surfaces] or [np.zeros((0, 3, 3))])
        edges = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]], 1)
        longest = np.linalg.norm(edges, axis=2).max(axis=1, initial=0.0)
        area = 0.5 * np.linalg.norm(np.cross(edges[:, 0], -edges[:, 2]), axis=1)
        width = 2 * area / np.maximum(longest, 1e-300) / float(np.median(world.nodes.spacing))
        q = np.quantile(width, [0.1, 0.5, 0.9]) if len(width) else np.zeros(3)
        table.add_row(str(frame), str(len(sim.crack_fronts)),
                      str(sum(f.count for f in sim.crack_fronts)), f"{len(tri):,}",
                      f"{area.sum():.4f}", " / ".join(f"{v:.3g}" for v in q))
    Console().print(table)


if __name__ == "__main__":
    main()
