"""Where a twisted bar (Fig. 11) carries its twist, and what its crack fronts read there.

    python benchmarks/torsion_profile.py [scenes/paper/fig11_twisted_bar.toml] [--frames 8]
        [--every 2] [--preview]

Per reported frame, against the closed form of an uncracked square bar in Saint-Venant
torsion (side b, free length L between the grips, relative grip rotation Ω t):
- the twist angle θ(x) of ten slices along the bar (median rotation about the bar's axis of
  the nodes more than 0.02 m off it), beside the imposed linear profile;
- the median λ₁ / threshold of the core (r < b/4.3) and shell (r > b/3) nodes of each slice;
  uncracked, τ(r) ≈ G θ' r, so the core reads about r/r_shell of the shell;
- the elastic energy beside ½ k₁ G b⁴ θ'² L (k₁ = 0.1406 for a square), and the share of it
  in each slice;
- the crack nodes' stress readings over the threshold: the support-wide mean half a spacing
  ahead (what the fronts use, ``front_stress.read_fronts``), a tip-scale mean (0.25 spacings
  ahead, over the nodes within one spacing) and the nearest node's own stress; their depth
  below the surface in node spacings; the share active in the frame's last step;
- the largest piece of the node graph over the live pairs and over the uncut pairs only.

Run it with PHYXEL_THREADS=1. The scene must twist one body about the x axis through
(0, y₀, 0) with two ``moving`` constraints of opposite angular velocity, as Fig. 11 does.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from phyxel import Simulation, load_scene
from phyxel.fracture import front_stress
from phyxel.fracture.control import fracture_stress, front_thresholds
from phyxel.fracture.front import principal_stress
from phyxel.fracture.stress import sample_stress

ROOT = Path(__file__).resolve().parents[1]
K1 = 0.1406  # torsion constant of a square section, J = K1 b⁴ (Saint-Venant)


def _pct(values: np.ndarray) -> str:
    if len(values) == 0:
        return "-"
    return " / ".join(f"{v:.2f}" for v in np.percentile(values, [10, 50, 90]))


def _fronts(sim: Simulation) -> None:
    w = sim._world
    nodes = w.nodes
    points, away, closest = front_stress.probe_directions(w)  # where the stage reads the stress
    S = fracture_stress(w)
    step = nodes.spacing[closest, None] * away
    wide, anchor = sample_stress(w.rest_tree, w.neighborhood, nodes.rest_position,
                                 nodes.support_radius, S, points + front_stress.AHEAD * step)
    tip, _ = sample_stress(w.rest_tree, w.neighborhood, nodes.rest_position, nodes.spacing,
                           S, points + 0.25 * step)
    limit = front_thresholds(w, w.fronts, np.where(anchor >= 0, anchor, closest))
    depth = -sim.model.bodies[0].signed_distance(points) / nodes.spacing[closest]
    active = np.concatenate([f.active for f in w.fronts])
    print(f"  fronts {len(w.fronts)}, crack nodes {len(points)}, active {active.mean():.2f}; "
          f"λ₁/threshold (10 / 50 / 90 %): wide {_pct(principal_stress(wide)[0] / limit)}, "
          f"tip-scale {_pct(principal_stress(tip)[0] / limit)}, "
          f"own node {_pct(principal_stress(S[closest])[0] / limit)}; "
          f"depth [spacings] {_pct(depth)}")


def _largest_pieces(sim: Simulation) -> str:
    """Nodes in the largest connected piece of the node graph over the live pairs (ω' > 0,
    what ``Simulation.fragments`` counts) and over the uncut pairs only (ω' = ω)."""
    nbr = sim.neighborhood
    n = sim.nodes.count
    live = nbr.transparency_weight > 0
    out = []
    for keep in (live, live & (nbr.transparency_weight >= nbr.weight * (1 - 1e-12))):
        graph = coo_matrix((np.ones(int(keep.sum())), (nbr.sources()[keep], nbr.indices[keep])),
                           shape=(n, n))
        _, labels = connected_components(graph, directed=False)
        out.append(int(np.bincount(labels).max()))
    return f"largest piece over ω' > 0: {out[0]} of {n} nodes, over uncut pairs: {out[1]}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", type=Path,
                        default=ROOT / "scenes" / "paper" / "fig11_twisted_bar.toml")
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--every", type=int, default=2)
    parser.add_argument("--preview", action="store_true")
    args = parser.parse_args()
    scene = load_scene(args.scene)
    if args.preview:
        scene = scene.preview()
    grips = [c for c in scene.constraints if c.kind == "moving"]
    omega = abs(grips[0].angular_velocity[0] - grips[1].angular_velocity[0])
    axis = np.asarray(grips[0].center, float)
    length = max(g.region.min[0] for g in grips) - min(g.region.max[0] for g in grips)
    material = scene.material_of(scene.bodies[0])
    shear = material.young / (2 * (1 + material.poisson))
    side = float(scene.bodies[0].shape.size[1])
    sim = Simulation(scene)
    rest = sim.nodes.rest_position - axis
    bins = np.linspace(rest[:, 0].min(), rest[:, 0].max() + 1e-9, 11)
    slices = np.digitize(rest[:, 0], bins) - 1
    radius = np.linalg.norm(rest[:, 1:], axis=1)
    print(f"{args.scene.name}: {sim.nodes.count} nodes, G = {shear:.3g} Pa, b = {side} m, "
          f"L = {length:.3f} m, relative grip rotation {omega} rad/s")
    print("  slice x [m]:", " ".join(f"{c:+.2f}" for c in 0.5 * (bins[1:] + bins[:-1])))
    for frame in range(1, args.frames + 1):
        sim.advance(1.0 / sim.model.fps)
        if frame % args.every:
            continue
        t = sim.time
        moved = sim.nodes.position - axis
        angle = np.arctan2(rest[:, 1] * moved[:, 2] - rest[:, 2] * moved[:, 1],
                           rest[:, 1] * moved[:, 1] + rest[:, 2] * moved[:, 2])
        limit = np.where(np.isfinite(sim.nodes.threshold), sim.nodes.threshold,
                         material.fracture_threshold)
        ratio = principal_stress(fracture_stress(sim._world))[0] / limit
        twist, core, shell = [], [], []
        for k in range(10):
            mine = slices == k
            twist.append(np.median(angle[mine & (radius > 0.02)]))
            core.append(np.median(ratio[mine & (radius < side / 4.3)]))
            shell.append(np.median(ratio[mine & (radius > side / 3)]))
        rate = omega * t / length
        intact = 0.5 * K1 * shear * side ** 4 * rate ** 2 * length
        energy = sim.energy()["elastic"]
        per_node = sim._world.scratch.energy
        stored = [per_node[slices == k].sum() / max(per_node.sum(), 1e-300) for k in range(10)]
        print(f"frame {frame} (t = {t:.3f} s): imposed twist {omega * t:.2f} rad; elastic "
              f"{energy:.1f} J, uncracked bar {intact:.1f} J; τ_max uncracked / threshold "
              f"{0.676 * shear * rate * side / material.fracture_threshold:.2f}")
        print("  θ(x) [rad]:    ", " ".join(f"{v:+.2f}" for v in twist))
        print("  core λ₁/thr.: ", " ".join(f"{v:5.2f}" for v in core))
        print("  shell λ₁/thr.:", " ".join(f"{v:5.2f}" for v in shell))
        print("  energy share: ", " ".join(f"{v:5.2f}" for v in stored))
        print("  " + _largest_pieces(sim))
        if sim._world.fronts:
            _fronts(sim)


if __name__ == "__main__":
    main()
