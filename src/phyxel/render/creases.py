"""Sharp creases: surfels clipped against the tangent plane of the sheet they meet.

Pauly et al. 2005 (§3.1, Fig. 9) represent sharp creases implicitly, as the intersection of
surface sheets, and resolve them at render time with the CSG splat clipping of Wicke et al.
2004: a surfel that reaches across a crease is cut by the local tangent plane of the other
sheet. Here, for each surfel i of sheet s and each sheet t that creases with s:

1. the nearest surfel j of t within ``SEARCH × r_i`` (the reach of a grown disc) gives the
   plane (P_j, n_j) of t;
2. the kept side is the inside of the solid: behind n_j at a convex crease, in front of it at a
   concave one. Where a fracture face meets another sheet the crease is always convex: the
   crack cuts the solid, locally a half-space, into two wedges of less than 180° each. Between
   boundary sheets the sign of (n_i − n_j)·(P_j − P_i) tells (negative when convex): both
   surfels lie on their own sheet, on its side of the crease. That test must not be used for
   a fracture surfel: its centre is a crack node, on or just beyond the outer surface, and the
   nearest surfel of the outer sheet may lie across the crack, which flips the sign and keeps
   the half of the disc outside the solid (grown to its largest radius below: a "flap");
3. in i's own disc coordinates (x = P_i + a T_u + b T_v, |T_u| = |T_v| = r_i) the plane is the
   line α a + β b ≤ γ with α = m·T_u, β = m·T_v, γ = m·(P_j − P_i), normalised to α² + β² = 1.

Clipping also removes the overlap across the crease that blue noise relies on to cover the
surface near it (sampling ignores sheets), which would leave slivers open along the edge. So a
clipped surfel's radius grows to cover its Voronoi cell among the surfels of its own sheet, cut
at the crease lines (:func:`phyxel.render._kernels.crease_reach`): the disc then reaches the
crease, and the line trims what lies beyond it.

A crease joins its two sheets both ways (a fracture sheet lists the outer sheets it meets):
an outer surfel near a crack is clipped by the crack's face too, so the outer surface ends
where the face begins instead of overhanging the opened gap. Of a crack's two coincident faces
(opposite normals, each pointing out of the piece it moves with) it meets the one whose plane
its centre lies behind, and its Voronoi cell ignores its own sheet's surfels across the line.

At most ``MAX_LINES`` (2) sheets clip one surfel, the nearest ones (for an outer surfel its
outer creases before any crack's): enough for the edges and corners of boxes, and for a
fracture face meeting the boundary.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.render import _kernels
from phyxel.state import SHEET_FRACTURE

__all__ = ["MAX_LINES", "NO_LINE", "crease_clip_lines"]

MAX_LINES = 2
"""Crease lines stored per surfel."""

NO_LINE = (0.0, 0.0, 1.0)
"""An unused line: 0·a + 0·b ≤ 1 holds on the whole disc."""

NEIGHBORS = 16
"""Nearest surfels of its own sheet that bound a clipped surfel's Voronoi cell."""

NEAREST_QUERIES = 200_000
"""Up to this many (surfel, target sheet) queries, a sheet asks each target sheet for its
nearest surfel (``_crease_pairs``); above, it finds all pairs in reach at once."""

MARGIN = 1.05
"""Reach margin of the grown radius (as in :mod:`phyxel.sampling.surface`)."""

MAX_GROWTH = 3.0
"""A clipped surfel's radius grows at most by this factor."""

SEARCH = MARGIN * MAX_GROWTH
"""Surfels of a creasing sheet are looked for within this × the surfel radius: as far as a
grown disc may reach, since a sheet whose plane it crosses must clip it. (At 2.5 a fracture
splat clipped by the top face of a box grew past a side face 2.5–3 radii away that it had not
looked for, and stuck out of the corner; its plane within 2.95 radii, as 5% of a radius out
needs, has its nearest surfel within √(2.95² + 1) < 3.15 radii when sheets are covered to a
radius.)"""


