"""The fracture stage of a time step (Pauly et al. 2005, §3, Fig. 8): after the stresses,
propagate the crack fronts, control their topology, initiate new cracks, sample the new
fracture surfaces, and adapt the shape functions to the cuts.

Everything happens in rest space (DESIGN.md "Everything in rest space"). The work is local:
only the nodes whose support reaches this step's swept triangles or the fronts get new
transparency weights and shape functions. The surfels near them are re-weighted when they
are next read (``phyxel.fracture.surfel_cuts``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from phyxel.fracture.control import register_crack
from phyxel.fracture.crack_index import CrackIndex
from phyxel.fracture.front import (
    CrackFront,
    resample_front,
    resampling_changes,
    sweep_triangles,
)
from phyxel.fracture.front_stress import STILL, crack_body, crack_spacing, read_fronts
from phyxel.fracture.initiation import Site, find_sites, new_front
from phyxel.fracture.painted_guide import follow as follow_painted
from phyxel.fracture.painted_guide import steer as steer_painted
from phyxel.fracture.propagation import classify, propagate_all
from phyxel.fracture.queries import boundary_gradient
from phyxel.fracture.surface import CrackSet, CrackSurface, set_crack_fronts
from phyxel.fracture.surfel_cuts import near_nodes
from phyxel.fracture.surfels import LastPairs, emit_surfels, last_pairs
from phyxel.fracture.topology import closing_triangles, contracted, merge_ends, split
from phyxel.mls.transparency import cut_neighborhood
from phyxel.state import SHEET_FRACTURE, Sheet

__all__ = ["FractureEvents", "fracture_stage", "can_fracture", "add_notch", "all_cracks"]

log = logging.getLogger(__name__)

SWEEP_LAG = 0.25
"""A front's swept surface, and the weights of the node pairs near it, may lag this many
snapping distances d behind its nodes: they catch up once a node has moved that far. The
pairs across the lag, which the tip would couple at ω(|X_ij|/h + (2 d_s/h)²) with d_s ≤
SWEEP_LAG d (about a twelfth of a node spacing), keep ω meanwhile. Crossings of other
fronts are found against swept triangles only, so a front that runs through the lag of
another crack's tip meets no surface there."""
START_RADIUS = 1.5
"""Radius of a new crack's circle of crack nodes, in surfel radii (above the snapping
distance, so a crack started on the surface keeps an inside node)."""


@dataclass
class FractureEvents:
    """Counts of the topological events so far (for the per-frame statistics)."""

    initiated: int = 0
    splits: int = 0
    merges: int = 0
    terminated: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class _StepWork:
    """What this step touched: swept triangles (with their crack) and front points, for the
    local updates."""

    triangles: list[np.ndarray] = field(default_factory=list)
    cracks: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)
    last: list[LastPairs] = field(default_factory=list)
    """The last surfel pairs of crack nodes that left their fronts (``_leaving``)."""

    def swept(self, world) -> CrackSet:
        """This step's triangles, with every crack's current fronts."""
        if not self.triangles:
            return CrackSet(world.crack_surfaces, np.zeros((0, 3, 3)), np.zeros(0, np.int32))
        return CrackSet(world.crack_surfaces, np.concatenate(self.triangles),
                        np.concatenate(self.cracks))


def can_fracture(world) -> bool:
    control = world.model.control
    return bool(np.isfinite(world.nodes.threshold).any()) or bool(world.fronts) or \
        (control is not None and control.painted is not None)


def fracture_stage(world, dt: float) -> None:
    """One fracture step of Δt [s] (the order of §5 / Fig. 8)."""
    work = _StepWork()
    if world.fronts:
        _advance_fronts(world, dt, work)
    _initiate(world, work)
    if work.triangles or work.points:
        _adapt(world, work)


# --- propagation and topology -------------------------------------------------------------
def all_cracks(world) -> CrackIndex:
    """Every crack's triangles in one search structure, kept up to date as they grow."""
    if world.crack_set is None:
        world.crack_set = CrackIndex()
    return world.crack_set.sync(world.crack_surfaces)


