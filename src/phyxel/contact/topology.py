"""The parts of a simulation and their surfaces, as the contact stage sees them.

Parts are the connected components of the node graph over pairs with ω' > 0 (DESIGN.md
"Fragments"): other bodies, and the fragments a crack cut off. A node near the surface of
its part knows that surface locally as up to three planes (a face, an edge, a corner): the
rest-space tangent planes of its nearby surfels, boundary or fracture ones, and of the
closest point on the crack triangles that cut its pairs, with their depth below it. Two
parts touch where these surfaces meet, so the node-level gap of ``_kernels.pair_contacts``
is exact for flat faces whatever the sampling jitter.

Components change only when a pair is cut to ω' = 0 or nodes are added (resampling), so they
are cached under a cheap key (node, pair, surfel and crack-triangle counts) and recomputed
only when it changed and the parts did too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from phyxel.contact import _kernels
from phyxel.contact.surfel_grid import surfel_planes
from phyxel.fracture.stage import all_cracks
from phyxel.fracture.surface import CrackSet
from phyxel.integrate._kernels import RIGID
from phyxel.mls.embedding import node_grid, nodes_near

__all__ = ["Topology", "component_labels", "current_topology", "force_topology",
           "fragment_labels"]


def component_labels(neighborhood, count: int) -> tuple[int, np.ndarray]:
    """Number of parts and the (n,) int32 part label of every node (connected components
    of the node graph over pairs with ω' > 0, numbered in order of their lowest node)."""
    labels = np.zeros(count, np.int32)
    parts = _kernels.live_components(neighborhood.offsets, neighborhood.indices,
                                     neighborhood.transparency_weight, labels)
    return int(parts), labels


@dataclass
class Topology:
    """The parts and their surface nodes (derived data; rebuilt when the parts change).

    labels : (n,) int32 part of each node; part_count : number of parts
    depth : (n, PLANES) float64 depths of the node's surface planes below it [m] (inf: none)
    rest_normal : (n, PLANES, 3) float64 their unit outward rest normals
    candidates : (m,) int64 the nodes within one spacing of their surface (contact nodes);
    candidate_labels : (m,) int32 their parts
    rigid_offsets, rigid_members : CSR of the rigid fragments' nodes (paper §6)
    motion : (n,) int32 ``nodes.constraint`` with RIGID at the rigid fragments' nodes
    tolerance : (n,) float64 penetration [m] each node's part was born with (see
    ``_kernels.pair_contacts``): 0 for the bodies, NaN (measured at the next contact
    search) for the nodes of parts a crack or resampling has just made
    origin : (n,) int32 each node's part before the last change of the parts (−1: none,
    e.g. a node just added): the birth tolerance is only measured between former siblings
    """

    key: tuple
    cut_pairs: int
    labels: np.ndarray
    part_count: int
    depth: np.ndarray | None = None
    rest_normal: np.ndarray | None = None
    candidates: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    candidate_labels: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    rigid_offsets: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))
    rigid_members: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    motion: np.ndarray | None = None
    cut_mask: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    tolerance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    unmeasured: bool = False
    rereferences: int = -1
    """``world.rereferences`` when the planes were computed (rest space moved since: redo)."""
    triangles: list = field(default_factory=list)
    """Each crack's triangle count when the planes were last brought up to date."""
    crack_point: np.ndarray | None = None
    """(n, 3) the closest point on every crack triangle whose bounding sphere comes within
    the node's spacing, and crack_distance (n,) its distance (inf: none). Kept as the
    cracks grow, from their new triangles only: a crack only gains triangles, so the
    closest point only comes nearer (Fig. 11 at frame 16 has 250k, 2–4k of them in reach
    of a node near its centre, and asking all of them for the ~100 nodes near a step's new
    ones was 30% of the step)."""
    crack_distance: np.ndarray | None = None

    @property
    def rigid_count(self) -> int:
        return len(self.rigid_offsets) - 1


def _key(world) -> tuple:
    triangles = sum(len(s.triangles) for s in world.crack_surfaces)
    return (world.nodes.count, world.neighborhood.pair_count, world.surfels.count,
            len(world.crack_surfaces), triangles)


