"""Topology control of crack fronts (Pauly et al. 2005, §3.3, Fig. 5): splitting where a front
leaves the material, termination of fronts that contracted to a point, merging of end nodes
that meet, all with snapping at the distance d (the average local surfel radius).

Pure functions on fronts; the caller owns the cracks' surfaces and sheets.
"""

from __future__ import annotations

import logging

import numpy as np

from phyxel.fracture.front import CrackFront, split_at_surface
from phyxel.fracture.propagation import Move

__all__ = ["closing_triangles", "split", "contracted", "merge_ends"]

log = logging.getLogger(__name__)


def split(move: Move, patches: list | None = None) -> list[CrackFront]:
    """The pieces of a moved front: runs of inside nodes, each ended by the surface points
    of its outside neighbours; the end nodes of open fronts always lie on a surface, so an
    open front's own ends are re-derived every step (projected back onto their surface).

    A new end node sits on the surface, while the sweep of its outside node went to
    ``move.target`` (beyond the boundary): the triangle between the inside node, the end
    node and that target is appended to ``patches``, so no gap opens beside the end."""
    front = move.front
    front.nodes = move.new.copy()
    inside = ~move.outside
    if not front.closed and front.count >= 2:
        # the first and last node are end nodes: they ride on their surface, whichever it is
        for row in (0, front.count - 1):
            if inside[row]:
                inside[row] = False
                move.surface_point[row] = move.new[row]
                move.attach[row] = front.ends[0 if row == 0 else 1]

    def crossing(i, o):
        if patches is not None and move.target is not None:
            patches.append([move.new[i], move.surface_point[o], move.target[o]])
        return move.surface_point[o], int(move.attach[o])

    return split_at_surface(front, inside, crossing)


def contracted(front: CrackFront, snap: float) -> bool:
    """Termination (§3.3): the front has contracted to a point, all its nodes within d of
    each other (or it has fewer than two nodes)."""
    if front.count < 2:
        return True
    extent = front.nodes.max(axis=0) - front.nodes.min(axis=0)
    return float(np.linalg.norm(extent)) <= snap


def closing_triangles(front: CrackFront) -> np.ndarray:
    """(k, 3, 3) the fan from a terminating front's centroid over its polyline (and the chord
    between the ends of an open one): the last patch of its surface, so the point the front
    contracted to leaves no hole for node pairs to couple through."""
    nodes = front.nodes
    if front.count < 2:
        return np.zeros((0, 3, 3))
    centre = nodes.mean(axis=0)
    ring = np.roll(nodes, -1, axis=0)  # the closing edge last→first, a chord if open
    return np.stack([np.broadcast_to(centre, nodes.shape), nodes, ring], axis=1)


APPROACH = 0.1
"""End nodes approach each other when their distance shrinks at more than this fraction of
their speeds (|v_a| + |v_b|)."""


def _approaching(a: CrackFront, a_end: int, b: CrackFront, b_end: int) -> bool:
    """End nodes that move towards each other merge; ends that just split apart from one
    surface point move away from each other, and arrested ones stay apart. So do two ends
    that move alike: the two ends a split makes carry copies of one node's direction, and
    rounding alone must not merge them back (they would split again at the next step)."""
    ia = 0 if a_end == 0 else a.count - 1
    ib = 0 if b_end == 0 else b.count - 1
    va = a.direction[ia] if a.active[ia] else np.zeros(3)
    vb = b.direction[ib] if b.active[ib] else np.zeros(3)
    gap = b.nodes[ib] - a.nodes[ia]
    closing = -float(np.dot(vb - va, gap))
    return closing > APPROACH * float(np.linalg.norm(va) + np.linalg.norm(vb)) * \
        float(np.linalg.norm(gap))


def _oriented(front: CrackFront, end: int, first: bool) -> CrackFront:
    """The front reversed if needed so that its end ``end`` (0 or 1) comes first (or last)."""
    wants_reverse = (end == 0) != first  # first: the end must be at index 0
    if not wants_reverse:
        return front
    return CrackFront(front.nodes[::-1].copy(), front.closed, front.crack,
                      front.direction[::-1].copy(), front.active[::-1].copy(),
                      front.travel[::-1].copy(), front.ends[::-1].copy())