def _advance_fronts(world, dt: float, work: _StepWork) -> None:
    model = world.model
    reading = read_fronts(world)
    all_fronts = world.fronts
    awake = np.flatnonzero(reading.awake)
    for index in np.flatnonzero(~reading.awake):  # asleep: they stay as they are, arrested
        all_fronts[index].active = np.zeros(all_fronts[index].count, bool)
    if len(awake) == 0:
        return
    fronts = [all_fronts[i] for i in awake]
    rows = reading.rows(awake)
    spacing, histories = reading.places.spacing[rows], reading.histories[awake]
    stress, guide = steer_painted(world, fronts, reading.stress[rows], spacing, histories)
    lam, v = reading.principal
    travels = [f.travel.copy() for f in fronts]
    olds = propagate_all(fronts, stress, reading.threshold[rows], dt, reading.speeds[awake],
                         histories, spacing, reading.places.smoothing[awake],
                         (lam[rows], v[rows]))
    follow_painted(world, fronts, guide, spacing)
    # fronts whose nodes did not move stay as they are (a front whose nodes run along it
    # does not advance: propagate_all), else their end nodes, swept to beyond the boundary
    # (_set_targets), would add triangles at every step
    still = np.ones(len(all_fronts), bool)
    for index, f, o, travel in zip(awake, fronts, olds, travels, strict=True):
        still[index] = not f.active.any() or not _moved(f, o, STILL * crack_spacing(world, f))
        if still[index]:  # not even a sub-tolerance drift, which would add up unswept (and
            f.nodes, f.travel = o, travel  # its travel, unsampled)
    kept = [f for f, s in zip(all_fronts, still, strict=True) if s]
    moving = [(f, o) for index, f, o in zip(awake, fronts, olds, strict=True)
              if not still[index]]
    if not moving:
        return
    fronts, olds = [f for f, _ in moving], [o for _, o in moving]
    snap = np.array([crack_spacing(world, f) for f in fronts])
    moves = classify(fronts, olds, lambda f: model.bodies[crack_body(world, f)],
                     all_cracks(world), snap, gradient_step=1e-3 * float(snap.min()))
    _set_targets(world, moves, snap)
    for move, d in zip(moves, snap, strict=True):
        front = move.front
        leaves = bool(move.outside[1:-1].any())
        if not leaves and not _swept_any(move.old, move.target, front.closed, STILL * d):
            kept.append(front)  # arrested: nothing changes, not even its end nodes
            front.nodes = move.old
            continue
        base = front.base  # the split keeps the front's base and its count of nodes
        leaving = _leaving(move, d)  # before the split drops its nodes (none: it keeps them)
        ends: list = []
        pieces = split(move, ends)
        if _sweeps(front, pieces, leaves, d):
            work.points.append(move.old)
            work.last.append(leaving)
            _add_triangles(world, front.crack, sweep_triangles(base, move.target, front.closed,
                                                               tolerance=STILL * d), work)
            _add_triangles(world, front.crack, np.asarray(ends, float).reshape(-1, 3, 3), work)
            for piece in pieces:
                piece.base = piece.nodes.copy()
        else:  # one piece, the same nodes: its surface still ends where it did, and so
            pieces[0].base = base  # do the weights near it (their d_s) until it is swept
        if pieces:  # a loop that opens, or a front cut in several pieces, is a split
            opened = front.closed and not pieces[0].closed
            world.fracture_events.splits += len(pieces) - 1 + int(opened)
        for piece in pieces:
            if contracted(piece, d):
                world.fracture_events.terminated += 1
                # the point it contracted to: the last patch is sampled whatever it travelled
                work.last.append(last_pairs(piece, np.arange(piece.count), piece.nodes, d, 0.0))
                _add_triangles(world, piece.crack, closing_triangles(piece), work)
                work.points.append(piece.nodes)
            else:
                kept.append(piece)
        if not pieces:
            world.fracture_events.terminated += 1
    joints: list = []
    kept, merges = merge_ends(kept, float(snap.min()),
                              lambda keep, drop: _join(world, keep, drop, work), joints,
                              lambda front: _settle(world, front, work))
    world.fracture_events.merges += merges
    for crack, triangles in joints:
        _add_triangles(world, crack, triangles, work)
    # only the fronts resampling would change (an arrested front was resampled already)
    changes = resampling_changes(kept, np.array([crack_spacing(world, f) for f in kept]))
    world.fronts = [_resampled(world, f, work) if change else f
                    for f, change in zip(kept, changes, strict=True)]
    if work.points:
        for f in world.fronts:
            work.points.append(f.nodes)
    _set_fronts(world)


def _swept_any(old: np.ndarray, new: np.ndarray, closed: bool, tolerance: float) -> bool:
    """Whether a front moving from ``old`` to ``new`` sweeps any triangle (an edge with a
    node that moved more than ``tolerance`` [m], as ``sweep_triangles`` counts)."""
    edges = len(old) if closed else len(old) - 1
    return edges > 0 and bool((np.linalg.norm(new - old, axis=1) > tolerance).any())


