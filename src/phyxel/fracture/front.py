"""Crack fronts: ordered polylines of crack nodes in rest space (Pauly et al. 2005, §3.1–3.2).

Pure functions on front arrays, each testable alone (DESIGN.md "Events are rare, checks are
cheap"): tangents, propagation vectors d_i = α λ_i (v_i × t_i) oriented away from the crack
with the history factor γ, the capped step, the sweep of front edges into surface triangles,
and the spline resampling of the front.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from phyxel.fracture import _kernels

__all__ = ["CrackFront", "tangents", "propagation_vectors", "sweep_triangles",
           "resample_front", "resampling_changes", "principal_stress", "split_at_surface"]


@dataclass
class CrackFront:
    """nodes : (k, 3) float64 rest positions of the crack nodes c_1..c_k [m];
    closed : an interior crack's front is a loop (c_k joins c_1);
    crack : index of the crack (its surface and its two sheets);
    direction : (k, 3) float64 last propagation vectors d̄ [m/s] (history, §5 "Control");
    active : (k,) bool, False where the node has arrested or left the solid;
    travel : (k,) float64 distance moved since the node last emitted surfels [m];
    ends : (2,) int64 what the first and last node of an open front lie on: −1 the body's
    boundary, c ≥ 0 the surface of crack c (§3.1);
    base : (k, 3) float64 where the crack's swept surface ends, node by node: the nodes'
    positions at the front's last sweep (a new or restructured front: its nodes). A slow
    front is swept once its nodes have moved far enough from it (``fracture.stage``)."""

    nodes: np.ndarray
    closed: bool
    crack: int
    direction: np.ndarray = field(default=None)  # type: ignore[assignment]
    active: np.ndarray = field(default=None)  # type: ignore[assignment]
    travel: np.ndarray = field(default=None)  # type: ignore[assignment]
    ends: np.ndarray = field(default=None)  # type: ignore[assignment]
    base: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        self.nodes = np.asarray(self.nodes, float).reshape(-1, 3)
        k = len(self.nodes)
        if self.direction is None:
            self.direction = np.zeros((k, 3))
        if self.active is None:
            self.active = np.ones(k, bool)
        if self.travel is None:
            self.travel = np.zeros(k)
        self.ends = np.full(2, -1, np.int64) if self.ends is None else \
            np.asarray(self.ends, np.int64)
        self.base = self.nodes.copy() if self.base is None else \
            np.asarray(self.base, float).reshape(-1, 3)

    @property
    def count(self) -> int:
        return len(self.nodes)


def tangents(nodes: np.ndarray, closed: bool) -> np.ndarray:
    """t_i = (c_{i+1} − c_{i−1}) / |…|, with c_0 = c_1 and c_{n+1} = c_n for open fronts
    (Pauly et al. 2005, §3.2). (k, 3) unit vectors."""
    if closed:
        forward, backward = np.roll(nodes, -1, axis=0), np.roll(nodes, 1, axis=0)
    else:
        forward = np.concatenate([nodes[1:], nodes[-1:]])
        backward = np.concatenate([nodes[:1], nodes[:-1]])
    t = forward - backward
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.divide(t, norm, out=np.zeros_like(t), where=norm > 0)


def principal_stress(stress_voigt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest eigenvalue λ (m,) [Pa] and its unit eigenvector v (m, 3) of symmetric stresses
    given in Voigt order xx yy zz yz xz xy (m, 6). (One kernel: LAPACK's batched solver
    costs microseconds per 3×3 matrix, and the stage asks for a few hundred per update.)"""
    s = np.ascontiguousarray(stress_voigt, float).reshape(-1, 6)
    value, vector = np.empty(len(s)), np.empty((len(s), 3))
    _kernels.principal_stresses(s, value, vector)
    return value, vector


def propagation_vectors(nodes: np.ndarray, closed: bool, largest: np.ndarray,
                        direction: np.ndarray, away: np.ndarray, speed_factor: float,
                        history: float, previous: np.ndarray,
                        tangential: bool = True) -> np.ndarray:
    """d̄_i = γ d_prev + (1 − γ) α λ_i (v_i × t_i), with v × t oriented along ``away``
    (the side not yet cut), Pauly et al. 2005, §3.2 and §5 "Control".

    largest : (k,) principal stress λ_i [Pa]; direction : (k, 3) its eigenvector v_i;
    away : (k, 3) a vector pointing from the cut part through the front; speed_factor : α
    [m/(Pa·s)]; history : γ ∈ [0, 1]; previous : (k, 3) last d̄ (zero for a new crack:
    then the stress decides alone). With ``tangential`` False, ``direction`` already is the
    unit propagation direction (v × t, oriented and smoothed).
    """
    if tangential:
        d = np.cross(direction, tangents(nodes, closed))
    else:
        d = np.array(direction, float)
    flip = np.einsum("ij,ij->i", d, away) < 0
    d[flip] *= -1.0
    d *= (speed_factor * np.clip(largest, 0.0, None))[:, None]
    has_history = np.linalg.norm(previous, axis=1) > 0
    blended = np.where(has_history[:, None], history * previous + (1 - history) * d, d)
    return blended


