"""Crack initiation (Pauly et al. 2005, §3.2).

A crack starts where the largest principal stress exceeds the fracture threshold: at a
simulation node, or at one of a few random surface and interior sample points per step
whose stress is averaged from the nodes visible to them (the stochastic scheme, so cracks
can start anywhere, notably on the surface where no node sits). Near existing cracks the
thresholds are raised (to avoid spurious branching, after Molino et al. 2004): the fronts
own the growth there. Several cracks may start in one step if they are far apart.

Painted cracks (§5 "Control", ``phyxel.fracture.painted``) add their sample points: there the
test is the stress across the painted curve, σ_mm = mᵀ S m, against the curve's own
threshold, and the new crack lies in the curve's plane (normal m) pointing into the material.
Textured thresholds (``phyxel.fracture.textures``) are evaluated at the random samples
themselves.

A new crack has three crack nodes on a circle in the plane normal to the principal
direction, each carrying a surfel pair. Near the surface the circle is turned so one node
points into the material; the caller splits it at the boundary, which makes it a surface
crack with its end nodes on the surface (§3.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from phyxel.fracture import _kernels
from phyxel.fracture.control import fracture_stress, threshold_at
from phyxel.fracture.crack_index import CrackIndex
from phyxel.fracture.front import CrackFront, principal_stress
from phyxel.fracture.queries import boundary_gradient, crack_crossings
from phyxel.fracture.stress import sample_stress
from phyxel.fracture.surface import CrackSet, CrackSurface

__all__ = ["EXCLUSION", "MAX_NEW_PER_STEP", "Site", "find_sites", "new_front",
           "painted_candidates"]

EXCLUSION = 3.0
"""No new crack within this many support radii of a crack node or of another new crack. A
painted crack: of a node of a crack on its own curve that sees it (``_owned``)."""
MAX_NEW_PER_STEP = 8
PAINTED_GAP = 2.0
"""No painted crack starts within this many surfel spacings of a crack's surface: beyond
its first circle (START_RADIUS = 1.5 surfel spacings, ``stage``), so a painted crack can start
next to, and end on, any other crack, and the user's path is cut up to it."""


@dataclass
class Site:
    point: np.ndarray    # (3,) rest position [m]
    normal: np.ndarray   # (3,) principal direction v: the crack plane's normal
    stress: float        # λ [Pa]
    node: int            # the nearest (or most visible) simulation node
    painted: int = -1    # the painted curve the crack starts on (−1: stress-driven)


def _bound(stress: np.ndarray) -> np.ndarray:
    """(m,) an upper bound of the largest principal stress: the Frobenius norm."""
    out = np.empty(len(stress))
    _kernels.stress_bounds(np.ascontiguousarray(stress, np.float64), out)
    return out


OFF_NODE = 0.1
"""A crack started at a node lies this many node spacings from it, along its normal."""