def _sweeps(front: CrackFront, pieces: list, leaves: bool, snap: float) -> bool:
    """Whether a moved front's surface catches up with it this step: when it leaves the
    material somewhere, when it changes (split, opened, terminated, contracting), when a
    node is due to emit its surfels (``_adapt``: travelled a surfel radius, the snapping
    distance), or when a node has moved SWEEP_LAG snapping distances from where the surface
    ends. Sweeping every step, a slow front left slivers: Fig. 12's fronts had swept 232k
    triangles of median width 0.007 node spacings by frame 10, and every query near a crack
    scanned them."""
    if leaves or len(pieces) != 1:
        return True
    piece = pieces[0]
    if piece.count != front.count or piece.closed != front.closed or contracted(piece, snap) \
            or piece.travel.max() >= snap:
        return True
    return bool((np.linalg.norm(piece.nodes - front.base, axis=1) >= SWEEP_LAG * snap).any())


def _settle(world, front: CrackFront, work: _StepWork) -> None:
    """Sweep the front's surface up to its nodes (from ``front.base``), its boundary end
    nodes a little beyond the boundary as in every sweep (``_set_targets``)."""
    d = crack_spacing(world, front)
    if not _swept_any(front.base, front.nodes, front.closed, STILL * d):
        return
    nodes, k = front.nodes, front.count
    target = nodes.copy()
    patches = np.zeros((0, 3, 3))
    if not front.closed and k >= 2:
        rows = np.array([r for r, e in ((0, front.ends[0]), (k - 1, front.ends[1])) if e < 0],
                        np.int64)
        if len(rows):
            target[rows] = _beyond(world.model.bodies[crack_body(world, front)], target[rows], d)
            # beside each such end, as a split's (``topology.split``): its inner neighbour,
            # the end node on the boundary and its target beyond it
            inner = np.where(rows == 0, 1, k - 2)
            patches = np.stack([nodes[inner], nodes[rows], target[rows]], axis=1)
    _add_triangles(world, front.crack, sweep_triangles(front.base, target, front.closed,
                                                       tolerance=STILL * d), work)
    _add_triangles(world, front.crack, patches, work)
    front.base = nodes.copy()


def _leaving(move, radius: float) -> LastPairs:
    """The last surfel pairs of the nodes of ``move`` that leave its front in this step's
    split (Pauly et al. 2005, §3.3, Fig. 5a), where they reached the surface: every node that
    reached a surface (a new end node or a discarded one) and every end node that the split
    discards. Fracture sheets are sampled when a node has travelled a surfel radius (§3.2),
    so a node that stops short of that leaves the strip it swept since its last pair open:
    where the front runs into the boundary, beside the outer surfels that straddle the
    crack and follow the other piece. (Measured on the pulled penny bar: 9 of 32,000 rays
    from inside a fragment escaped there, within 4 mm of the seam.) A node that becomes an
    end node has its pair now and starts travelling afresh."""
    front = move.front
    k = front.count
    reached = move.outside.copy()
    dropped = np.zeros(k, bool)
    if not front.closed and k >= 2:
        reached[[0, k - 1]] = False  # end nodes ride on their surface: they reach nothing
        inside = ~move.outside
        inside[[0, k - 1]] = False
        dropped[0], dropped[k - 1] = not inside[1], not inside[k - 2]
    rows = np.flatnonzero(reached | dropped)
    points = np.where(move.outside[rows, None], move.surface_point[rows], move.new[rows])
    out = last_pairs(front, rows, points, radius)
    front.travel[reached] = 0.0
    return out


def _moved(front: CrackFront, old: np.ndarray, tolerance: float) -> bool:
    """Whether some node of ``front`` moved more than ``tolerance`` [m] from ``old``."""
    return bool((np.linalg.norm(front.nodes - old, axis=1) > tolerance).any())


def _set_targets(world, moves: list, snap: np.ndarray) -> None:
    """Where each move's nodes sweep to: nodes that reached a surface to their surface
    point, at the boundary a little beyond it (half the snapping distance along the
    outward normal), so no node pair near the surface slips past the cut. One gradient
    query per body."""
    at_boundary = []
    for move in moves:
        move.target = np.where(move.outside[:, None], move.surface_point, move.new)
        at_boundary.append(np.flatnonzero(move.outside & (move.attach < 0)))
    bodies: dict[int, list[int]] = {}
    for index, (move, rows) in enumerate(zip(moves, at_boundary, strict=True)):
        if len(rows):
            bodies.setdefault(crack_body(world, move.front), []).append(index)
    for body, members in bodies.items():
        points = np.concatenate([moves[i].target[at_boundary[i]] for i in members])
        steps = np.concatenate([np.full(len(at_boundary[i]), snap[i]) for i in members])
        # the gradient's difference step is per front; one query per distinct step
        out = np.empty_like(points)
        for step in np.unique(steps):
            rows = steps == step
            out[rows] = _beyond(world.model.bodies[body], points[rows], float(step))
        start = 0
        for i in members:
            rows = at_boundary[i]
            moves[i].target[rows] = out[start:start + len(rows)]
            start += len(rows)