def sweep_triangles(old: np.ndarray, new: np.ndarray, closed: bool,
                    tolerance: float = 1e-12) -> np.ndarray:
    """The surface a front sweeps from ``old`` to ``new`` node positions: two triangles per
    front edge whose nodes moved more than ``tolerance`` [m], (2e, 3, 3) float64 (DESIGN.md
    "A crack owns a swept surface")."""
    old, new = np.asarray(old, float).reshape(-1, 3), np.asarray(new, float).reshape(-1, 3)
    k = len(old)
    a = np.arange(k if closed else max(k - 1, 0))
    b = (a + 1) % max(k, 1)
    moved = np.linalg.norm(new - old, axis=1) > tolerance
    keep = moved[a] | moved[b]
    a, b = a[keep], b[keep]
    tris = np.empty((2 * len(a), 3, 3))
    tris[0::2, 0], tris[0::2, 1], tris[0::2, 2] = old[a], old[b], new[b]
    tris[1::2, 0], tris[1::2, 1], tris[1::2, 2] = old[a], new[b], new[a]
    return tris


def resample_front(front: CrackFront, spacing: float, passes: int = 8,
                   patches: list | None = None) -> CrackFront:
    """Insert crack nodes (cubic Catmull–Rom spline through the neighbours) where adjacent
    nodes are farther apart than ``spacing`` and remove nodes whose neighbours crowd them
    (closer than spacing/3), keeping end nodes of open fronts (§3.2, Fig. 3).

    The surface swept so far ends at the front's ``base``; the next sweep starts from the new
    front's. The triangles between the two (a fan over each spline bulge, a triangle over
    each removed node's corner, and over its base's) are appended to ``patches`` so the
    surface stays closed; an inserted node's base lies on the chord of its neighbours'."""
    for _ in range(passes):
        gaps = np.linalg.norm(np.diff(front.nodes, axis=0, append=front.nodes[:1]), axis=1)
        if not front.closed:
            gaps = gaps[:-1]
        if len(gaps) == 0 or gaps.max() <= spacing * (1 + 1e-9):
            break
        front = _insert(front, spacing, patches)
    return _thin(front, spacing, patches)


def resampling_changes(fronts: list[CrackFront], spacing: np.ndarray) -> np.ndarray:
    """(f,) bool: whether ``resample_front`` would change each front at its ``spacing``
    (f,) [m], for all fronts in one pass: some gap exceeds the spacing (an insertion), or
    some node that may go has both neighbours closer than spacing/3 (``_thin``'s first
    removal sees its immediate neighbours, so without such a node none goes)."""
    if not fronts:
        return np.zeros(0, bool)
    sizes = np.array([f.count for f in fronts], np.int64)
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    stop = start + np.repeat(sizes, sizes)
    closed = np.repeat([f.closed for f in fronts], sizes)
    owner = np.repeat(np.arange(len(fronts)), sizes)
    i = np.arange(int(sizes.sum()))
    nxt = np.where(i + 1 >= stop, start, i + 1)  # wraps: used only where closed or interior
    prv = np.where(i == start, stop - 1, i - 1)
    nodes = np.concatenate([f.nodes for f in fronts])
    gap = np.linalg.norm(nodes[nxt] - nodes, axis=1)  # edge i → i+1
    back = np.linalg.norm(nodes - nodes[prv], axis=1)
    s = np.asarray(spacing, float)[owner]
    interior = closed | ((i != start) & (i + 1 < stop))
    edge = closed | (i + 1 < stop)
    wide = edge & (gap > s * (1 + 1e-9))
    crowded = interior & (back < s / 3) & (gap < s / 3) & np.repeat(sizes > 3, sizes)
    out = np.zeros(len(fronts), bool)
    out[owner[wide | crowded]] = True
    return out


