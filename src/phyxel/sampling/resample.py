"""Dynamic resampling of the simulation nodes (Pauly et al. 2005, §4, Fig. 7).

Ω_i = Σ_j ω'_ij / ω_ij is the number of nodes node i sees, each counted by how transparent
the cracks leave it. Where Ω_i falls below Ω_min (cracks passing, or a re-referenced body
stretched thin), ⌈Ω_min − Ω_i⌉ nodes are inserted in the support of i, inside the solid and
on i's side of every crack (the rest segment from i to each new node crosses no crack
triangle). The mass and volume of i are split evenly among i and its new nodes, and their
support radii scale as (k + 1)^(-1/3), which keeps m ∝ ρ h³ (Müller et al. 2004), down to a
minimum support radius that stops the splitting near crack faces. New nodes take the
displacement and velocity of the MLS field at their rest position (the first-order expansion
about i, exact for affine fields; velocities shifted so linear momentum is kept exactly) and
i's plastic strain. Global mass is conserved exactly.

A deviation from the letter of §4: a node is held to min(Ω_min, its Ω in the initial
sampling), so corners and edges, which see fewer than Ω_min nodes from the start, are not
refined until something lowers their Ω further.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from types import SimpleNamespace

import numpy as np

from phyxel.fracture.queries import crack_crossings
from phyxel.fracture.surface import CrackSet
from phyxel.fracture.surfel_cuts import settle_surfel_cuts
from phyxel.integrate import timestep
from phyxel.mechanics import _kernels as mech
from phyxel.mls._kernels import displacement_gradients as field_gradients
from phyxel.sampling.rebuild import rebuild_derived
from phyxel.sampling.supports import adapted_supports

__all__ = ["resample_stage", "resample", "deficient_nodes", "inside_body", "MAX_PASSES"]

log = logging.getLogger(__name__)

MAX_PASSES = 8
"""Resampling passes per stage (new nodes are checked again; each pass shrinks supports)."""
PLACEMENT_RADIUS = 0.6
"""New nodes lie within this fraction of the parent's new support radius."""
SEPARATION = 0.2
"""...and at least this fraction of it from every other node."""
CANDIDATES = 24
"""Random candidate positions per new node."""


