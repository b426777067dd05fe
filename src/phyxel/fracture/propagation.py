"""Propagation of crack fronts by one time step (Pauly et al. 2005, §3.2, Fig. 3).

Each crack node c_i moves by Δt d̄_i, d_i = α λ_i (v_i × t_i), with λ_i, v_i the largest
principal stress and its direction at c_i (averaged over the nodes visible from it), its
direction blended with the previous one by the history factor γ (§5,
``blend_directions``). The step is capped to a fraction of the local node spacing
(DESIGN.md) so visibility updates stay local. A node whose stress is below the threshold
does not move (crack arrest) until the stress rises again.

After the move every node is classified against the surfaces it may reach: past the
boundary (and, when a front crosses it, within the snapping distance d of it), or across
another crack's surface. Those nodes
are where the front splits (§3.3); their surface points are where the end nodes go. End
nodes attached to another crack are projected back onto it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.fracture import _kernels
from phyxel.fracture.crack_index import CrackIndex
from phyxel.fracture.front import CrackFront, principal_stress
from phyxel.fracture.queries import crack_crossings, project_to_boundary, project_to_crack
from phyxel.fracture.surface import CrackSet

__all__ = ["STEP_CAP", "Move", "blend_directions", "propagate", "propagate_all", "classify"]

STEP_CAP = 0.25
"""Largest front advance per step, as a fraction of the local node spacing (DESIGN.md)."""
HYSTERESIS = 0.25
"""A node has crossed the boundary once it is this many snapping distances outside: a node
on the surface (where two end nodes just merged) does not split the front again."""


@dataclass
class Move:
    """One front's step: old and new node positions (k, 3), and for every new node whether
    it left the material (``outside``), the surface point it goes to if it becomes an end
    node (``surface_point``) and what that surface is (``attach``: −1 boundary, c crack)."""

    front: CrackFront
    old: np.ndarray
    new: np.ndarray
    outside: np.ndarray
    surface_point: np.ndarray
    attach: np.ndarray
    target: np.ndarray | None = None
    """Where each node's sweep ended (set by the caller's sweep)."""


def smooth_along(values: np.ndarray, closed: bool, passes: int) -> np.ndarray:
    """``passes`` rounds of (¼, ½, ¼) averaging along the front (one-sided at open ends):
    a Gaussian of variance passes/2 node spacings²."""
    v = np.array(values, float)
    if v.size:
        _kernels.smooth_rows(v.reshape(len(v), -1), bool(closed), int(passes))
    return v


def blend_directions(unit: np.ndarray, previous: np.ndarray, history: float) -> np.ndarray:
    """The history blend of Pauly et al. 2005, §5 "Control", d̄ = γ d_prev + (1 − γ) d, on
    directions: (k, 3) unit vectors ū = (γ û_prev + (1 − γ) û) / |…|, û_prev the previous
    propagation direction (rows without one keep û). The speed stays α λ of the current
    stress: γ shapes the path only, so γ = 1 keeps every node's initial direction for good
    (a purely geometric crack) and γ = 0 is purely stress-driven. (Blending the vectors
    themselves would also carry the old speed along, and at γ = 1 a crack would never slow
    down.) ``unit`` is oriented along ``previous`` already (``propagate``)."""
    length = np.linalg.norm(previous, axis=1, keepdims=True)
    has = length[:, 0] > 0
    prev = np.divide(previous, length, out=np.zeros_like(previous), where=length > 0)
    mixed = np.where(has[:, None], history * prev + (1.0 - history) * unit, unit)
    norm = np.linalg.norm(mixed, axis=1, keepdims=True)
    return np.divide(mixed, norm, out=np.zeros_like(mixed), where=norm > 0)


def propagate(front: CrackFront, stress: np.ndarray, threshold: np.ndarray, dt: float,
              speed_factor: float, history: float, spacing: np.ndarray,
              smoothing: float) -> np.ndarray:
    """Move the front's nodes by one step Δt [s]; returns the old positions (k, 3).

    stress : (k, 6) at the crack nodes [Pa]; threshold : (k,) the local fracture threshold
    [Pa]; speed_factor : α [m/(Pa·s)]; history : γ; spacing : (k,) local node spacing [m];
    smoothing : length [m] over which λ and the direction v × t are averaged along the
    front. The stress field is resolved at the node spacing only, while the front is
    sampled at the finer surfel spacing: averaging over a node spacing keeps the sampling
    noise of the stress from wrinkling the front.
    """
    return propagate_all([front], stress, threshold, dt, [speed_factor], [history], spacing,
                         [smoothing])[0]


def propagate_all(fronts: list[CrackFront], stress: np.ndarray, threshold: np.ndarray,
                  dt: float, speed_factor, history, spacing: np.ndarray,
                  smoothing, principal=None) -> list[np.ndarray]:
    """``propagate`` for several fronts at once, in one kernel over their concatenated
    nodes (stress, threshold, spacing: per node, in front order; speed_factor, history,
    smoothing: per front). Returns each front's old positions.

    Per front: λ_i, v_i from the stress; d̂_i = v_i × t_i oriented along the last
    direction (outwards, from the centroid, for a new loop); λ and d̂ smoothed along the
    front over ``smoothing`` (passes of (¼, ½, ¼), a Gaussian of variance passes/2 node
    gaps²); nodes with λ below the threshold arrest; the others move by Δt α λ ū, ū the
    history blend of d̂ and the last direction (``blend_directions``), capped at
    STEP_CAP local node spacings, and times sin θ, θ the angle between ū and the front's
    tangent (smoothed as d̂): a node advances the crack only across its front, and one
    that runs along it (γ = 1 keeps a direction for good, while the front may turn to lie
    along it) stops instead of sliding on. ū itself is kept as the last direction.
    principal: (λ (k,), v (k, 3)) of ``stress`` (``front.principal_stress``), if known."""
    if not fronts:
        return []
    sizes = np.array([f.count for f in fronts], np.int64)
    offsets = np.zeros(len(fronts) + 1, np.int64)
    np.cumsum(sizes, out=offsets[1:])
    nodes = np.concatenate([f.nodes for f in fronts])
    direction = np.concatenate([f.direction for f in fronts]).astype(float)
    travel = np.concatenate([f.travel for f in fronts]).astype(float)
    lam, v = principal_stress(stress) if principal is None else principal
    old = np.empty_like(nodes)
    active = np.zeros(len(nodes), bool)
    _kernels.propagate_fronts(offsets, np.array([f.closed for f in fronts], bool), nodes,
                              direction, travel, lam, np.ascontiguousarray(v),
                              np.asarray(threshold, float), np.asarray(spacing, float),
                              np.asarray(smoothing, float), np.asarray(speed_factor, float),
                              np.asarray(history, float), float(dt), STEP_CAP, old, active)
    olds = []
    for f, a, b in zip(fronts, offsets[:-1], offsets[1:], strict=True):
        olds.append(old[a:b])
        f.active = active[a:b]
        if f.count >= 2 and f.active.any():
            f.nodes, f.direction, f.travel = nodes[a:b], direction[a:b], travel[a:b]
    return olds


def classify(fronts: list[CrackFront], olds: list[np.ndarray], geometry_of,
             cracks: CrackSet | CrackIndex, snap: np.ndarray, gradient_step: float) -> list[Move]:
    """Classify the moved nodes of all fronts at once (see the module docstring).

    geometry_of(front) gives the body geometry of the front's crack; snap : (f,) snapping
    distance d per front [m] (the average local surfel radius, §3.3)."""
    if not fronts:
        return []
    sizes = [f.count for f in fronts]
    new = np.concatenate([f.nodes for f in fronts])
    old = np.concatenate(olds)
    own = np.repeat([f.crack for f in fronts], sizes)
    d = np.repeat(snap, sizes)
    t, hit, point = crack_crossings(cracks, old, new, own)
    crossed = np.isfinite(t)
    outside = crossed.copy()
    attach = np.where(crossed, hit, -1)
    surface_point = np.where(crossed[:, None], point, new)
    # end nodes attached to another crack ride on its surface
    end_rows, end_crack = [], []
    boundary_end = np.zeros(len(new), bool)
    start = 0
    for f, k in zip(fronts, sizes, strict=True):
        if not f.closed:
            for row, c in ((start, f.ends[0]), (start + k - 1, f.ends[1])):
                if c >= 0 and not crossed[row]:
                    end_rows.append(row)
                    end_crack.append(c)
                elif c < 0:
                    boundary_end[row] = True
        start += k
    if end_rows:
        rows = np.asarray(end_rows)
        projected, distance = project_to_crack(cracks, new[rows], np.asarray(end_crack),
                                               float(2 * d[rows].max()))
        on = distance <= 2 * d[rows]
        outside[rows[on]] = True
        attach[rows[on]] = np.asarray(end_crack)[on]
        surface_point[rows[on]] = projected[on]
    # the boundary, with snapping (§3.3): when a front crosses the surface, its nodes within
    # d of the surface are projected onto it too; end nodes always ride on it. The fronts of
    # one body are queried together.
    owner = np.repeat(np.arange(len(fronts)), sizes)
    geometries = [geometry_of(f) for f in fronts]
    kinds: dict[int, list[int]] = {}
    for index, geometry in enumerate(geometries):
        kinds.setdefault(id(geometry), []).append(index)
    for members in kinds.values():
        geometry = geometries[members[0]]
        mine = np.zeros(len(fronts), bool)
        mine[members] = True
        rows = np.flatnonzero(mine[owner] & ~crossed)
        if len(rows) == 0:
            continue
        phi = geometry.signed_distance(new[rows])
        crossing = (phi > HYSTERESIS * d[rows]) & ~boundary_end[rows]
        near = crossing | boundary_end[rows]
        front_crosses = np.zeros(len(fronts), bool)
        front_crosses[owner[rows[crossing]]] = True
        near |= front_crosses[owner[rows]] & (phi > -d[rows])
        if near.any():
            r = rows[near]
            outside[r] = True
            attach[r] = -1
            surface_point[r] = project_to_boundary(geometry, new[r], gradient_step)
    moves, start = [], 0
    for f, k, o in zip(fronts, sizes, olds, strict=True):
        rows = slice(start, start + k)
        start += k
        moves.append(Move(f, o, new[rows], outside[rows], surface_point[rows], attach[rows]))
    return moves