def current_topology(world) -> Topology:
    """The world's parts, recomputed if a crack or resampling changed them."""
    state = world.contact
    key = _key(world)
    if state is not None and state.topology.key == key:
        return state.topology
    if state is None:
        from phyxel.contact.stage import ContactState

        state = world.contact = ContactState()
    cut = int(np.count_nonzero(world.neighborhood.transparency_weight <= 0.0))
    old = state.topology
    if (old is not None and old.cut_pairs == cut and len(old.labels) == world.nodes.count
            and (old.depth is None or old.key[2] == world.surfels.count)):
        old.key = key
        return old
    if old is not None and len(old.labels) == world.nodes.count:
        parts, labels = component_labels(world.neighborhood, world.nodes.count)
        if parts == old.part_count and np.array_equal(labels, old.labels):
            # the same parts: only the surfaces near this step's cracks changed
            _refresh_planes(world, old, state)
            old.key, old.cut_pairs = key, cut
            return old
    state.topology = _build(world, key, cut, state, old)
    return state.topology


def fragment_labels(world) -> np.ndarray:
    """(n,) int32 part labels of the current state, without touching the cached parts
    (the contact stage owns when they change, see :func:`force_topology`)."""
    state = world.contact
    if state is not None and state.topology is not None and state.topology.key == _key(world):
        return state.topology.labels.copy()
    return component_labels(world.neighborhood, world.nodes.count)[1]


def force_topology(world) -> Topology:
    """The parts as they were when the forces were last evaluated (the contact stage
    refreshes them just before): the leap-frog kicks with those forces must treat the same
    nodes as rigid, or the internal forces of a piece cut off since would be dropped from
    one side only. Nodes added since (resampling) count as free."""
    state = world.contact
    if state is None or state.topology is None:
        return current_topology(world)
    top = state.topology
    n = world.nodes.count
    if len(top.motion) != n:
        grown = world.nodes.constraint.copy()
        m = min(len(top.motion), n)
        grown[:m] = top.motion[:m]
        top.motion = grown
    return top


def _born_tolerance(old: Topology | None, labels: np.ndarray, parts: int) -> np.ndarray:
    """(n,) tolerance of the new parts (``_kernels.pair_contacts``): 0 at the first build
    (the bodies as placed), kept for the nodes of a part that existed before (the same
    nodes under one old label), NaN for the others (a crack or resampling made their
    part)."""
    n = len(labels)
    if old is None:
        return np.zeros(n)
    m = min(len(old.labels), n)
    tolerance = np.full(n, np.nan)
    if len(old.tolerance) >= m:
        tolerance[:m] = old.tolerance[:m]
    old_labels = old.labels[:m]
    old_of_new = np.full(parts, -1)
    present, first = np.unique(labels[:m], return_index=True)
    old_of_new[present] = old_labels[first]
    mixed = np.bincount(labels[:m], weights=(old_labels != old_of_new[labels[:m]]),
                        minlength=parts) > 0
    size_new = np.bincount(labels, minlength=parts)
    size_old = np.bincount(old_labels, minlength=old.part_count)
    same = (old_of_new >= 0) & ~mixed & (size_old[np.maximum(old_of_new, 0)] == size_new)
    tolerance[~same[labels]] = np.nan
    return tolerance


def _origin(old: Topology | None, n: int) -> np.ndarray:
    """(n,) int32 the part of each node before this change of the parts (−1: none)."""
    origin = np.full(n, -1, np.int32)
    if old is not None:
        m = min(len(old.labels), n)
        origin[:m] = old.labels[:m]
    return origin


def _build(world, key: tuple, cut: int, state, old: Topology | None = None) -> Topology:
    nodes = world.nodes
    parts, labels = component_labels(world.neighborhood, nodes.count)
    nodes.fragment[:] = labels
    top = Topology(key=key, cut_pairs=cut, labels=labels, part_count=parts,
                   triangles=_triangle_counts(world),
                   cut_mask=world.neighborhood.transparency_weight <= 0.0)
    settings = world.model
    top.rereferences = world.rereferences
    if parts > 1 or settings.self_contact:
        if (old is not None and old.depth is not None and len(old.labels) == nodes.count
                and old.rereferences == world.rereferences
                and old.key[2] <= world.surfels.count):
            # the planes are geometry, not parts: only those near this change are redone
            top.depth, top.rest_normal = old.depth, old.rest_normal
            top.crack_point, top.crack_distance = old.crack_point, old.crack_distance
            _replane(world, old, top.depth, top.rest_normal)
        else:
            top.crack_point, top.crack_distance = _closest_crack_points(world)
            top.depth, top.rest_normal = _surface_planes(world, top.crack_point,
                                                         top.crack_distance)
        _set_candidates(top, nodes)
    top.tolerance = _born_tolerance(old, labels, parts)
    top.origin = _origin(old, nodes.count)
    top.unmeasured = bool(np.isnan(top.tolerance).any())
    top.motion = nodes.constraint
    if settings.rigid_fragment_nodes > 0:
        _rigid_fragments(top, nodes, settings.rigid_fragment_nodes)
    state.allocate(len(top.candidates))
    return top


