"""Fracture as a whole (paper §3): cracks that grow, split at the surface and cut a body
into fragments with closed surfaces; topology events; conservation through fracture."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.fracture.front import CrackFront
from phyxel.fracture.stage import SWEEP_LAG, all_cracks
from phyxel.fracture.surface import CrackSet
from phyxel.fracture.topology import contracted, merge_ends
from phyxel.mls.transparency import transparent_weights
from phyxel.scene import Scene

pytestmark = pytest.mark.slow


def _bar_scene(notch_center, notch_radius, pull=0.05, frames=30) -> Scene:
    return Scene.from_dict({
        "name": "pulled_bar",
        "simulation": {"frames": frames, "fps": 100, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "damping": 0.002, "fracture_threshold": 6000.0}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": [0.36, 0.12, 0.12]},
                    "resolution": 5, "surfels": 5000}],
        "notches": [{"body": "bar", "center": list(notch_center), "normal": [1, 0, 0],
                     "radius": notch_radius}],
        "constraints": [
            {"kind": "moving", "body": "bar", "velocity": [-pull, 0, 0],
             "region": {"min": [-0.3, -0.2, -0.2], "max": [-0.13, 0.2, 0.2]}},
            {"kind": "moving", "body": "bar", "velocity": [pull, 0, 0],
             "region": {"min": [0.13, -0.2, -0.2], "max": [0.3, 0.2, 0.2]}},
        ],
    })


@pytest.fixture(scope="module")
def penny_bar():
    """A bar with an interior penny-shaped crack, pulled slowly by its ends until it has
    broken (and two frames more): the states along the way."""
    sim = Simulation(_bar_scene((0.0, 0.0, 0.0), 0.035))
    states = {"start_closed": [f.closed for f in sim.crack_fronts],
              "start_mass": sim.nodes.mass.sum()}
    w = sim._world
    after = None
    states["lag"], states["off_surface"], states["lagging"] = 0.0, 0.0, 0
    for frame in range(sim.model.frames):
        for _ in range(sim.model.substeps):
            sim.step()
            if w.fronts:
                _record_lag(w, states)
            if "partial" not in states and w.fronts and not w.fronts[0].closed:
                nbr = sim.neighborhood
                states["partial"] = ((nbr.transparency_weight > 0)
                                     & (nbr.transparency_weight < nbr.weight)).sum()
                states["open_ends"] = [f.nodes[[0, -1]] for f in w.fronts if not f.closed]
        if after is None and sim.fragments().max() >= 1:
            after = frame + 2
        if after is not None and frame >= after:
            break
    sim.advance(0.0)  # a read: the surfel embeddings follow the cracks (they are deferred)
    states["sim"] = sim
    return states


def _record_lag(world, states) -> None:
    """After a step: how far the fronts' nodes are from where their swept surface ends
    (``CrackFront.base``), and how far those ends are from the crack's triangles, in
    snapping distances d."""
    d = float(world.model.crack_spacing[0])
    base = np.concatenate([f.base for f in world.fronts])
    lag = np.linalg.norm(np.concatenate([f.nodes for f in world.fronts]) - base, axis=1)
    states["lag"] = max(states["lag"], float(lag.max()) / d)
    states["lagging"] += int((lag > 1e-9 * d).sum())
    if states["lagging"]:  # points along the polylines where the surfaces end
        points = [f.base[:-1] + u * np.diff(f.base, axis=0) for f in world.fronts
                  for u in (0.0, 0.25, 0.5, 0.75)]
        points += [f.base[-1:] + u * (f.base[:1] - f.base[-1:]) for f in world.fronts
                   if f.closed for u in (0.0, 0.25, 0.5, 0.75)]
        _, _, distance = all_cracks(world).closest(np.concatenate(points), d)
        states["off_surface"] = max(states["off_surface"], float(distance.max()) / d)


def test_a_slow_front_sweeps_its_surface_only_once_it_has_moved_away_from_it(penny_bar):
    """A front's surface catches up with its nodes once one has moved SWEEP_LAG snapping
    distances from where it ends (sweeping every step, a slow front left slivers); so after
    a step no node is farther than that from where its surface ends, but for the bulge of a
    node just inserted on a spline, and where the surface ends (the polyline of the nodes'
    bases) lies on its triangles."""
    assert penny_bar["lagging"] > 0  # the slow front did lag
    assert penny_bar["lag"] < 1.1 * SWEEP_LAG
    assert penny_bar["off_surface"] < 1e-9


def test_an_interior_crack_becomes_a_surface_crack_by_splitting(penny_bar):
    assert penny_bar["start_closed"] == [True]
    sim = penny_bar["sim"]
    assert sim._world.fracture_events.splits >= 1
    geometry = sim.model.bodies[0]
    ends = np.concatenate(penny_bar["open_ends"])
    snap = float(sim.model.crack_spacing[0])
    np.testing.assert_allclose(geometry.signed_distance(ends), 0.0, atol=1e-3 * snap)


def test_a_pulled_bar_ends_as_two_fragments_with_closed_surfaces(penny_bar):
    sim = penny_bar["sim"]
    labels = sim.fragments()
    assert labels.max() + 1 == 2
    sizes = np.bincount(labels)
    assert sizes.min() > 0.3 * sizes.max()  # two halves, not a chip
    w = sim._world
    surfels = w.surfels
    # each surfel belongs to the fragment of the node that weighs most in its embedding
    emb = w.embedding
    owner = np.empty(surfels.count, np.int64)
    for s in range(surfels.count):
        a, b = emb.offsets[s], emb.offsets[s + 1]
        owner[s] = labels[emb.indices[a + np.argmax(emb.weight[a:b])]]
    rng = np.random.default_rng(0)
    X = sim.nodes.rest_position
    for fragment in (0, 1):
        mine = owner == fragment
        c, n, r = surfels.rest_position[mine], surfels.rest_normal[mine], surfels.radius[mine]
        starts = X[rng.choice(np.flatnonzero(labels == fragment), 12, replace=False)]
        for origin in starts:
            for direction in rng.normal(size=(24, 3)):
                direction /= np.linalg.norm(direction)
                denom = n @ direction
                t = np.einsum("ij,ij->i", c - origin, n) / np.where(denom == 0, 1e-300, denom)
                hit = origin + t[:, None] * direction
                inside_disc = np.linalg.norm(hit - c, axis=1) <= r
                assert np.any((t > 0) & inside_disc), \
                    f"a ray from inside fragment {fragment} escapes through a hole"


def _surfel_owners(sim) -> np.ndarray:
    """(s,) the fragment of the node that weighs most in each surfel's embedding."""
    emb = sim._world.embedding
    source = emb.source()
    heaviest = np.lexsort((-emb.weight, source))
    first = heaviest[np.searchsorted(source[heaviest], np.arange(sim.surfels.count))]
    return sim.fragments()[emb.indices[first]]