def _off_node(world, rows: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(k, 3) where the cracks started at nodes ``rows`` lie: OFF_NODE node spacings from
    the node along the crack's normal, towards the side of its visible neighbours' centroid.
    A crack plane through the node itself cuts every one of its pairs (each segment starts
    on the crack): the node is left with no neighbour, a one-node fragment (measured in
    ``scenes/bubble_gum.toml``: the site's node, 28 visible pairs, was the chip that fell
    from the tear). Off it, the node keeps the pairs on its own side; a tenth of a spacing
    keeps the crack where the stress (or a weak plane of a texture) put it."""
    nodes, nbr = world.nodes, world.neighborhood
    X = nodes.rest_position
    side = np.empty(len(rows))
    for k, i in enumerate(rows):
        a, b = nbr.offsets[i], nbr.offsets[i + 1]
        w = nbr.transparency_weight[a:b]
        side[k] = np.sum(w * ((X[nbr.indices[a:b]] - X[i]) @ normal[k]))
    sign = np.where(side < 0.0, -1.0, 1.0)
    return X[rows] + (OFF_NODE * sign * nodes.spacing[rows])[:, None] * normal


def find_sites(world, rng: np.random.Generator, samples: int) -> list[Site]:
    """Where new cracks start this step (strongest first, at most MAX_NEW_PER_STEP): nodes
    and random samples where λ₁ exceeds the (textured) threshold, and points of painted
    curves where the stress across the curve exceeds the curve's threshold."""
    nodes = world.nodes
    S = fracture_stress(world)
    threshold = nodes.threshold
    points, normals, lams, owners, limits, curves = [], [], [], [], [], []

    def add(p, v, lam, owner, limit, curve):
        for out, value in zip((points, normals, lams, owners, limits, curves),
                              (p, v, lam, owner, limit, curve), strict=True):
            out.append(value)

    bound = _bound(S)
    rows = np.flatnonzero(bound > threshold)
    if len(rows):
        # a node's own stress is noisy where the sampling is one-sided (edges, corners): it
        # starts a crack only if the stress averaged over the nodes it sees agrees (§3.2)
        smoothed, _ = sample_stress(world.rest_tree, world.neighborhood, nodes.rest_position,
                                    nodes.support_radius, S, nodes.rest_position[rows], rows)
        lam, v = principal_stress(smoothed)
        over = lam > threshold[rows]
        add(_off_node(world, rows[over], v[over]), v[over], lam[over], rows[over],
            threshold[rows[over]], np.full(int(over.sum()), -1))
    # a sample's stress is a weighted mean of node stresses, and λ_max is convex: samples
    # can only exceed a threshold somewhere if some node's stress bound does
    finite = threshold[np.isfinite(threshold)]
    hot = len(finite) and bound.max(initial=0.0) > finite.min()
    if samples > 0 and hot:
        probe = _random_points(world, rng, samples)
        stress, owner = sample_stress(world.rest_tree, world.neighborhood, nodes.rest_position,
                                      nodes.support_radius, S, probe)
        ok = owner >= 0
        probe, stress, owner = probe[ok], stress[ok], owner[ok]
        if len(owner):
            lam, v = principal_stress(stress)
            # the texture at the sample itself; inf where its node may not start a crack
            limit = np.where(np.isfinite(threshold[owner]),
                             threshold_at(world.model, probe, nodes.body[owner],
                                          nodes.material[owner]), np.inf)
            over = lam > limit
            add(probe[over], v[over], lam[over], owner[over], limit[over],
                np.full(int(over.sum()), -1))
    painted = world.model.control.painted if world.model.control is not None else None
    if painted is not None:
        found = painted_candidates(world, painted, S)
        if found is not None:
            add(*found)
    if not points or sum(len(p) for p in points) == 0:
        return []
    points, normals = np.concatenate(points), np.concatenate(normals)
    lams, owners = np.concatenate(lams), np.concatenate(owners)
    limits, curves = np.concatenate(limits), np.concatenate(curves)
    ratio = lams / limits
    h = nodes.support_radius[owners]
    keep = np.ones(len(points), bool)
    crack_nodes = [f.nodes for f in world.fronts]
    if crack_nodes:
        distance, _ = cKDTree(np.concatenate(crack_nodes)).query(points)
        # painted candidates: only the fronts of their own curve own the growth along it
        keep &= (distance > EXCLUSION * h) | (curves >= 0)
        rows = np.flatnonzero(curves >= 0)
        if len(rows):
            keep[rows] &= ~_owned(world, points[rows], curves[rows], EXCLUSION * h[rows])
    sites: list[Site] = []
    # painted sites first (strongest first), then the stress-driven ones: a painted crack is
    # the user's, and a stress-driven crack started beside it first would cross its path
    for i in np.lexsort((-ratio, curves < 0)):
        if not keep[i]:
            continue
        sites.append(Site(points[i], normals[i], float(lams[i]), int(owners[i]),
                          int(curves[i])))
        if len(sites) == MAX_NEW_PER_STEP:
            break
        keep &= np.linalg.norm(points - points[i], axis=1) > EXCLUSION * np.maximum(h, h[i])
    return sites


def painted_candidates(world, painted, S: np.ndarray):
    """Painted-curve points where the stress across the curve, σ_mm = mᵀ S m (m the normal
    of the plane through the curve's tangent and the inward normal), exceeds the curve's
    threshold; not near a grip, nor within PAINTED_GAP surfel spacings of a crack's surface
    (cut already, or too near a face for a new crack's circle). Returns the columns of
    ``find_sites``'s candidates, or None."""
    nodes = world.nodes
    # the points surely near a crack already (within the smallest gap of any body: the
    # crack surfaces only grow) are out before any stress is read; once the painted paths
    # are cut, that is all of them
    candidate = ~painted.blocked & ~_near_cracks(
        world, painted, np.arange(painted.count),
        np.full(painted.count, PAINTED_GAP * float(np.min(world.model.crack_spacing))))
    if not candidate.any():
        return None
    limit = painted.threshold[painted.curve]
    bound = _bound(S)
    # σ_mm of a weighted mean of node stresses is at most the largest node bound nearby
    near_max = np.zeros(painted.count)
    inside = painted.indices < nodes.count
    filled = np.diff(painted.offsets) > 0
    if filled.any():  # a segmented max over the CSR rows (their empty rows stay 0)
        values = np.where(inside, bound[np.where(inside, painted.indices, 0)], 0.0)
        near_max[filled] = np.maximum(
            np.maximum.reduceat(values, painted.offsets[:-1][filled]), 0.0)
    rows = np.flatnonzero((near_max > limit) & candidate)
    if len(rows) == 0:
        return None
    stress, anchor = sample_stress(world.rest_tree, world.neighborhood, nodes.rest_position,
                                   nodes.support_radius, S, painted.point[rows])
    m = painted.normal[rows]
    t = np.stack([m[:, 0] ** 2, m[:, 1] ** 2, m[:, 2] ** 2, m[:, 1] * m[:, 2],
                  m[:, 0] * m[:, 2], m[:, 0] * m[:, 1]], axis=1)
    sigma = (stress[:, :3] * t[:, :3]).sum(1) + 2 * (stress[:, 3:] * t[:, 3:]).sum(1)
    over = (anchor >= 0) & (sigma > limit[rows])
    rows, sigma, anchor = rows[over], sigma[over], anchor[over]
    if len(rows):
        gap = PAINTED_GAP * world.model.crack_spacing[nodes.body[anchor]]
        near = _near_cracks(world, painted, rows, gap)
        rows, sigma, anchor = rows[~near], sigma[~near], anchor[~near]
    if len(rows) == 0:
        return None
    return (painted.point[rows], painted.normal[rows], sigma, anchor, limit[rows],
            painted.curve[rows])


@dataclass
class _Exclusion:
    """Per painted point the distance to the nearest crack-triangle vertex found so far,
    within ``reach`` (inf: none that near; the crack surfaces only grow, so it only
    shrinks), and how many triangles of each crack were measured, at re-reference number
    ``version``."""

    distance: np.ndarray
    reach: float
    tested: list[int]
    version: int


def _near_cracks(world, painted, rows: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(len(rows),) bool: painted points ``rows`` with a crack triangle's vertex within
    ``radius`` (at most PAINTED_GAP of the largest surfel spacing). Every painted point is
    measured against the triangles added since the last call only."""
    state = world.painted_exclusion
    reach = PAINTED_GAP * float(np.max(world.model.crack_spacing))
    if state is None or state.version != world.rereferences or state.reach < reach:
        state = world.painted_exclusion = _Exclusion(np.full(painted.count, np.inf), reach,
                                                     [], world.rereferences)
    surfaces = world.crack_surfaces
    state.tested += [0] * (len(surfaces) - len(state.tested))
    new = [s.triangles[state.tested[c]:] for c, s in enumerate(surfaces)]
    state.tested = [len(s.triangles) for s in surfaces]
    if sum(len(t) for t in new):
        # the triangles whose bounding spheres come within reach hold every vertex that near
        cracks = CrackSet([CrackSurface(np.concatenate(new))])
        offsets, cand, _ = cracks.candidates(painted.point, state.reach)
        owner = np.repeat(np.arange(painted.count), np.diff(offsets))
        gap = np.linalg.norm(cracks.triangles[cand] - painted.point[owner, None],
                             axis=2).min(axis=1)
        np.minimum.at(state.distance, owner, gap)
    return state.distance[rows] <= radius


OWNER_PROBES = 8
"""How many of the nearest crack nodes of its own curve ``_owned`` tests a painted point
against."""


OWNER_CHUNK = 256
"""Segments per crack-crossing query in ``_owned`` (each has the triangles within its length
as candidates: the chunks bound the memory)."""


def _owned(world, points: np.ndarray, curves: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(m,) bool: painted points (m, 3) of curves ``curves`` (m,) that a front of a crack on
    the same curve may still reach: one of its OWNER_PROBES nearest crack nodes on that
    curve lies within ``radius`` (m,) and sees the point, no crack surface between them
    (the segment is tested up to a quarter surfel spacing short of the node, which lies on
    its own face's edge). The end nodes that ride on another crack (where the front ended
    on it) own nothing: they lie on that crack and would see across it."""
    settings = world.crack_settings
    nodes, curve = [], []
    for f in world.fronts:
        c = settings[f.crack].curve if f.crack in settings else -1
        if c < 0:
            continue
        free = np.ones(f.count, bool)
        if not f.closed:
            free[[0, -1]] = f.ends < 0
        nodes.append(f.nodes[free])
        curve.append(np.full(int(free.sum()), c))
    out = np.zeros(len(points), bool)
    if not nodes:
        return out
    nodes, curve = np.concatenate(nodes), np.concatenate(curve)
    if world.crack_set is None:  # (as ``stage.all_cracks``)
        world.crack_set = CrackIndex()
    cracks = world.crack_set.sync(world.crack_surfaces)
    short = 0.25 * float(np.min(world.model.crack_spacing))
    probe = np.full((len(points), OWNER_PROBES), -1, np.int64)  # per point, nearest first
    for c in np.unique(curves):
        mine, theirs = np.flatnonzero(curves == c), np.flatnonzero(curve == c)
        if len(theirs) == 0:
            continue
        k = min(OWNER_PROBES, len(theirs))
        distance, index = cKDTree(nodes[theirs]).query(points[mine], k=k)
        distance, index = distance.reshape(len(mine), k), index.reshape(len(mine), k)
        probe[mine, :k] = np.where(distance <= radius[mine, None], theirs[index], -1)
    # the nearest node first, the others only where it does not see (fewer segments)
    for ranks in (slice(0, 1), slice(1, OWNER_PROBES)):
        cand = np.where(out[:, None], -1, probe[:, ranks])
        p, rank = np.nonzero(cand >= 0)
        if len(p) == 0:
            continue
        start, end = points[p], nodes[cand[p, rank]]
        along = end - start
        length = np.linalg.norm(along, axis=1, keepdims=True)
        end = end - np.minimum(short, 0.5 * length) * np.divide(along, length,
                                                               out=np.zeros_like(along),
                                                               where=length > 0)
        for a in range(0, len(p), OWNER_CHUNK):  # long segments have many candidates
            rows = slice(a, a + OWNER_CHUNK)
            t, _, _ = crack_crossings(cracks, start[rows], end[rows],
                                      np.full(len(start[rows]), -1))
            out[p[rows][~np.isfinite(t)]] = True
    return out


def _random_points(world, rng: np.random.Generator, count: int) -> np.ndarray:
    """Half on the boundary (random boundary surfels), half inside (random nodes jittered
    within their cell), of bodies that can fracture."""
    nodes, surfels = world.nodes, world.surfels
    breakable = np.isfinite(nodes.threshold)
    body_ok = np.zeros(len(world.model.bodies), bool)
    body_ok[nodes.body[breakable]] = True
    boundary = np.flatnonzero((surfels.kind[: world.boundary_surfels] == 0)
                              & body_ok[surfels.body[: world.boundary_surfels]])
    interior = np.flatnonzero(breakable)
    out = []
    if len(boundary):
        pick = rng.choice(boundary, size=count - count // 2)
        out.append(surfels.rest_position[pick])
    if len(interior):
        pick = rng.choice(interior, size=count // 2)
        jitter = (rng.random((len(pick), 3)) - 0.5) * nodes.spacing[pick, None]
        out.append(nodes.rest_position[pick] + jitter)
    return np.concatenate(out) if out else np.zeros((0, 3))


def new_front(site: Site, crack: int, radius: float, geometry, count: int = 3) -> CrackFront:
    """The crack nodes of a new crack at ``site`` (three, §3.2, unless ``count`` says more):
    a circle of ``radius`` [m] in the plane normal to the principal direction; within
    ``radius`` of the boundary, one node points straight into the material."""
    n = site.normal / np.linalg.norm(site.normal)
    depth = -float(geometry.signed_distance(site.point[None])[0])
    a = None
    if depth < radius:
        inward = -boundary_gradient(geometry, site.point[None], 1e-3 * radius)[0]
        inward -= np.dot(inward, n) * n
        if np.linalg.norm(inward) > 1e-6:
            a = inward / np.linalg.norm(inward)
    if a is None:
        a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
    b = np.cross(n, a)
    angles = 2 * np.pi * np.arange(count) / count
    ring = site.point + radius * (np.cos(angles)[:, None] * a + np.sin(angles)[:, None] * b)
    front = CrackFront(ring, closed=True, crack=crack)
    front.travel[:] = np.inf  # every node emits its surfel pair at once
    if site.painted >= 0:  # a painted crack starts out radially, in its curve's plane (§5)
        front.direction = (ring - site.point) / radius
    return front