def _set_candidates(top: Topology, nodes) -> None:
    """The contact nodes: within one spacing of their part's surface, in a part of more than
    one node. A node cut out alone (dust) has no volume of its own: its planes come from the
    crack triangles around it, which need not bound it, and the pieces around it would read
    it as deep inside them; it still meets the obstacles."""
    sizes = np.bincount(top.labels, minlength=top.part_count)
    near = (top.depth.min(axis=1) < nodes.spacing) & (sizes[top.labels] > 1)
    top.candidates = np.flatnonzero(near).astype(np.int64)
    top.candidate_labels = top.labels[top.candidates]


SURFEL_SEARCH = 1.5
"""Surfels within this many node spacings of a node bound its local surface."""


def _closest_crack_points(world) -> tuple[np.ndarray, np.ndarray]:
    """Per node, the closest point (n, 3) on the crack triangles whose bounding sphere comes
    within its spacing, over every crack, and its distance (n,) (inf: none)
    (``Topology.crack_point``)."""
    nodes = world.nodes
    if world.crack_surfaces:
        cracks = all_cracks(world)
        if len(cracks):
            _, point, distance = cracks.closest(nodes.rest_position, nodes.spacing)
            return point, distance
    return np.zeros((nodes.count, 3)), np.full(nodes.count, np.inf)


def _nearer_crack_points(world, rows: np.ndarray, triangles: np.ndarray, point: np.ndarray,
                         distance: np.ndarray) -> None:
    """Bring the closest crack points of the nodes ``rows`` up to date (in place) with the
    new ``triangles`` (t, 3, 3): a crack only gains triangles, so only nearer ones count."""
    if len(rows) and len(triangles):
        cracks = CrackSet([], triangles, np.zeros(len(triangles), np.int32))
        _, near, gap = cracks.closest(world.nodes.rest_position[rows],
                                      world.nodes.spacing[rows])
        nearer = gap < distance[rows]
        point[rows[nearer]], distance[rows[nearer]] = near[nearer], gap[nearer]