def merge_ends(fronts: list[CrackFront], snap: float, relabel,
               patches: list | None = None, settle=None) -> tuple[list[CrackFront], int]:
    """Merging (§3.3, Fig. 5b): two end nodes within d that approach each other are joined at
    their average position; two fronts become one, or one front closes into a loop.
    ``relabel(keep, drop)`` is told when fronts of two different cracks join (the caller
    merges their surfaces). The two triangles between each old end node, its neighbour and
    the meeting point are appended to ``patches`` (with the crack they belong to), so the
    surface stays closed where the front was rejoined. ``settle(front)`` is told of each
    front about to be joined: a joined front starts its surface afresh at its nodes
    (``CrackFront.base``), so the caller sweeps a lagging front's surface up to them first;
    without ``settle`` every front must have no lag. Returns the fronts and the number of
    merges."""
    merges = 0
    changed = True
    while changed:
        changed = False
        ends = [(f, e) for f in fronts if not f.closed and f.count >= 2 for e in (0, 1)]
        if len(ends) < 2:
            break
        points = np.array([f.nodes[0 if e == 0 else f.count - 1] for f, e in ends])
        close = np.linalg.norm(points[:, None] - points[None], axis=2) <= snap
        for p, q in zip(*np.nonzero(np.triu(close, 1)), strict=True):
            fa, ea = ends[p]
            fb, eb = ends[q]
            ia = 0 if ea == 0 else fa.count - 1
            ib = 0 if eb == 0 else fb.count - 1
            if fa is fb and fa.count < 4:
                continue
            if not _approaching(fa, ea, fb, eb):
                continue
            for f in (fa, fb):
                if settle is not None:
                    settle(f)
                elif not np.array_equal(f.base, f.nodes):
                    raise ValueError("merge_ends: a lagging front needs settle")
            meet = 0.5 * (fa.nodes[ia] + fb.nodes[ib])
            if patches is not None:
                na = fa.nodes[1 if ea == 0 else fa.count - 2]
                nb = fb.nodes[1 if eb == 0 else fb.count - 2]
                patches.append((fa.crack, np.array([[na, fa.nodes[ia], meet],
                                                    [nb, fb.nodes[ib], meet]])))
            log.debug("merge: crack %d end %d with crack %d end %d at %s (%s)", fa.crack, ea,
                      fb.crack, eb, np.round(meet, 4), "loop" if fa is fb else "join")
            if fa is fb:
                fa.nodes[0] = meet
                fa.nodes = fa.nodes[:-1]
                fa.direction, fa.active = fa.direction[:-1], fa.active[:-1]
                fa.travel = fa.travel[:-1]
                fa.base = fa.nodes.copy()  # its surface was swept up to it (stage)
                fa.closed = True
                fa.ends = np.full(2, -1, np.int64)
                merged = fa
            else:
                if fa.crack != fb.crack:
                    drop = fb.crack
                    relabel(fa.crack, drop)
                    for f in fronts:  # the dropped crack's surface is the kept one's now:
                        if f.crack == drop:  # its other fronts grow it, and end nodes on
                            f.crack = fa.crack  # it ride on the kept crack
                        f.ends[f.ends == drop] = fa.crack
                head = _oriented(fa, ea, first=False)  # the meeting end last
                tail = _oriented(fb, eb, first=True)   # the meeting end first
                merged = CrackFront(
                    np.concatenate([head.nodes[:-1], meet[None], tail.nodes[1:]]),
                    False, fa.crack,
                    np.concatenate([head.direction[:-1],
                                    0.5 * (head.direction[-1:] + tail.direction[:1]),
                                    tail.direction[1:]]),
                    np.concatenate([head.active[:-1], [True], tail.active[1:]]),
                    np.concatenate([head.travel[:-1], [np.inf], tail.travel[1:]]),
                    [head.ends[0], tail.ends[1]])
                fronts = [f for f in fronts if f is not fa and f is not fb] + [merged]
            merges += 1
            changed = True
            break
    return fronts, merges