def crease_clip_lines(position: np.ndarray, normal: np.ndarray, radius: np.ndarray,
                      sheet: np.ndarray, creases: dict[int, tuple[int, ...]],
                      kind: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Radius scale (k,) float64 (≥ 1) and crease lines (k, MAX_LINES, 3) float64 of k rest
    surfels, in the disc coordinates of the scaled axes.

    position : (k, 3) float64 [m]; normal : (k, 3) float64, unit; radius : (k,) float64 [m]
    sheet : (k,) int32; creases : sheet -> sheets it meets at a sharp crease
    kind : (k,) int, ``SHEET_FRACTURE`` for fracture surfels (their creases are convex);
    None: all boundary surfels
    """
    from phyxel.render.splat_frame import tangent_axes

    k = len(position)
    lines = np.tile(np.asarray(NO_LINE), (k, MAX_LINES, 1))
    scale = np.ones(k)
    # a crease joins two sheets both ways: fracture sheets list the outer sheets they meet
    pairs = sorted({p for s, ts in creases.items() for t in ts for p in ((s, t), (t, s))})
    if k < 2 or not pairs:
        return scale, lines
    position = np.ascontiguousarray(position, np.float64)
    normal = np.ascontiguousarray(normal, np.float64)
    fracture = None if kind is None else np.asarray(kind) == SHEET_FRACTURE
    fracture_sheets = frozenset() if fracture is None else frozenset(
        np.unique(sheet[fracture]).tolist())
    i, j, distance = _crease_pairs(position, SEARCH * radius, sheet, pairs, fracture_sheets)
    span = max(max(max(p) for p in pairs), int(sheet.max())) + 1
    code = np.unique([s * span + t for s, t in pairs])
    keep = (distance < SEARCH * radius[i]) & np.isin(sheet[i].astype(np.int64) * span
                                                     + sheet[j], code)
    if fracture is not None:
        # of a crack's two coincident faces, an outer surfel meets the one of its own piece:
        # the face its centre lies behind
        across = (fracture[j] & ~fracture[i]
                  & (np.einsum("ka,ka->k", position[i] - position[j], normal[j]) >= 0.0))
        keep &= ~across
    i, j, distance = i[keep], j[keep], distance[keep]
    if len(i) == 0:
        return scale, lines
    # the nearest surfel of each creasing sheet, then the MAX_LINES nearest sheets
    order = np.lexsort((distance, sheet[j], i))
    i, j, distance = i[order], j[order], distance[order]
    first = np.ones(len(i), bool)
    first[1:] = (i[1:] != i[:-1]) | (sheet[j][1:] != sheet[j][:-1])
    i, j, distance = i[first], j[first], distance[first]
    # an outer surfel keeps its own creases first: past a box edge it would stick out of the
    # solid, past a crack's face it only overhangs the gap
    later = np.zeros(len(i), bool) if kind is None else fracture[j] & ~fracture[i]
    order = np.lexsort((distance, later, i))
    i, j = i[order], j[order]
    rank = np.arange(len(i)) - np.searchsorted(i, i)
    use = rank < MAX_LINES
    i, j, rank = i[use], j[use], rank[use]

    e1, e2 = tangent_axes(normal)
    offset = position[j] - position[i]
    convex = np.einsum("ka,ka->k", normal[i] - normal[j], offset) < 0.0
    if fracture is not None:
        convex |= fracture[i] | fracture[j]
    m = np.where(convex[:, None], normal[j], -normal[j])
    alpha = np.einsum("ka,ka->k", m, e1[i]) * radius[i]
    beta = np.einsum("ka,ka->k", m, e2[i]) * radius[i]
    gamma = np.einsum("ka,ka->k", m, offset)
    length = np.hypot(alpha, beta)
    cuts = length > 1e-6 * radius[i]
    i, rank = i[cuts], rank[cuts]
    line = np.stack([alpha[cuts], beta[cuts], gamma[cuts]], axis=1) / length[cuts, None]
    lines[i, rank] = line

    clipped = np.unique(i)
    neighbors = _same_sheet_neighbors(position, sheet, clipped, NEIGHBORS)
    reach = np.empty(len(clipped))
    _kernels.crease_reach(clipped, neighbors, position, e1, e2, radius, sheet, lines,
                          MAX_GROWTH, reach)
    scale[clipped] = np.clip(MARGIN * reach / radius[clipped], 1.0, MAX_GROWTH)
    lines[:, :, 2] /= scale[:, None]
    unused = (lines[:, :, 2] >= 1.0) | ((lines[:, :, 0] == 0.0) & (lines[:, :, 1] == 0.0))
    lines[unused] = NO_LINE
    return scale, lines


def _crease_pairs(position: np.ndarray, reach: np.ndarray, sheet: np.ndarray,
                  pairs: list[tuple[int, int]], fracture_sheets=frozenset()) -> tuple:
    """Pairs (i, j) with (sheet i, sheet j) in ``pairs`` and |P_j − P_i| < reach[i], and
    their distances, sorted by (i, j): for every surfel i and sheet t that its sheet creases
    with, the nearest surfel of t within reach is among them (all that the crease lines
    use; there may be more).

    Only the sheets a sheet creases with are searched (all pairs within reach were 10M on
    Fig. 1's 267k surfels, nearly all on one sheet). A small sheet asks each target sheet's
    tree for its nearest surfel. A large one (the outer surface, which creases with every
    crack face) finds all pairs in one tree of its target sheets, in classes of reach within
    a factor √2, each as far as its largest: one reach for all would find tens of millions
    of pairs once fracture faces with larger surfels fill a small wall. So does an outer
    sheet with the ``fracture_sheets`` it meets: there the caller drops the faces across the
    crack, and the nearest one left counts."""
    targets: dict[int, set[int]] = {}
    for s, t in pairs:
        targets.setdefault(s, set()).add(t)
    sheet = np.asarray(sheet)
    trees: dict[frozenset, tuple] = {}

    def tree_of(ts: frozenset) -> tuple:
        if ts not in trees:
            members = np.flatnonzero(np.isin(sheet, list(ts)))
            trees[ts] = (members, cKDTree(position[members]) if len(members) else None)
        return trees[ts]

    level = np.floor(2.0 * np.log2(np.maximum(reach, 1e-300) / max(float(reach.max()), 1e-300)))
    found_i, found_j = [], []
    for s, ts in targets.items():
        mine = np.flatnonzero(sheet == s)
        if len(mine) == 0:  # a crack's face with no surfels yet
            continue
        # (a sheet creasing with itself would find each surfel itself)
        nearest_ts = (ts if s in fracture_sheets else ts - set(fracture_sheets)) - {s}
        if len(mine) * len(nearest_ts) > NEAREST_QUERIES:
            nearest_ts = set()
        for t in nearest_ts:
            members, tree = tree_of(frozenset((t,)))
            if tree is None:
                continue
            _, nearest = tree.query(position[mine], k=1,
                                    distance_upper_bound=float(reach[mine].max()))
            hit = nearest < len(members)
            found_i.append(mine[hit])
            found_j.append(members[nearest[hit]])
        rest = frozenset(ts - nearest_ts)
        if not rest:
            continue
        members, tree = tree_of(rest)
        if tree is None:
            continue
        for value in np.unique(level[mine]):
            rows = mine[level[mine] == value]
            found = cKDTree(position[rows]).sparse_distance_matrix(
                tree, float(reach[rows].max()), output_type="ndarray")
            found_i.append(rows[found["i"]])
            found_j.append(members[found["j"]])
    if not found_i:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    distance = np.linalg.norm(position[j] - position[i], axis=1)
    keep = (i != j) & (distance < reach[i])
    return i[keep], j[keep], distance[keep]


def _same_sheet_neighbors(position: np.ndarray, sheet: np.ndarray, rows: np.ndarray,
                          count: int) -> np.ndarray:
    """(len(rows), count) int64: the nearest other surfels of each surfel of ``rows`` on its own
    sheet (−1 where the sheet has fewer). Among all sheets, the crowded coincident faces of a
    crack would leave an outer surfel beside it too few of its own to bound its cell."""
    out = np.full((len(rows), count), -1, np.int64)
    for s in np.unique(sheet[rows]):
        members = np.flatnonzero(sheet == s)
        q = min(count, len(members) - 1)
        if q <= 0:
            continue
        mine = np.flatnonzero(sheet[rows] == s)
        _, found = cKDTree(position[members]).query(position[rows[mine]], k=q + 1)
        out[mine, :q] = members[found.reshape(len(mine), q + 1)[:, 1:]]
    return out