def deficient_nodes(world, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nodes among ``rows`` to split and how many nodes each gets: Ω_i below
    min(Ω_min, initial Ω_i), support above the body's minimum radius, not held by a
    constraint. Returns (parents, counts)."""
    nodes, model = world.nodes, world.model
    omega_min = model.resample_omega
    rows = np.asarray(rows, np.int64)
    if omega_min <= 0 or len(rows) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    omega = world.neighborhood.omega()[rows]
    floor = np.minimum(omega_min, nodes.initial_omega[rows])
    h_min = model.min_support_radius[nodes.body[rows]]
    split = ((omega < floor - 1e-9) & (nodes.support_radius[rows] > h_min * (1 + 1e-9))
             & (nodes.constraint[rows] < 0))
    counts = np.ceil(floor[split] - omega[split] - 1e-9).astype(np.int64)
    return rows[split], np.clip(counts, 1, math.ceil(omega_min))


def inside_body(world, points: np.ndarray, body: np.ndarray) -> np.ndarray:
    """(len(points),) bool: rest points inside the solid of their ``body`` (signed distance)."""
    inside = np.zeros(len(points), bool)
    for b in np.unique(body):
        rows = body == b
        inside[rows] = world.model.bodies[b].signed_distance(points[rows]) < 0.0
    return inside


def _place(world, parents: np.ndarray, counts: np.ndarray, radius: np.ndarray,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Rest positions of the new nodes: for each parent, candidates uniform in the ball of
    PLACEMENT_RADIUS × its new support; those outside the solid, across a crack from the
    parent or crowding another node are dropped; of the rest, each new node takes the one
    farthest from every node so far (it fills the emptiest part of the support). Returns
    positions (N, 3) and their parent (N,)."""
    nodes = world.nodes
    X = nodes.rest_position
    per = CANDIDATES * counts
    owner = np.repeat(np.arange(len(parents)), per)
    direction = rng.normal(size=(len(owner), 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    reach = PLACEMENT_RADIUS * radius[owner] * rng.random(len(owner)) ** (1.0 / 3.0)
    start = X[parents[owner]]
    points = start + reach[:, None] * direction
    body = nodes.body[parents[owner]]
    ok = inside_body(world, points, body)
    cracks = CrackSet(world.crack_surfaces)
    if len(cracks) and ok.any():
        rows = np.flatnonzero(ok)
        t, _, _ = crack_crossings(cracks, start[rows], points[rows], np.full(len(rows), -1))
        ok[rows[np.isfinite(t)]] = False
    gap, _ = world.rest_tree.query(points)
    ok &= gap > SEPARATION * radius[owner]
    chosen, chosen_parent = [], []
    bounds = np.zeros(len(parents) + 1, np.int64)
    np.cumsum(per, out=bounds[1:])
    for p in range(len(parents)):
        cand = np.arange(bounds[p], bounds[p + 1])[ok[bounds[p]:bounds[p + 1]]]
        if len(cand) == 0:
            continue
        free = gap[cand].copy()
        for _ in range(counts[p]):
            best = int(np.argmax(free))
            if free[best] <= SEPARATION * radius[p]:
                break
            chosen.append(points[cand[best]])
            chosen_parent.append(parents[p])
            free = np.minimum(free, np.linalg.norm(points[cand] - points[cand[best]], axis=1))
    if not chosen:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    return np.array(chosen), np.array(chosen_parent, np.int64)


def _split(world, parents: np.ndarray, counts: np.ndarray,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Insert the new nodes of ``parents``; returns the (n,) bool mask of new and resized
    nodes (none when no position was acceptable) and the parent of each new node."""
    nodes = world.nodes
    body = nodes.body[parents]
    radius = np.maximum(world.model.min_support_radius[body],
                        nodes.support_radius[parents] * (counts + 1.0) ** (-1.0 / 3.0))
    points, owner = _place(world, parents, counts, radius, rng)
    if len(points) == 0:
        return np.zeros(nodes.count, bool), owner
    local = np.searchsorted(parents, owner)
    pieces = np.bincount(local, minlength=len(parents)) + 1  # parent + its new nodes
    split = pieces > 1
    parents, pieces, radius = parents[split], pieces[split], radius[split]
    local = np.searchsorted(parents, owner)
    nbr = world.neighborhood
    G = np.empty((nodes.count, 3, 3))
    L = np.empty((nodes.count, 3, 3))
    field_gradients(nbr.offsets, nbr.indices, nbr.d, nbr.transparency_weight,
                    nodes.displacement, G)
    field_gradients(nbr.offsets, nbr.indices, nbr.d, nbr.transparency_weight,
                    nodes.velocity, L)
    offset = points - nodes.rest_position[owner]
    share_mass = nodes.mass[parents] / pieces
    share_volume = nodes.volume[parents] / pieces
    velocity = nodes.velocity[owner] + np.einsum("kab,kb->ka", L[owner], offset)
    # linear momentum of each family kept exactly: the first-order velocity terms of the
    # new nodes are spread as a uniform correction over the family (parent included)
    excess = np.zeros((len(parents), 3))
    np.add.at(excess, local, velocity - nodes.velocity[owner])
    correction = excess / pieces[:, None]
    rows = {name: nodes._view(name)[owner].copy() for name in nodes._columns}
    rows["rest_position"] = points
    rows["origin"] = nodes.origin[owner] + offset
    rows["displacement"] = nodes.displacement[owner] + np.einsum("kab,kb->ka", G[owner], offset)
    rows["velocity"] = velocity - correction[local]
    rows["mass"] = share_mass[local]
    rows["volume"] = share_volume[local]
    rows["support_radius"] = radius[local]
    rows["spacing"] = nodes.spacing[owner] * pieces[local] ** (-1.0 / 3.0)
    rows["contact_radius"] = np.minimum(nodes.contact_radius[owner], rows["spacing"])
    rows["constraint"] = np.full(len(points), -1)
    # the parent keeps what is left, so the family's total mass is the parent's exactly
    nodes.mass[parents] -= (pieces - 1) * share_mass
    nodes.volume[parents] -= (pieces - 1) * share_volume
    nodes.velocity[parents] -= correction
    before = nodes.support_radius[parents].copy()
    nodes.support_radius[parents] = radius
    nodes.spacing[parents] *= pieces ** (-1.0 / 3.0)
    new = nodes.append(**rows)
    # the radii shrink only as far as the nodes around allow (``sampling.supports``)
    family = np.concatenate([parents, new])
    floor = np.minimum(world.model.resample_omega, nodes.initial_omega[family])
    nodes.support_radius[family] = adapted_supports(
        nodes.rest_position, family, floor, nodes.support_radius[family],
        np.concatenate([before, before[local]]))
    changed = np.zeros(nodes.count, bool)
    changed[new] = True
    changed[parents] = True
    return changed, owner


def resample(world, rows: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Split the deficient nodes among ``rows`` and then the new nodes, pass after pass,
    until every checked node above the minimum radius has Ω ≥ min(Ω_min, initial Ω) or
    MAX_PASSES ran out. Returns the parent of each added node (the added nodes are the last
    rows, in order)."""
    start = world.nodes.count
    lineage = []
    for _ in range(MAX_PASSES):
        parents, counts = deficient_nodes(world, rows)
        if len(parents) == 0:
            break
        # the embeddings carried over must be cut first (nothing before reads them: while a
        # tear runs, settling at every check, most of which split nothing, was most of the
        # frame)
        settle_surfel_cuts(world)
        order = np.argsort(parents)
        changed, owner = _split(world, parents[order], counts[order], rng)
        if not changed.any():
            break
        lineage.append(owner)
        rebuild_derived(world, changed)
        rows = np.flatnonzero(changed)
    added = world.nodes.count - start
    if added:
        log.info("resampling: %d nodes added (now %d)", added, world.nodes.count)
        keep_stable(world)
    return np.concatenate(lineage) if lineage else np.zeros(0, np.int64)


LIGHTER = 0.8
"""The stable step is measured again when the lightest node is this much lighter than at
the last measurement."""


def keep_stable(world, measure: bool = False) -> None:
    """Shrink the time step if new nodes made the discretisation stiffer than it allows.

    A new node has a fraction of its parent's mass but its neighbours' shape functions count
    it fully, so its frequency grows as 1/√(its mass): the leap-frog limit 2/ω_max is measured
    again (power iteration on the force operator, as at start) whenever the lightest node got
    lighter (or ``measure`` says so: a re-referenced body packs its nodes closer across the
    stretch), and the step becomes cfl × that limit, still a divisor of a frame."""
    model, nodes = world.model, world.nodes
    lightest = float(nodes.mass.min())
    if not measure and world.measured_mass is not None and lightest > LIGHTER * world.measured_mass:
        return
    world.measured_mass = lightest
    # the operator about the rest state without plastic strain: with E_p ≠ 0 (after a
    # re-reference) the force at zero displacement is not zero and the linearisation breaks
    probe = SimpleNamespace(count=nodes.count, constraint=nodes.constraint,
                            rest_position=nodes.rest_position, volume=nodes.volume,
                            material=nodes.material, mass=nodes.mass, spacing=nodes.spacing,
                            plastic_strain=np.zeros_like(nodes.plastic_strain))
    omega = timestep.max_frequency(probe, world.neighborhood, model.material_params,
                                   world.buffers.stab_coef)
    stable = timestep.stable_time_step(omega, float(model.material_params[:, mech.DAMPING].max()))
    if model.cfl * stable >= model.time_step:
        return
    substeps = max(1, math.ceil(model.frame_time / (model.cfl * stable) - 1e-9))
    time_step = model.frame_time / substeps
    # a shorter step: more steps fit in one fracture update (k Δt stays within the cap)
    interval = max(1, int(model.fracture_interval * model.time_step / time_step))
    world.model = dataclasses.replace(model, time_step=time_step, substeps=substeps,
                                      stable_time_step=stable, fracture_interval=interval)
    log.info("resampling: time step now %.3g s (%d per frame)", world.model.time_step, substeps)


def resample_stage(world) -> bool:
    """The resample stage of a step (§4, Fig. 8): check the nodes whose shape functions the
    cracks (or a re-reference) changed since the last check. Returns True if nodes were
    added."""
    if world.model.resample_omega <= 0:
        return False
    nbr = world.neighborhood
    if nbr.touched is None:
        nbr.touched = np.zeros(world.nodes.count, bool)
        return False
    rows = np.flatnonzero(nbr.touched)
    nbr.touched[:] = False
    if len(rows) == 0:
        return False
    return len(resample(world, rows, world.resample_rng)) > 0