def _escaping_rays(sim, origins: int, directions: int, seed: int = 0) -> list:
    """Rays from ``origins`` nodes of each fragment in ``directions`` random directions that
    hit none of the fragment's own surfel discs (rest space): (fragment, origin, direction)."""
    labels, owner = sim.fragments(), _surfel_owners(sim)
    surfels, X = sim._world.surfels, sim.nodes.rest_position
    rng = np.random.default_rng(seed)
    escapes = []
    for fragment in range(labels.max() + 1):
        mine = owner == fragment
        c, n, r = surfels.rest_position[mine], surfels.rest_normal[mine], surfels.radius[mine]
        for origin in X[rng.choice(np.flatnonzero(labels == fragment), origins, replace=False)]:
            d = rng.normal(size=(directions, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            denom = d @ n.T
            t = np.einsum("ij,ij->i", c - origin, n)[None] / np.where(denom == 0, 1e-300, denom)
            hit = origin + t[..., None] * d[:, None]
            inside_disc = np.linalg.norm(hit - c, axis=2) <= r
            escapes += [(fragment, origin, d[k])
                        for k in np.flatnonzero(~np.any((t > 0) & inside_disc, axis=1))]
    return escapes


def _exit_point(sim, fragment: int, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Where a ray from inside ``fragment`` leaves it (rest space): the first point, in steps
    of 0.1 mm, outside the body or nearer a node of another fragment."""
    from scipy.spatial import cKDTree

    points = origin + np.arange(0.0, 0.5, 1e-4)[:, None] * direction
    _, nearest = cKDTree(sim.nodes.rest_position).query(points)
    left = (sim.model.bodies[0].signed_distance(points) > 0) | \
        (sim.fragments()[nearest] != fragment)
    return points[np.argmax(left)]


def test_no_ray_escapes_a_fragment_where_its_fracture_face_meets_the_outer_surface(penny_bar):
    """Issue 3: the fracture faces are closed up to the outer boundary. 16,000 rays per
    fragment (40 nodes x 400 directions): none leaves through the crack or its seam with one
    outer face (within two surfel radii of a fracture surfel; main had 9 such of 32,000,
    50 of 192,000 over six seeds). Left: where the crack meets a long edge of the bar (two
    outer faces within a surfel radius), the last ~5 mm of the face's corner, where the front
    died, snapped to both faces (4 of 192,000), and the outer boundary's own leaks at the
    box's edges (about one ray in 10^4 before any crack): counted, bounded loosely."""
    sim = penny_bar["sim"]
    surfels = sim._world.surfels
    fracture = surfels.rest_position[surfels.kind == 1]
    spacing = float(sim.model.crack_spacing[0])
    escapes = _escaping_rays(sim, 40, 400)
    exits = np.array([_exit_point(sim, f, o, d) for f, o, d in escapes]).reshape(-1, 3)
    at_crack = np.array([np.linalg.norm(fracture - p, axis=1).min() < 2 * spacing
                         for p in exits], bool)
    faces_near = ((np.array([0.18, 0.06, 0.06]) - np.abs(exits)) < spacing).sum(axis=1)
    seam = exits[at_crack & (faces_near < 2)]
    assert not len(seam), f"{len(seam)} of {len(escapes)} escaping rays leave at the crack: " \
        f"{np.round(seam, 4).tolist()}"
    assert len(escapes) <= 10, f"{len(escapes)} of 32,000 rays escape the outer boundary"


def test_pairs_across_the_finished_crack_are_cut_and_were_partly_weighted_near_the_front(
        penny_bar):
    assert penny_bar["partial"] > 0  # while the front ran, pairs near it were partly coupled
    sim = penny_bar["sim"]
    w = sim._world
    nbr = sim.neighborhood
    X = sim.nodes.rest_position
    growing = {f.crack for f in w.fronts}  # (small cracks elsewhere may have arrested)
    finished = [c for c in range(len(w.crack_surfaces)) if c not in growing]
    assert 0 in finished  # the penny crack ran through
    surfaces = w.crack_surfaces
    triangles = np.concatenate([surfaces[c].triangles for c in finished])
    owner = np.concatenate([np.full(len(surfaces[c].triangles), c) for c in finished])
    cracks = CrackSet(surfaces, triangles, owner)
    crossing = transparent_weights(cracks, nbr.offsets, nbr.indices, X, X,
                                   sim.nodes.support_radius[nbr.sources()],
                                   sim.nodes.support_radius, np.ones(nbr.pair_count)) < 1.0
    assert crossing.sum() > 50
    assert np.all(nbr.transparency_weight[crossing] == 0.0)
    labels = sim.fragments()
    live = nbr.transparency_weight > 0
    assert np.all(labels[nbr.sources()[live]] == labels[nbr.indices[live]])


def test_every_surfel_of_the_broken_bar_follows_one_fragment(penny_bar):
    """A surfel weighted on both halves would hang between them as they part
    (``fracture.surfel_parts``): each surfel's weights lie in one fragment, and sum to 1."""
    sim = penny_bar["sim"]
    w = sim._world
    embedding = w.embedding
    labels = sim.fragments()
    used = embedding.weight > 0
    source = embedding.source()[used]
    part = labels[embedding.indices[used]]
    lo = np.full(w.surfels.count, np.iinfo(np.int64).max)
    hi = np.full(w.surfels.count, -1)
    np.minimum.at(lo, source, part)
    np.maximum.at(hi, source, part)
    assert labels.max() == 1 and np.all(lo[source] == hi[source])
    np.testing.assert_allclose(np.bincount(embedding.source(), weights=embedding.weight,
                                           minlength=w.surfels.count), 1.0, atol=1e-12)


def test_mass_is_unchanged_by_fracture(penny_bar):
    assert penny_bar["sim"].nodes.mass.sum() == penny_bar["start_mass"]


def test_momentum_is_conserved_through_fracture():
    """A free ball cut by a growing crack (an explosion starts it; no gravity, no ground):
    Σ m v stays what the explosion made it, to round-off."""
    scene = Scene.from_dict({
        "name": "free_ball",
        "simulation": {"frames": 4, "fps": 100, "gravity": [0, 0, 0]},
        "materials": {"stone": {"density": 2000.0, "young": 3.0e5, "poisson": 0.25,
                                "fracture_threshold": 3000.0}},
        "bodies": [{"name": "ball", "material": "stone",
                    "shape": {"kind": "sphere", "radius": 0.1}, "resolution": 4,
                    "surfels": 3000, "velocity": [0.3, 0.0, -0.2]}],
        "forces": [{"kind": "explosion", "center": [0.02, 0.0, 0.0], "strength": 1.5,
                    "radius": 0.3, "time": 0.0}],
    })
    sim = Simulation(scene)
    sim.step()
    nodes = sim.nodes
    momentum = (nodes.mass[:, None] * nodes.velocity).sum(0)
    scale = float((nodes.mass * np.linalg.norm(nodes.velocity, axis=1)).sum())
    sim.advance(0.012)
    assert sim._world.fracture_events.initiated >= 1
    drift = np.abs((nodes.mass[:, None] * nodes.velocity).sum(0) - momentum).max()
    assert drift < 1e-12 * scale


def _open(nodes, crack=0, direction=None):
    nodes = np.asarray(nodes, float)
    front = CrackFront(nodes, closed=False, crack=crack)
    front.direction[:] = [0.0, -1.0, 0.0] if direction is None else direction
    return front


def test_two_surface_cracks_whose_end_nodes_meet_merge_into_one():
    """§3.3 merging: end nodes closer than d that approach each other join at their mean."""
    left = _open([[-0.3, 0, 0], [-0.2, -0.05, 0], [-0.001, 0, 0]], crack=0)
    right = _open([[0.002, 0, 0], [0.2, -0.05, 0], [0.3, 0, 0]], crack=1)
    left.direction[-1] = [1.0, 0.0, 0.0]   # the two ends run towards each other
    right.direction[0] = [-1.0, 0.0, 0.0]
    joined = []
    fronts, merges = merge_ends([left, right], 0.01, lambda keep, drop: joined.append(
        (keep, drop)))
    assert merges == 1 and len(fronts) == 1 and joined == [(0, 1)]
    merged = fronts[0]
    assert merged.count == 5 and not merged.closed
    np.testing.assert_allclose(merged.nodes[2], [0.0005, 0, 0])
    # ends that move apart (just split from one surface point) stay apart
    left.direction[-1], right.direction[0] = [-1.0, 0, 0], [1.0, 0, 0]
    assert merge_ends([left, right], 0.01, lambda *a: None)[1] == 0


def test_a_front_whose_ends_meet_closes_into_a_loop():
    angles = np.linspace(0.1, 2 * np.pi - 0.1, 12)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(12)], axis=1) * 0.05
    front = _open(ring)
    front.direction[0] = [0.0, -1.0, 0.0]   # both ends run towards the gap
    front.direction[-1] = [0.0, 1.0, 0.0]
    fronts, merges = merge_ends([front], 0.02, lambda *a: None)
    assert merges == 1 and fronts[0].closed and fronts[0].count == 11


def test_a_front_that_shrinks_to_a_point_terminates():
    tiny = _open([[0, 0, 0], [0.001, 0.001, 0], [0.002, 0, 0]])
    assert contracted(tiny, 0.005)
    assert not contracted(_open([[0, 0, 0], [0.01, 0.01, 0], [0.02, 0, 0]]), 0.005)


def test_fracture_interval_keeps_a_rayleigh_speed_crack_within_the_step_cap():
    """The stage runs every k steps: a crack at the Rayleigh speed c_R (the limit of a real
    crack) advances at most one step cap per update in k steps, and k is the largest such."""
    from scipy.optimize import brentq

    from phyxel.fracture.propagation import STEP_CAP

    scene = _bar_scene((0.0, 0.0, 0.0), 0.035)
    sim = Simulation(scene)
    model, nodes = sim.model, sim.nodes
    nu = 0.3
    shear = np.sqrt(1.0e5 / (2 * (1 + nu)) / 1000.0)
    kappa2 = (1 - 2 * nu) / (2 * (1 - nu))  # (c_s / c_p)²
    # the exact Rayleigh speed: the root ξ = c_R / c_s of (2 − ξ²)² = 4 √(1 − κ²ξ²) √(1 − ξ²)
    xi = brentq(lambda x: (2 - x * x) ** 2 - 4 * np.sqrt(1 - kappa2 * x * x)
                * np.sqrt(1 - x * x), 0.5, 0.999)
    c_r = xi * shear
    assert scene.materials["glass"].rayleigh_speed == pytest.approx(c_r, rel=2e-3)
    c_r = scene.materials["glass"].rayleigh_speed
    cap = STEP_CAP * nodes.spacing.min()
    k = model.fracture_interval
    assert k >= 1
    assert k * model.time_step * c_r <= cap < (k + 1) * model.time_step * c_r


def test_the_two_ends_a_split_makes_do_not_merge_back():
    """The ends a split makes carry copies of one node's direction: they move alike, and
    rounding in their directions must not merge them again (Fig. 12's corner churn: split
    and merged back at every step). Ends that run towards each other still merge."""
    left = _open([[-0.3, 0, 0], [-0.2, -0.05, 0], [-0.001, 0, 0]], crack=0)
    right = _open([[0.002, 0, 0], [0.2, -0.05, 0], [0.3, 0, 0]], crack=0)
    left.direction[-1] = [0.0, -1.0, 0.0]
    right.direction[0] = [-1e-12, -1.0, 0.0]  # closing by rounding only
    assert merge_ends([left, right], 0.01, lambda *a: None)[1] == 0
    right.direction[0] = [-0.3, -1.0, 0.0]  # closing at a sixth of their speeds
    assert merge_ends([left, right], 0.01, lambda *a: None)[1] == 1