def _beyond(geometry, points: np.ndarray, snap: float) -> np.ndarray:
    """Points on the boundary moved half the snapping distance out along its outward normal:
    where a sweep ends at the boundary, so no node pair near the surface slips past the cut."""
    return points + 0.5 * snap * boundary_gradient(geometry, points, 1e-3 * snap)


def _resampled(world, front: CrackFront, work: _StepWork) -> CrackFront:
    """The front resampled at its surfel spacing, the patches between its old and new
    polylines added to its crack's surface."""
    patches: list = []
    out = resample_front(front, crack_spacing(world, front), patches=patches)
    _add_triangles(world, front.crack, np.asarray(patches, float).reshape(-1, 3, 3), work)
    return out


def _add_triangles(world, crack: int, triangles: np.ndarray, work: _StepWork) -> None:
    """Grow crack ``crack``'s surface by ``triangles`` (k, 3, 3), this step's change."""
    if len(triangles) == 0:
        return
    surface = world.crack_surfaces[crack]
    surface.extend(triangles)
    work.triangles.append(triangles)
    work.cracks.append(np.full(len(triangles), crack, np.int32))


def _join(world, keep: int, drop: int, work: _StepWork) -> None:
    """Two cracks' fronts merged: crack ``drop``'s surface becomes part of crack ``keep``'s
    (its sheets stay: merged fracture faces meet at a crease, §3.3), this step's triangles
    of ``drop`` too (they cut the pairs near the new front as partly cut ones of ``keep``;
    a crack with no front cuts them fully)."""
    surfaces = world.crack_surfaces
    surfaces[keep].extend(surfaces[drop].triangles)
    surfaces[drop].clear()
    for cracks in work.cracks:
        cracks[cracks == drop] = keep
    for cuts in (world.pair_cuts, world.surfel_cuts):  # partly cut pairs follow the new front
        cuts.crack[cuts.crack == drop] = keep
    world.pending_cuts.rename(drop, keep)
    log.info("crack %d merged into crack %d", drop, keep)


def _set_fronts(world) -> None:
    set_crack_fronts(world.crack_surfaces, world.fronts)


# --- initiation ---------------------------------------------------------------------------
def _initiate(world, work: _StepWork) -> None:
    """Start the cracks of this step."""
    model, nodes = world.model, world.nodes
    painted = model.control is not None and model.control.painted is not None
    if not np.isfinite(nodes.threshold).any() and not painted:
        return
    # the same number of random samples per simulated second, whatever the update interval
    sites = find_sites(world, world.fracture_rng, model.crack_samples * model.fracture_interval)
    if not sites:
        return
    cracks = all_cracks(world)
    for site in sites:
        register_crack(world, len(world.crack_surfaces), site.painted)
        _start_crack(world, site, cracks, work)
        world.fracture_events.initiated += 1
    _set_fronts(world)


def _start_crack(world, site: Site, cracks: CrackIndex, work: _StepWork,
                 radius: float | None = None) -> None:
    """A new crack at ``site``: its two sheets, its surface (the triangles from the centre
    to its circle of crack nodes) and its front, split where it sticks out of the body."""
    model, nodes = world.model, world.nodes
    body = int(nodes.body[site.node])
    spacing = float(model.crack_spacing[body])
    radius = START_RADIUS * spacing if radius is None else radius
    count = max(3, int(np.ceil(2 * np.pi * radius / spacing)))
    crack = len(world.crack_surfaces)
    front = new_front(site, crack, radius, model.bodies[body], count)
    world.crack_sheets.append(len(world.sheets))
    boundary = tuple(s.index for s in world.sheets if s.body == body and s.kind != SHEET_FRACTURE)
    for _ in (0, 1):  # each face meets the outer surface at a crease (clipped at render time)
        world.sheets.append(Sheet(index=len(world.sheets), kind=SHEET_FRACTURE, body=body,
                                  crack=crack, creases=boundary))
    centre = np.repeat(site.point[None], front.count, axis=0)
    world.crack_surfaces.append(CrackSurface(np.zeros((0, 3, 3)), normal=site.normal))
    move = classify([front], [centre], lambda f, g=model.bodies[body]: g, cracks,
                    np.array([spacing]), gradient_step=1e-3 * spacing)[0]
    _set_targets(world, [move], np.array([spacing]))  # the fan from the centre to the ring
    _add_triangles(world, crack, sweep_triangles(move.old, move.target, front.closed,
                                                 tolerance=STILL * spacing), work)
    ends: list = []
    pieces = [p for p in split(move, ends) if not contracted(p, spacing)]
    _add_triangles(world, crack, np.asarray(ends, float).reshape(-1, 3, 3), work)
    world.fronts.extend(_resampled(world, p, work) for p in pieces)
    work.points.append(front.nodes)
    log.info("crack %d starts at %s (σ₁ = %.3g Pa, %s)", crack, np.round(site.point, 4),
             site.stress, "surface" if any(not p.closed for p in pieces) else "interior")