def _insert(front: CrackFront, spacing: float, patches: list | None) -> CrackFront:
    """One pass of spline insertion (``resample_front``), for all edges at once: an edge
    i → j longer than ``spacing`` gets pieces − 1 new nodes on the Catmull–Rom spline
    through its neighbours."""
    nodes, direction, base = front.nodes, front.direction, front.base
    k = len(nodes)
    edges = k if front.closed else k - 1
    i = np.arange(max(edges, 0))
    j = (i + 1) % k
    gap = np.linalg.norm(nodes[j] - nodes[i], axis=1)
    pieces = np.ceil(gap / spacing - 1e-9).astype(np.int64)
    added = np.zeros(k, np.int64)
    added[:edges] = np.maximum(pieces - 1, 0)
    if not added.any():
        return front
    # at open ends, extrapolate linearly so straight fronts stay uniformly spaced
    p0 = nodes[(i - 1) % k]
    p3 = nodes[(j + 1) % k]
    if not front.closed:
        p0[0] = 2 * nodes[0] - nodes[1]
        p3[edges - 1] = 2 * nodes[k - 1] - nodes[k - 2]
    edge = np.repeat(i, added[:edges])  # the edge of each new node, and its step s
    step = np.arange(len(edge)) - np.repeat(np.cumsum(added[:edges]) - added[:edges],
                                            added[:edges]) + 1
    u = (step / pieces[edge])[:, None]
    a, b = edge, j[edge]
    point = _catmull_rom(p0[edge], nodes[a], nodes[b], p3[edge], u)
    # where the surface of a new node ends: at the node, the fan covering its bulge, or
    # where the surface of the edge lags (``CrackFront.base``), on the chord between its
    # ends' bases, the sweep from there covering the strip
    swept = (base == nodes).all(axis=1)
    at_node = (swept[a] & swept[b])[:, None]
    rows = np.arange(k) + np.concatenate([[0], np.cumsum(added)[:-1]])  # the old nodes'
    fresh = np.ones(k + len(edge), bool)
    fresh[rows] = False
    total = k + len(edge)

    def merged(old: np.ndarray, new: np.ndarray) -> np.ndarray:
        out = np.empty((total, *old.shape[1:]), old.dtype)
        out[rows], out[fresh] = old, new
        return out

    if patches is not None:  # the fan from node i over the spline bulge off the chord
        ahead = np.where((step == added[edge])[:, None], nodes[b],
                         np.roll(point, -1, axis=0))
        patches.extend(np.stack([nodes[a], point, ahead], axis=1))
    return CrackFront(merged(nodes, point), front.closed, front.crack,
                      merged(direction, (1 - u) * direction[a] + u * direction[b]),
                      merged(front.active, front.active[a] | front.active[b]),
                      merged(front.travel, np.full(len(edge), np.inf)),  # emits at once
                      front.ends,
                      merged(base, np.where(at_node, point, (1 - u) * base[a] + u * base[b])))


def _thin(front: CrackFront, spacing: float, patches: list | None) -> CrackFront:
    nodes = np.ascontiguousarray(front.nodes, float)
    keep = np.ones(len(nodes), bool)
    corners = np.zeros((len(nodes), 3), np.int64)
    removed = _kernels.thin_front(nodes, bool(front.closed), float(spacing), keep, corners)
    if removed == 0:
        return front
    if patches is not None:  # the corner the chord prev → next cuts off, and the same
        patches.extend(nodes[corners[:removed]])  # corner where its surface ends
        lagging = np.flatnonzero((front.base[corners[:removed]]
                                  != nodes[corners[:removed]]).any(axis=(1, 2)))
        patches.extend(front.base[corners[lagging]])
    return CrackFront(nodes[keep], front.closed, front.crack, front.direction[keep],
                      front.active[keep], front.travel[keep], front.ends, front.base[keep])


def _catmull_rom(p0, p1, p2, p3, u):
    u2, u3 = u * u, u * u * u
    return 0.5 * ((2 * p1) + (-p0 + p2) * u + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u2
                  + (-p0 + 3 * p1 - 3 * p2 + p3) * u3)


def split_at_surface(front: CrackFront, inside: np.ndarray, crossing) -> list[CrackFront]:
    """Splitting (Pauly et al. 2005, §3.3, Fig. 5a): the nodes outside the solid are dropped,
    except those connected to an inside node, which become end nodes moved onto the surface:
    ``crossing(i, o)`` gives (point, attachment) for inside node i and outside node o, the
    attachment being −1 for the boundary or the index of the crack surface reached. Each run
    of inside nodes becomes an open front. A front with no inside node terminates ([]); a
    front fully inside is returned unchanged."""
    k = front.count
    if inside.all():
        return [front]
    if not inside.any():
        return []
    start = int(np.flatnonzero(~inside)[0]) if front.closed else 0
    order = [(start + s) % k for s in range(k)] if front.closed else list(range(k))
    runs: list[list[int]] = []
    current: list[int] = []
    for i in order:
        if inside[i]:
            current.append(i)
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    pieces = []
    for run in runs:
        before = (run[0] - 1) % k if (front.closed or run[0] > 0) else None
        after = (run[-1] + 1) % k if (front.closed or run[-1] < k - 1) else None
        rows, nodes = list(run), [front.nodes[i] for i in run]
        ends = [front.ends[0] if run[0] == 0 else -1, front.ends[1] if run[-1] == k - 1 else -1]
        if before is not None and not inside[before]:
            point, ends[0] = crossing(run[0], before)
            rows.insert(0, before)
            nodes.insert(0, point)
        if after is not None and not inside[after]:
            point, ends[1] = crossing(run[-1], after)
            rows.append(after)
            nodes.append(point)
        piece = CrackFront(np.asarray(nodes), False, front.crack, front.direction[rows],
                           front.active[rows].copy(), front.travel[rows].copy(), ends)
        if piece.count >= 2:
            pieces.append(piece)
    return pieces
