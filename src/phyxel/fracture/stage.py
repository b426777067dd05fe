"""The fracture stage of a time step (Pauly et al. 2005, §3.2, Fig. 8): propagate the crack
fronts, then initiate new cracks where the principal stress exceeds the threshold.

WORK IN PROGRESS (issue 3): this stage runs, but ``Simulation.step`` does not call it yet
(it would go between the force update and the closing kick, as ``fracture_stage(world, dt)``).
Tried on a bar pulled apart, it cut the bar, but it also started many small cracks near the
constraints, and fronts running along the boundary grew without bound. Before it is wired in,
it needs: threshold raising after initiation, snapping, merge/terminate, stress at crack nodes
from visible nodes only, and end nodes that slide along the surface. The pure pieces it uses
(``front.py``, ``surface.py``, ``mls/transparency.py``) are tested.

Everything happens in rest space. After the fronts move, the swept triangles join their
crack's surface, the node pairs near them get new transparency weights (and the affected
nodes new shape functions), and crack nodes that moved a surfel radius emit a pair of
fracture surfels with opposite normals.

Not here yet (issue 3): the topology events (split, merge, terminate) and snapping. A front
node that leaves the solid or whose stress falls below the threshold simply stops.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.spatial import cKDTree

from phyxel.fracture.front import (
    CrackFront,
    principal_stress,
    propagation_vectors,
    resample_front,
    split_at_surface,
    sweep_triangles,
    tangents,
)
from phyxel.fracture.surface import CrackSurface
from phyxel.mechanics.forces import node_stabilization
from phyxel.mls.embedding import append_embedding, build_embedding
from phyxel.mls.transparency import cut_embedding, cut_neighborhood, nodes_near
from phyxel.mls.weights import weight
from phyxel.state import SHEET_FRACTURE, Sheet

__all__ = ["fracture_stage", "can_fracture"]

log = logging.getLogger(__name__)

STEP_CAP = 0.25
"""Largest front advance per step, as a fraction of the local node spacing (DESIGN.md)."""
EXCLUSION = 4.0
"""No new crack starts within this many support radii of an existing crack node."""


def can_fracture(model) -> bool:
    return bool(np.isfinite(model.fracture_threshold).any())


def fracture_stage(world, dt: float) -> None:
    """Propagate every front by one step Δt [s], then initiate at most one new crack."""
    changed = np.zeros(world.nodes.count, bool)
    for front in world.fronts:
        changed |= _propagate(world, front, dt)
    _split(world)
    changed |= _initiate(world)
    if changed.any():
        model = world.model
        world.buffers.stab_coef[:] = node_stabilization(
            model.stabilization, model.material_params, world.nodes, world.neighborhood)
        if world.scratch is not None:
            world.scratch.stab_coef[:] = world.buffers.stab_coef


def _tree(world) -> cKDTree:
    if world.rest_tree is None or world.rest_tree.n != world.nodes.count:
        world.rest_tree = cKDTree(world.nodes.rest_position)
    return world.rest_tree


def _stress_at(world, points: np.ndarray) -> np.ndarray:
    """(m, 6) stress at rest points by weighted averaging of the nodes whose support covers
    them (§3.2; the smoothing stabilises propagation)."""
    nodes = world.nodes
    h = nodes.support_radius
    found = _tree(world).query_ball_point(points, r=float(h.max()))
    out = np.zeros((len(points), 6))
    for p, hits in enumerate(found):
        hits = np.asarray(hits, np.int64)
        if len(hits) == 0:
            continue
        w = weight(np.linalg.norm(nodes.rest_position[hits] - points[p], axis=1) / h[hits])
        if w.sum() > 0:
            out[p] = (w[:, None] * world.buffers.stress[hits]).sum(0) / w.sum()
    return out


def _local_spacing(world, points: np.ndarray) -> np.ndarray:
    _, nearest = _tree(world).query(points)
    return world.nodes.spacing[nearest]


def _propagate(world, front: CrackFront, dt: float) -> np.ndarray:
    model, nodes = world.model, world.nodes
    surface = world.crack_surfaces[front.crack]
    sheet = world.sheets[surface_sheet(world, front.crack)]
    body, material = sheet.body, int(nodes.material[nodes.body == sheet.body][0])
    lam, v = principal_stress(_stress_at(world, front.nodes))
    inside = model.bodies[body].signed_distance(front.nodes) < 0.0
    # arrest where the stress falls below the threshold (and restart where it rises again);
    # the end nodes of an open front stay on the surface
    front.active = inside & (lam >= model.fracture_threshold[material])
    if not front.closed:
        front.active[[0, -1]] = False
    if not front.active.any():
        return np.zeros(nodes.count, bool)
    away = front.nodes - front.nodes.mean(axis=0) if front.closed else front.direction
    d = propagation_vectors(front.nodes, front.closed, lam, v, away,
                            model.crack_speed[material], model.propagation_history[material],
                            front.direction)
    step = d * dt
    cap = STEP_CAP * _local_spacing(world, front.nodes)
    length = np.linalg.norm(step, axis=1)
    step *= np.minimum(1.0, cap / np.maximum(length, 1e-300))[:, None]
    step[~front.active] = 0.0
    old = front.nodes.copy()
    front.nodes = front.nodes + step
    front.direction = np.where(front.active[:, None], d, front.direction)
    front.travel = front.travel + np.linalg.norm(step, axis=1)
    swept = sweep_triangles(old, front.nodes, front.closed)
    radius = float(model.surfel_spacing[body])
    resampled = resample_front(front, radius)
    front.nodes, front.direction = resampled.nodes, resampled.direction
    front.active, front.travel = resampled.active, resampled.travel
    surface.triangles = np.concatenate([surface.triangles, swept])
    surface.set_fronts([f for f in world.fronts if f.crack == front.crack])
    changed = _cut(world, surface, swept)
    _emit_surfels(world, front, radius)
    return changed


def _split(world) -> None:
    """Fronts that crossed the boundary split there (§3.3); fronts left outside terminate."""
    kept = []
    for front in world.fronts:
        body = world.sheets[surface_sheet(world, front.crack)].body
        geometry = world.model.bodies[body]
        inside = geometry.signed_distance(front.nodes) < 0.0
        pieces = split_at_surface(front, inside,
                                  lambda a, b, g=geometry: _surface_crossing(g, a, b))
        if len(pieces) != 1 or pieces[0] is not front:
            log.info("crack %d: front split into %d", front.crack, len(pieces))
        kept.extend(pieces)
    world.fronts = kept
    for crack, surface in enumerate(world.crack_surfaces):
        surface.set_fronts([f for f in kept if f.crack == crack])


def _surface_crossing(geometry, inside_point, outside_point, iterations: int = 30):
    """The boundary point between an inside and an outside rest point (bisection on the
    body's signed distance)."""
    a, b = np.asarray(inside_point, float), np.asarray(outside_point, float)
    for _ in range(iterations):
        mid = 0.5 * (a + b)
        if geometry.signed_distance(mid[None])[0] < 0.0:
            a = mid
        else:
            b = mid
    return 0.5 * (a + b)


def surface_sheet(world, crack: int) -> int:
    """Index of the + sheet of a crack (the − sheet follows it)."""
    return world.crack_sheets[crack]


def _cut(world, surface: CrackSurface, triangles: np.ndarray) -> np.ndarray:
    nodes = world.nodes
    near = nodes_near(triangles, nodes.rest_position, nodes.support_radius)
    return cut_neighborhood(world.neighborhood, nodes.rest_position, nodes.support_radius,
                            [surface], near)


def _initiate(world) -> np.ndarray:
    model, nodes = world.model, world.nodes
    S = world.buffers.stress
    threshold = model.fracture_threshold[nodes.material]
    bound = np.sqrt((S[:, :3] ** 2).sum(1) + 2 * (S[:, 3:] ** 2).sum(1))  # ≥ λ_max
    candidates = np.flatnonzero(bound > threshold)
    if len(candidates) == 0:
        return np.zeros(nodes.count, bool)
    lam, v = principal_stress(S[candidates])
    over = lam > threshold[candidates]
    candidates, lam, v = candidates[over], lam[over], v[over]
    if len(candidates) == 0:
        return np.zeros(nodes.count, bool)
    if world.fronts:
        existing = np.concatenate([f.nodes for f in world.fronts])
        distance, _ = cKDTree(existing).query(nodes.rest_position[candidates])
        free = distance > EXCLUSION * nodes.support_radius[candidates]
        candidates, lam, v = candidates[free], lam[free], v[free]
        if len(candidates) == 0:
            return np.zeros(nodes.count, bool)
    best = int(np.argmax(lam / threshold[candidates]))
    i, normal = candidates[best], v[best]
    crack = len(world.crack_surfaces)
    centre = nodes.rest_position[i]
    a = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    r0 = float(nodes.spacing[i])
    angles = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    ring = centre + r0 * (np.cos(angles)[:, None] * a + np.sin(angles)[:, None] * b)
    triangles = np.array([[centre, ring[k], ring[(k + 1) % 3]] for k in range(3)])
    world.crack_sheets.append(len(world.sheets))
    body = int(nodes.body[i])
    for _ in (0, 1):
        world.sheets.append(Sheet(index=len(world.sheets), kind=SHEET_FRACTURE, body=body,
                                  crack=crack))
    surface = CrackSurface(triangles, ring, front_closed=True)
    world.crack_surfaces.append(surface)
    front = CrackFront(ring, closed=True, crack=crack)
    front.travel[:] = np.inf
    world.fronts.append(front)
    log.info("crack %d starts at node %d (σ₁ = %.3g Pa)", crack, i, lam[best])
    changed = _cut(world, surface, triangles)
    _emit_surfels(world, front, float(world.model.surfel_spacing[body]))
    return changed


def _emit_surfels(world, front: CrackFront, radius: float) -> None:
    """A surfel pair (opposite normals, the crack's two sheets) at every crack node that moved
    at least a surfel radius since its last pair (§3.2, Fig. 3)."""
    emit = front.active & (front.travel >= radius)
    if not emit.any():
        return
    t = tangents(front.nodes, front.closed)[emit]
    d = front.direction[emit]
    normal = np.cross(t, d)
    length = np.linalg.norm(normal, axis=1)
    fallback = length < 1e-12
    if fallback.any():  # a new crack: the plane of its initial triangles
        tri = world.crack_surfaces[front.crack].triangles[0]
        plane = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        normal[fallback] = plane
        length[fallback] = np.linalg.norm(plane)
    normal /= length[:, None]
    points = front.nodes[emit]
    sheet = world.crack_sheets[front.crack]
    body = world.sheets[sheet].body
    positions = np.concatenate([points, points])
    normals = np.concatenate([normal, -normal])
    count = len(positions)
    world.surfels.append(rest_position=positions, rest_normal=normals,
                         radius=np.full(count, radius),
                         sheet=np.repeat([sheet, sheet + 1], len(points)),
                         kind=np.full(count, SHEET_FRACTURE), body=np.full(count, body))
    nodes = world.nodes
    probe = positions + 1e-3 * radius * normals  # each surfel sees only its own side
    more = build_embedding(probe, np.full(count, body), nodes.rest_position,
                           nodes.support_radius, nodes.body)
    cut_embedding(more, probe, nodes.rest_position, nodes.support_radius,
                  world.crack_surfaces)
    world.embedding = append_embedding(world.embedding, more)
    front.travel[emit] = 0.0