def _surface_planes(world, crack_point: np.ndarray, crack_distance: np.ndarray,
                    rows: np.ndarray | None = None, depth: np.ndarray | None = None,
                    normal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per node: the depths (n, PLANES) and outward rest normals (n, PLANES, 3) of its
    surface planes, from the surfels of its body within SURFEL_SEARCH spacings and, for a
    node with a cut pair, the closest crack point (``crack_point``, ``crack_distance``:
    ``_closest_crack_points``). With ``rows`` (node indices), only those rows of ``depth``
    and ``normal`` are recomputed."""
    nodes, surfels = world.nodes, world.surfels
    n = nodes.count
    if rows is None:
        rows = np.arange(n)
        depth = np.full((n, _kernels.PLANES), np.inf)
        normal = np.zeros((n, _kernels.PLANES, 3))
    depth[rows], normal[rows] = np.inf, 0.0
    if surfels.count:  # from the surfels of the node's body within its search radius
        surfel_planes(world, rows, SURFEL_SEARCH * nodes.spacing[rows], _kernels.PLANES,
                      _kernels.PLANE_COSINE, normal, depth)
    nbr = world.neighborhood
    cut = nbr.transparency_weight <= 0.0
    if cut.any() and world.crack_surfaces:
        touched = np.zeros(n, bool)
        touched[nbr.sources()[cut]] = True
        touched[nbr.indices[cut]] = True
        near = rows[touched[rows]]
        _kernels.add_crack_planes(nodes.rest_position, near.astype(np.int64),
                                  np.ascontiguousarray(crack_point[near]),
                                  np.ascontiguousarray(crack_distance[near]), nodes.spacing,
                                  normal, depth)
    return depth, normal


def _replane(world, top: Topology, depth: np.ndarray, normal: np.ndarray) -> bool:
    """Recompute in ``depth`` and ``normal`` the planes of the nodes near the surfels added
    and the pairs cut since ``top`` was current (their surfaces changed). Returns whether
    any node's were."""
    nodes, nbr = world.nodes, world.neighborhood
    cut = nbr.transparency_weight <= 0.0
    dirty = np.zeros(nodes.count, bool)
    fresh = cut & ~top.cut_mask if len(top.cut_mask) == len(cut) else cut
    dirty[nbr.sources()[fresh]] = True
    dirty[nbr.indices[fresh]] = True
    new_surfels = world.surfels.rest_position[top.key[2]:]
    new_triangles = _new_triangles(world, top.triangles)
    near_triangles = np.zeros(nodes.count, bool)
    if len(new_surfels) or len(new_triangles):
        reach = SURFEL_SEARCH * float(nodes.spacing.max())
        centres = new_triangles.mean(axis=1)
        # a crack that grows past a node whose pairs it (or another crack) had cut already
        # gives the node a nearer crack plane with no new cut and maybe no surfel in reach
        radius = float(np.linalg.norm(new_triangles - centres[:, None], axis=2).max(initial=0.0))
        beyond = float(nodes.spacing.max()) + radius
        grid = node_grid(nodes.rest_position, max(reach, beyond))  # one grid for both
        # within the largest reach first, then within each node's own: its planes come from
        # the surfels within SURFEL_SEARCH of its spacing and the crack triangles nearer than
        # its spacing (_surface_planes), and the spacing grows inwards (in the twisted bar
        # of Fig. 11, the largest reach marked 650 of 2,456 nodes a step)
        dirty |= _within_own_reach(nodes.rest_position, new_surfels, SURFEL_SEARCH * nodes.spacing,
                                   nodes_near(nodes.rest_position, new_surfels, reach,
                                              grid=grid)[0])
        near_triangles = _within_own_reach(nodes.rest_position, centres,
                                           nodes.spacing + radius,
                                           nodes_near(nodes.rest_position, centres, beyond,
                                                      grid=grid)[0])
        dirty |= near_triangles
    _nearer_crack_points(world, np.flatnonzero(near_triangles), new_triangles,
                         top.crack_point, top.crack_distance)
    rows = np.flatnonzero(dirty)
    if len(rows) == 0:
        return False
    _surface_planes(world, top.crack_point, top.crack_distance, rows, depth, normal)
    return True


def _within_own_reach(X: np.ndarray, points: np.ndarray, reach: np.ndarray,
                      candidates: np.ndarray) -> np.ndarray:
    """(n,) bool: the nodes among ``candidates`` (n,) bool whose nearest of ``points``
    (m, 3) lies within their own ``reach`` (n,) [m]."""
    rows = np.flatnonzero(candidates)
    out = np.zeros(len(X), bool)
    if len(rows) and len(points):
        distance, _ = cKDTree(points).query(X[rows])
        out[rows[distance <= reach[rows]]] = True
    return out


def _triangle_counts(world) -> list[int]:
    return [len(surface.triangles) for surface in world.crack_surfaces]


def _new_triangles(world, counts: list[int]) -> np.ndarray:
    """(t, 3, 3) the crack triangles added since each crack had ``counts`` (a crack that
    lost triangles to a merge counts wholly as new, and so does the crack it joined)."""
    surfaces = world.crack_surfaces
    merged = any(len(s.triangles) < c for s, c in zip(surfaces, counts, strict=False))
    parts = [s.triangles if merged or c >= len(counts) else s.triangles[counts[c]:]
             for c, s in enumerate(surfaces)]
    return np.concatenate(parts or [np.zeros((0, 3, 3))]).reshape(-1, 3, 3)


def _refresh_planes(world, top: Topology, state) -> None:
    """The parts did not change, but cracks grew: recompute the planes that changed."""
    if top.depth is not None and _replane(world, top, top.depth, top.rest_normal):
        _set_candidates(top, world.nodes)
        state.allocate(len(top.candidates))
    top.cut_mask = world.neighborhood.transparency_weight <= 0.0
    top.triangles = _triangle_counts(world)


def _rigid_fragments(top: Topology, nodes, limit: int) -> None:
    """Parts with fewer than ``limit`` nodes and no constrained node move rigidly."""
    sizes = np.bincount(top.labels, minlength=top.part_count)
    held = np.bincount(top.labels, weights=(nodes.constraint >= 0).astype(float),
                       minlength=top.part_count)
    rigid_parts = np.flatnonzero((sizes < limit) & (held == 0))
    if len(rigid_parts) == 0:
        return
    rigid = np.isin(top.labels, rigid_parts)
    members = np.flatnonzero(rigid)
    members = members[np.argsort(top.labels[members], kind="stable")]
    counts = sizes[rigid_parts]
    top.rigid_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    top.rigid_members = members.astype(np.int64)
    top.motion = np.where(rigid, RIGID, nodes.constraint).astype(np.int32)
    nodes.threshold[rigid] = np.inf  # a rigid piece does not crack further
