"""A painted crack follows its curve (Pauly et al. 2005, §5 "Control": the user paints the
cracks on the surface; "γ = 1 yields purely geometric cracks and fracture surfaces").

A painted curve defines a surface: the curve swept into the material along the inward
normal ν. Near a sample p of the curve it is the plane through p with normal m (the plane
of the curve's tangent and ν, ``phyxel.fracture.painted``). A crack node of a crack started
on the curve is *over its curve* when it lies within GUIDE_REACH local node spacings of that
plane, at the curve's nearest sample, and not past the curve's end by more than that.

There, the crack's last direction is put on the painted surface (its part across the
surface removed) and its part along the curve is turned toward the curve AHEAD node
spacings on (``_ahead``: which way along the curve, the last direction tells; the samples'
tangents and planes cannot, they jump at a polyline's corner). A node without a last
direction yet takes m × t (t the front's tangent), outwards. This painted direction takes
the place of the last direction in the history blend d̄ = γ d_prev + (1 − γ) d
(``propagation.blend_directions``), so γ weighs the painted path against the stress, as it
weighs a crack's own path against the stress elsewhere. (Taking m × t at every node instead
folded the fronts: a front's tangent is noisy, and the fold fed itself.)

- γ = 1: the crack is purely geometric and follows the painted surface; its nodes are put
  back onto the surface after every step (``_off_polyline``: a crack turning a corner of a
  polyline, or following a curved path, does not keep the error of its last step). It
  grows where λ₁ exceeds the curve's threshold, as any crack. (Reading the stress across
  the surface, σ_mm = mᵀ S m, instead wrinkled the crack surface of the bent bar of
  ``test_control``: a quarter of its area faced more than 25° off the painted plane.)
- γ < 1: the stress pulls the crack away from the painted path, by (1 − γ).

Away from its curve (past its end, or pulled away by the stress) a painted crack grows as
any other: its last direction is its history.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.fracture.front import CrackFront

__all__ = ["GUIDE_REACH", "Guidance", "steer", "follow"]

GUIDE_REACH = 1.0
"""How far a crack node may be from its painted surface, in local node spacings, and still
be steered by it (off the plane of the nearest sample, or past the curve's end)."""


@dataclass
class Guidance:
    """The painted fronts of one propagation step: per front its index in the step's front
    list, its curve, and whether it is purely geometric (γ = 1: snapped after the step)."""

    fronts: list[int]
    curves: list[int]
    geometric: list[bool]


def _painted(world):
    control = world.model.control
    return None if control is None else control.painted


def _over_curve(painted, sample: np.ndarray, points: np.ndarray, reach: np.ndarray,
                along_reach: np.ndarray | None = None) -> np.ndarray:
    """(k,) bool: points within ``reach`` of the plane of their nearest sample, and not
    farther than ``along_reach`` (default ``reach``) from it along the curve (so not past
    the curve's end)."""
    offset = points - painted.point[sample]
    off = np.abs(np.einsum("ij,ij->i", offset, painted.normal[sample]))
    along = np.abs(np.einsum("ij,ij->i", offset, painted.tangent[sample]))
    return (off <= reach) & (along <= (reach if along_reach is None else along_reach))


def _inner(painted, curve: int, place: np.ndarray) -> np.ndarray:
    """(k,) bool: the places are not an ordered curve's first or last sample. Past them a
    crack runs straight on (its history): a curve's ends are where it leaves the surface,
    often on an edge, where the surface normal and so the painted plane are ill-defined."""
    if not painted.ordered[curve]:
        return np.ones(len(place), bool)
    return (place > 0) & (place < len(painted.curve_rows(curve)) - 1)


def steer(world, fronts: list[CrackFront], stress: np.ndarray, spacing: np.ndarray,
          histories: list[float]) -> tuple[np.ndarray, Guidance | None]:
    """Before the fronts propagate: at the nodes over their painted curve, the last
    direction is put on the painted surface (its part across it removed; none yet: m × t,
    outwards) and, along an ordered curve, turned toward the curve ahead (``_ahead``).
    ``stress`` (k, 6) and ``spacing`` (k,) are per crack node, in front order;
    ``histories`` per front. Returns the stress (unchanged) and what ``follow`` needs
    (None: no painted front). The fronts of one curve are steered together."""
    painted = _painted(world)
    if painted is None or not world.crack_settings:
        return stress, None
    guide = Guidance([], [], [])
    offsets = np.concatenate([[0], np.cumsum([f.count for f in fronts])]).astype(np.int64)
    members: dict[int, list[int]] = {}
    for index, f in enumerate(fronts):
        settings = world.crack_settings.get(f.crack)
        if settings is None or settings.curve < 0 or f.count < 2:
            continue
        guide.fronts.append(index)
        guide.curves.append(settings.curve)
        guide.geometric.append(histories[index] >= 1.0)
        members.setdefault(settings.curve, []).append(index)
    for curve, indices in members.items():
        local = np.concatenate([spacing[offsets[i]:offsets[i + 1]] for i in indices])
        _steer_curve(painted, curve, [fronts[i] for i in indices], local)
    return stress, (guide if guide.fronts else None)


def _flat_tangents(nodes: np.ndarray, starts: np.ndarray, counts: np.ndarray,
                   closed: np.ndarray) -> np.ndarray:
    """``front.tangents`` of several fronts at once, their nodes concatenated (starts,
    counts, closed per front)."""
    owner = np.repeat(np.arange(len(counts)), counts)
    first, last = starts[owner], starts[owner] + counts[owner] - 1
    row = np.arange(len(nodes))
    loop = closed[owner]
    forward = np.where(row == last, np.where(loop, first, last), row + 1)
    backward = np.where(row == first, np.where(loop, last, first), row - 1)
    t = nodes[forward] - nodes[backward]
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.divide(t, norm, out=np.zeros_like(t), where=norm > 0)


def _steer_curve(painted, curve: int, fronts: list[CrackFront], spacing: np.ndarray) -> None:
    """``steer`` for the fronts of cracks on curve ``curve`` (spacing : per node of theirs)."""
    counts = np.array([f.count for f in fronts], np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    nodes = np.concatenate([f.nodes for f in fronts])
    direction = np.concatenate([f.direction for f in fronts]).astype(float)
    centre = np.repeat(np.array([f.nodes.mean(axis=0) for f in fronts]), counts, axis=0)
    sample, place = painted.nearest(curve, nodes)
    over = _over_curve(painted, sample, nodes, GUIDE_REACH * spacing)
    over &= _inner(painted, curve, place)
    m = painted.normal[sample[over]]
    previous = direction[over]
    size = np.linalg.norm(previous, axis=1)
    # the last direction, on the painted surface; none yet: m × t, outwards
    t = _flat_tangents(nodes, starts, counts, np.array([f.closed for f in fronts], bool))
    g = np.cross(m, t[over])
    g[np.einsum("ij,ij->i", g, nodes[over] - centre[over]) < 0] *= -1.0
    g = np.where(size[:, None] > 0, previous, g)
    g -= np.einsum("ij,ij->i", g, m)[:, None] * m
    length = np.linalg.norm(g, axis=1)
    good = length > 1e-9 * np.maximum(size, 1.0)  # not straight across the surface
    over[np.flatnonzero(over)[~good]] = False
    if not over.any():
        return
    g, previous, size = g[good] / length[good, None], previous[good], size[good]
    if painted.ordered[curve]:
        g = _ahead(painted, curve, sample[over], place[over], g, previous, spacing[over])
    direction[over] = g * np.where(size > 0, size, 1.0)[:, None]
    for f, a, k in zip(fronts, starts, counts, strict=True):
        f.direction = direction[a:a + k]


AHEAD = 1.0
"""Where along an ordered curve the painted direction points: this many local node
spacings ahead of the nearest sample (so a crack turns the corners of a polyline)."""


def _ahead(painted, curve: int, sample: np.ndarray, place: np.ndarray, g: np.ndarray,
           previous: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    """The painted directions g (k, 3) of nodes nearest to samples ``sample`` (their places
    ``place`` along ordered curve ``curve``), with their part along the surface turned
    toward the curve AHEAD node spacings on: g = |h| u + b ν, b = g·ν, h = g − b ν, u the
    unit chord from the sample to the curve AHEAD spacings forward or backward, whichever
    the node's last direction ``previous`` (else h) points to more (past the curve's end:
    ±τ). At a polyline's corner the samples' tangents and planes jump, the chords and the
    last directions do not."""
    rows = painted.curve_rows(curve)
    tangent = painted.tangent[sample]
    inward = np.cross(painted.normal[sample], tangent)
    b = np.einsum("ij,ij->i", g, inward)
    h = g - b[:, None] * inward
    size = np.linalg.norm(h, axis=1)
    has = np.linalg.norm(previous, axis=1) > 0
    heading = np.where(has[:, None], previous, h)
    gap = np.linalg.norm(np.diff(painted.point[rows], axis=0), axis=1)
    step = max(float(np.median(gap)), 1e-300) if len(gap) else 1.0
    k = np.maximum(1, np.ceil(AHEAD * spacing / step)).astype(np.int64)
    best, score = tangent.copy(), np.full(len(g), -np.inf)
    for sign in (1, -1):
        target = place + sign * k
        inside = (target >= 0) & (target < len(rows))
        chord = sign * tangent  # past the curve's end: straight on
        chord[inside] = painted.point[rows[target[inside]]] - painted.point[sample[inside]]
        chord -= np.einsum("ij,ij->i", chord, inward)[:, None] * inward
        norm = np.linalg.norm(chord, axis=1, keepdims=True)
        chord = np.divide(chord, norm, out=sign * tangent, where=norm > 0)
        dot = np.einsum("ij,ij->i", heading, chord)
        better = dot > score
        best[better], score[better] = chord[better], dot[better]
    out = size[:, None] * best + b[:, None] * inward
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, norm, out=g.copy(), where=norm > 0)


def _off_polyline(painted, curve: int, sample: np.ndarray, place: np.ndarray,
                  points: np.ndarray) -> np.ndarray:
    """(k, 3) how far points are off the painted surface of ordered curve ``curve``, across
    it: the offset from the nearest point of the two sample-to-sample segments at their
    nearest sample (``place`` along the curve), less its part along the inward normal ν
    (the surface is the curve swept along ν). The samples hold a polyline's corners, so
    this is exact there."""
    rows = painted.curve_rows(curve)
    inward = np.cross(painted.normal[sample], painted.tangent[sample])
    best = np.zeros_like(points)
    size = np.full(len(points), np.inf)
    for first in (place - 1, place):
        ok = (first >= 0) & (first + 1 < len(rows))
        if not ok.any():
            continue
        first = np.clip(first, 0, len(rows) - 2)
        a, b = painted.point[rows[first]], painted.point[rows[first + 1]]
        e = b - a
        e -= np.einsum("ij,ij->i", e, inward)[:, None] * inward
        r = points - a
        t = np.clip(np.einsum("ij,ij->i", r, e) / np.maximum(np.einsum("ij,ij->i", e, e),
                                                              1e-300), 0.0, 1.0)
        off = r - t[:, None] * e
        off -= np.einsum("ij,ij->i", off, inward)[:, None] * inward
        length = np.linalg.norm(off, axis=1)
        better = ok & (length < size)
        best[better], size[better] = off[better], length[better]
    return np.where(np.isfinite(size)[:, None], best, 0.0)


def follow(world, fronts: list[CrackFront], guide: Guidance | None,
           spacing: np.ndarray) -> None:
    """After the fronts propagated: the moved nodes of purely geometric painted fronts that
    are over their curve go back onto the painted surface (``_off_polyline``; a plane's
    curve: the plane), and their last direction loses its part across the surface.
    ``spacing`` (k,) per crack node of ``fronts``, in order."""
    if guide is None:
        return
    painted = _painted(world)
    starts = np.concatenate([[0], np.cumsum([f.count for f in fronts])])
    for index, curve, geometric in zip(guide.fronts, guide.curves, guide.geometric,
                                       strict=True):
        f = fronts[index]
        if not geometric or f.active is None or not f.active.any():
            continue
        sample, place = painted.nearest(curve, f.nodes)
        local = spacing[starts[index]:starts[index + 1]]
        rows = np.flatnonzero(f.active & _over_curve(painted, sample, f.nodes,
                                                     GUIDE_REACH * local)
                              & _inner(painted, curve, place))
        if len(rows) == 0:
            continue
        m = painted.normal[sample[rows]]
        if painted.ordered[curve]:
            f.nodes[rows] -= _off_polyline(painted, curve, sample[rows], place[rows],
                                           f.nodes[rows])
        else:  # a plane's curve: its surface is the plane
            off = np.einsum("ij,ij->i", f.nodes[rows] - painted.point[sample[rows]], m)
            f.nodes[rows] -= off[:, None] * m
        d = f.direction[rows]
        size = np.linalg.norm(d, axis=1)
        d = d - np.einsum("ij,ij->i", d, m)[:, None] * m
        length = np.linalg.norm(d, axis=1)
        ok = length > 0
        f.direction[rows[ok]] = d[ok] * (size[ok] / length[ok])[:, None]
