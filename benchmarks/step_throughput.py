"""Node-steps per second of the full time step on jittered blocks of nodes.

The step is what ``Simulation.step`` runs: kick, drift, constraints, obstacle contact,
strain/stress/forces (with plasticity), kick. Blocks of about 5,000 and 20,000 nodes with
h = 2.05 × spacing (about 30 neighbours). Prints a table with medians over repeats, and the
share of the internal-force kernels.

    python benchmarks/step_throughput.py [--repeats 7] [--steps 200]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from phyxel.contact.obstacles import ObstacleSet, obstacle_forces
from phyxel.integrate.constraints import ConstraintSet, apply_constraints
from phyxel.integrate.leapfrog import kick, kick_drift
from phyxel.mechanics import _kernels as mech
from phyxel.mechanics.forces import ForceBuffers, compute_internal_forces
from phyxel.mls.neighborhood import build_neighborhood
from phyxel.scene.obstacles import PlaneObstacle
from phyxel.state import Nodes


def make_block(shape, spacing=0.02, seed=0):
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1)
    X = grid.reshape(-1, 3) * spacing + rng.uniform(-0.2, 0.2, (np.prod(shape), 3)) * spacing
    n = len(X)
    nodes = Nodes(n, rest_position=X, volume=np.full(n, spacing**3),
                  mass=np.full(n, 1000 * spacing**3), support_radius=np.full(n, 2.05 * spacing),
                  contact_radius=np.full(n, 0.5 * spacing), constraint=np.full(n, -1))
    nodes.displacement[:] = rng.normal(size=(n, 3)) * 1e-4
    nbr = build_neighborhood(X, nodes.support_radius, np.zeros(n, int))
    E, nu = 1e6, 0.3
    params = np.array([[E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu)), 0.0, 1e-3,
                        0.01, 10.0, 0.2, E]])
    buffers = ForceBuffers.allocate(n, nbr.pair_count)
    buffers.stab_coef[:] = 1.0
    plane = PlaneObstacle(point=(0, -1, 0), normal=(0, 1, 0), friction=0.5)
    return nodes, nbr, params, buffers, ObstacleSet.from_scene([plane])


def full_step(nodes, nbr, params, buffers, obstacles, contact, dt):
    g = np.array([0.0, -9.81, 0.0])
    kick_drift(nodes, buffers.force, contact, g, dt)
    apply_constraints(nodes, ConstraintSet.empty(), 0.0)
    contact[:] = 0.0
    obstacle_forces(nodes, obstacles, dt, contact)
    compute_internal_forces(nodes, nbr, params, buffers, dt, True)
    kick(nodes, buffers.force, contact, g, 0.5 * dt)


def measure(shape, steps, repeats):
    nodes, nbr, params, buffers, obstacles = make_block(shape)
    contact = np.zeros((nodes.count, 3))
    dt = 1e-6
    full_step(nodes, nbr, params, buffers, obstacles, contact, dt)  # compile
    full, forces_only = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            full_step(nodes, nbr, params, buffers, obstacles, contact, dt)
        full.append(nodes.count * steps / (time.perf_counter() - start))
        start = time.perf_counter()
        for _ in range(steps):
            compute_internal_forces(nodes, nbr, params, buffers, dt, True)
        forces_only.append(nodes.count * steps / (time.perf_counter() - start))
    return nodes.count, nbr.pair_count / nodes.count, statistics.median(full), \
        statistics.median(forces_only)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--steps", type=int, default=100)
    args = parser.parse_args()
    table = Table(title="full time step, node-steps per second (median of repeats)")
    for column in ("nodes", "neighbours", "full step [M/s]", "force kernels [M/s]",
                   "force share"):
        table.add_column(column, justify="right")
    for shape in ((20, 16, 16), (34, 25, 24)):
        n, nb, full, forces = measure(shape, args.steps, args.repeats)
        table.add_row(f"{n:,}", f"{nb:.1f}", f"{full / 1e6:.2f}", f"{forces / 1e6:.2f}",
                      f"{full / forces:.0%}")
    Console().print(table)
    _ = mech  # the kernels measured live in phyxel.mechanics._kernels


if __name__ == "__main__":
    main()