def add_notch(world, body: int, center, normal, radius: float) -> None:
    """Cut a pre-made crack (a notch): the disc of ``radius`` [m] about ``center`` in the
    plane of ``normal``, where it lies inside the body; its rim inside the body is its
    front, free to grow."""
    nodes = world.nodes
    center = np.asarray(center, float)
    members = np.flatnonzero(nodes.body == body)
    nearest = members[np.argmin(np.linalg.norm(nodes.rest_position[members] - center, axis=1))]
    site = Site(center, np.asarray(normal, float), 0.0, int(nearest))
    work = _StepWork()
    _start_crack(world, site, all_cracks(world), work, radius)
    _set_fronts(world)
    for front in world.fronts:  # the notch faces behind the rim are cut fully
        front.travel[:] = np.inf
    _adapt(world, work)
    _fill_faces(world, world.crack_surfaces[-1], world.crack_sheets[-1], body)


def _fill_faces(world, surface: CrackSurface, sheet: int, body: int) -> None:
    """Surfel pairs on a pre-cut crack's faces (inside the body, on a grid of the surfel
    spacing), so a notch is closed like the boundary."""
    spacing = float(world.model.crack_spacing[body])
    geometry = world.model.bodies[body]
    points = []
    for tri in surface.triangles:
        e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
        steps = int(np.ceil(max(np.linalg.norm(e1), np.linalg.norm(e2)) / spacing)) + 1
        u, v = np.meshgrid(np.linspace(0, 1, steps), np.linspace(0, 1, steps))
        keep = (u + v) <= 1.0
        points.append(tri[0] + u[keep][:, None] * e1 + v[keep][:, None] * e2)
    if not points:
        return
    points = np.concatenate(points)
    points = points[geometry.signed_distance(points) < 0.0]
    if len(points) == 0:
        return
    _, unique = np.unique(np.round(points / (0.5 * spacing)), axis=0, return_index=True)
    points = points[np.sort(unique)]
    front = CrackFront(points, closed=False, crack=len(world.crack_surfaces) - 1)
    front.travel[:] = np.inf  # no direction: the surfels take the notch plane's normal
    emit_surfels(world, [front], [spacing], [surface.normal])


# --- adaptation of the discretisation -------------------------------------------------------
def _adapt(world, work: _StepWork) -> None:
    """Transparency weights and shape functions of the nodes near this step's changes, new
    fracture surfels, raised thresholds; the surfel embeddings are cut when next read
    (``surfel_cuts``). Only this step's triangles are tested against node pairs; pairs cut
    partly before follow the fronts through their recorded crossing points (``PairCuts``)."""
    nodes = world.nodes
    swept = work.swept(world)
    # the nodes near a change (this step's triangles or the fronts' nodes) take no new
    # cracks; the pairs to test against the triangles have a node within reach of one
    tested, near = near_nodes(world, [swept.triangles.mean(axis=1)], swept, more=work.points)
    cut_neighborhood(world.neighborhood, nodes.rest_position, nodes.support_radius,
                     swept, tested, world.pair_cuts)
    nodes.threshold[near] = np.inf  # the fronts own the growth here (§3.2)
    world.pending_cuts.add(work.triangles, work.cracks)
    radii = [crack_spacing(world, f) for f in world.fronts]
    emitting = [(f, r) for f, r in zip(world.fronts, radii, strict=True)
                if f.count and f.travel.max() >= r]
    emit_surfels(world, [f for f, _ in emitting], [r for _, r in emitting],
                 [world.crack_surfaces[f.crack].normal for f, _ in emitting],
                 LastPairs.concatenate(work.last))
