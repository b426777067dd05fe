"""Dynamic resampling of the simulation nodes (Pauly et al. 2005, §4, Fig. 7).

Ω_i = Σ_j ω'_ij / ω_ij is the number of nodes node i sees, each counted by how transparent
the cracks leave it. Where Ω_i falls below Ω_min (cracks passing, or a re-referenced body
stretched thin), ⌈Ω_min − Ω_i⌉ nodes are inserted in the support of i, inside the solid and
on i's side of every crack (the rest segment from i to each new node crosses no crack
triangle, and a new node sees no node that i sees through a crack, ``inherit_cuts``). The
mass and volume of i are split evenly among i and its new nodes, and their support radii
scale as (k + 1)^(-1/3), which keeps m ∝ ρ h³ (Müller et al. 2004), down to a minimum
support radius that stops the splitting near crack faces. New nodes take the displacement
and velocity of the MLS field at their rest position (``take_field``: exact for affine
fields; velocities shifted so linear momentum is kept exactly) and i's plastic strain.
Global mass is conserved exactly.

"Re-sampling due to fracturing is triggered by the crack nodes passing through the solid"
(§4): a node is split once the front has passed its support, not while it passes
(``front_passing``), so that new nodes do not measure the opening of a crack whose pairs
are still partly transparent.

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
from phyxel.sampling.rebuild import rebuild_derived
from phyxel.sampling.supports import adapted_supports

__all__ = ["resample_stage", "resample", "deficient_nodes", "inside_body", "take_field",
           "linear_fit", "MAX_PASSES"]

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
    split &= ~front_passing(world, rows)
    counts = np.ceil(floor[split] - omega[split] - 1e-9).astype(np.int64)
    return rows[split], np.clip(counts, 1, math.ceil(omega_min))


def front_passing(world, rows: np.ndarray) -> np.ndarray:
    """(len(rows),) bool: a crack front is passing through the support of each node: one of
    its pairs is cut only partly (``mls.transparency.PairCuts``: the crossing lies within
    κh/2 of a front, where ω' = ω(r/h + (2 d_s/κh)²) still depends on where the front is)."""
    nbr = world.neighborhood
    partial = world.pair_cuts.crack >= 0
    rows = np.asarray(rows, np.int64)
    if not partial.any() or len(rows) == 0:
        return np.zeros(len(rows), bool)
    per_row = np.bincount(nbr.sources()[partial], minlength=world.nodes.count)
    return per_row[rows] > 0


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
    offset = points - nodes.rest_position[owner]
    share_mass = nodes.mass[parents] / pieces
    share_volume = nodes.volume[parents] / pieces
    rows = {name: nodes._view(name)[owner].copy() for name in nodes._columns}
    rows["rest_position"] = points
    rows["origin"] = nodes.origin[owner] + offset
    rows["mass"] = share_mass[local]
    rows["volume"] = share_volume[local]
    rows["support_radius"] = radius[local]
    rows["spacing"] = nodes.spacing[owner] * pieces[local] ** (-1.0 / 3.0)
    rows["contact_radius"] = np.minimum(nodes.contact_radius[owner], rows["spacing"])
    rows["constraint"] = np.full(len(points), -1)
    # the parent keeps what is left, so the family's total mass is the parent's exactly
    nodes.mass[parents] -= (pieces - 1) * share_mass
    nodes.volume[parents] -= (pieces - 1) * share_volume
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


FIT_RCOND = 1e-3
"""A new node's linear fit is trusted when its (dimensionless) normal matrix has
cond ≤ 1/FIT_RCOND (the bound ``mls.neighborhood.RCOND`` puts on moment matrices); where the
nodes it sees do not span 3D (a sliver between cracks) it takes its parent's expansion."""


def _pairs_of(offsets: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR pair indices of ``rows`` and the position in ``rows`` of each pair's row."""
    counts = offsets[rows + 1] - offsets[rows]
    start = np.repeat(offsets[rows] - (np.cumsum(counts) - counts), counts)
    return start + np.arange(counts.sum()), np.repeat(np.arange(len(rows)), counts)


def _lifted_inverse(M: np.ndarray, rcond: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverses of the symmetric (k, m, m) ``M`` with eigenvalues below rcond·λ_max lifted
    to it, and the (k,) bool mask of the matrices that needed no lifting."""
    lam, vec = np.linalg.eigh(M)
    top = np.maximum(lam[:, -1:], 1e-300)
    fine = lam[:, 0] >= rcond * top[:, 0]
    lam = np.maximum(lam, rcond * top)
    return np.einsum("kab,kb,kcb->kac", vec, 1.0 / lam, vec), fine


def linear_fit(offsets: np.ndarray, indices: np.ndarray, weight: np.ndarray,
               rest_position: np.ndarray, support_radius: np.ndarray, values: np.ndarray,
               rows: np.ndarray, skip: np.ndarray,
               through_node: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The weighted least-squares linear fit f(X) ≈ a_i + B_i (X − X_i) of the nodal
    ``values`` (n, c) over the neighbours j of each node i in ``rows`` (CSR ``offsets``,
    ``indices``, pair weights ``weight`` (nnz,)), leaving out the nodes in the (n,) bool
    mask ``skip``: min Σ_j w_ij |f_j − a_i − B_i X_ij|²; with ``through_node`` a_i is the
    node's own value and only B_i is fitted (the MLS gradient, Pauly et al. 2005, eq. 2).
    Returns a (len(rows), c), B (len(rows), c, 3) and the (len(rows),) bool mask of the fits
    whose normal matrix has cond ≤ 1/FIT_RCOND (the others are regularised).

    Without ``through_node`` it is the moving least squares approximation of the field at
    X_i with a linear basis (Müller et al. 2004, §3): exact for affine fields, and the MLS
    gradient Σ_j (f_j − a_i) d_ijᵀ of node i with these weights is then B_i."""
    rows = np.asarray(rows, np.int64)
    pairs, owner = _pairs_of(offsets, rows)
    j = indices[pairs]
    w = np.where(skip[j], 0.0, weight[pairs])
    h = support_radius[rows[owner], None]
    basis = np.ones((len(pairs), 4))
    basis[:, 1:] = (rest_position[j] - rest_position[rows[owner]]) / h
    f = values[j]
    if through_node:
        basis = basis[:, 1:]
        f = f - values[rows[owner]]
    size = basis.shape[1]
    M = np.zeros((len(rows), size, size))
    R = np.zeros((len(rows), size, values.shape[1]))
    np.add.at(M, owner, w[:, None, None] * basis[:, :, None] * basis[:, None, :])
    np.add.at(R, owner, w[:, None, None] * basis[:, :, None] * f[:, None, :])
    inverse, fine = _lifted_inverse(M, FIT_RCOND)
    coefficients = np.einsum("kab,kbc->kac", inverse, R)
    if through_node:
        a = values[rows].copy()
        slope = coefficients
    else:
        a, slope = coefficients[:, 0], coefficients[:, 1:]
    B = np.swapaxes(slope, 1, 2) / support_radius[rows, None, None]
    return a, B, fine


def inherit_cuts(world, new: np.ndarray, parent: np.ndarray) -> None:
    """New nodes see no node their parent sees through a crack: a pair (i, j) of a new node
    i, or (j, i), is cut for good where its parent's pair (p, j), or (j, p), is. Both sides
    of i's pairs are tested against the crack triangles (``rebuild_derived``), but a new node
    lies up to PLACEMENT_RADIUS of a support away from its parent, and its segments can pass
    round the edge of a crack that cuts its parent's (where the swept surface ends behind a
    slow front, or meets the outer surface): in the twisted bar (Fig. 11) such new nodes
    weighed nodes across a crack opened by centimetres and started at Green strains of
    1-15 (their parents' 0.5). With the parent's cuts, a new node sees one side, as the
    parent does (§4: new nodes go on the parent's side of every crack). Refreshes the shape
    functions of the rows whose pairs were cut."""
    nodes, nbr = world.nodes, world.neighborhood
    n = nodes.count
    if len(new) == 0 or nbr.pair_count == 0:
        return
    source = nbr.sources()
    keys = source * n + nbr.indices
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]

    def pair_of(i, j):
        at = np.minimum(np.searchsorted(sorted_keys, i * n + j), len(order) - 1)
        return np.where(sorted_keys[at] == i * n + j, order[at], -1)

    def cut_for_good(k):
        return (k >= 0) & (nbr.transparency_weight[np.maximum(k, 0)] <= 0.0) \
            & (nbr.weight[np.maximum(k, 0)] > 0.0)

    parent_of = np.full(n, -1, np.int64)
    parent_of[new] = parent
    own, owner = _pairs_of(nbr.offsets, np.asarray(new, np.int64))
    outward = own[cut_for_good(pair_of(parent[owner], nbr.indices[own].astype(np.int64)))]
    incoming = np.flatnonzero(parent_of[nbr.indices] >= 0)
    inward = incoming[cut_for_good(pair_of(source[incoming],
                                           parent_of[nbr.indices[incoming]]))]
    pairs = np.concatenate([outward, inward])
    pairs = pairs[nbr.transparency_weight[pairs] > 0.0]
    if len(pairs) == 0:
        return
    nbr.transparency_weight[pairs] = 0.0
    world.pair_cuts.crack[pairs] = -1
    rows = np.zeros(n, bool)
    rows[source[pairs]] = True
    nbr.refresh(nodes.rest_position, rows)


def take_field(world, new: np.ndarray, parent: np.ndarray) -> None:
    """Displacement and velocity of the new nodes ``new`` (parent ``parent`` each) from the
    field of the nodes they see: the MLS linear fit at their rest position over their
    neighbours (``linear_fit``, weighted by the MLS weights w̃ of the rebuilt neighbourhood,
    so the cracks cut it as they cut the node's shape functions; the other new nodes left
    out). Where those neighbours do not span 3D, the parent's expansion
    u_p + G_p (X − X_p), with G_p its MLS gradient over the nodes it sees (its own fit,
    also where the parent is passive, ``Neighborhood.refresh``).

    A new node then starts in the local deformation, with the strain its own shape functions
    measure and no non-affine residual to spring back from. The parent's expansion alone is
    the same for smooth fields but not near a crack front, where new nodes go (§4): there a
    new node sees nodes around the front that its parent sees through the crack, and the
    parent's G is one side's gradient (and once was one the stiffness cap scaled down, wrong
    for a rotation): in the twisted bar (Fig. 11) new nodes started at 5–30× their parent's
    strain energy density and, light, rang at tens of m/s until the run blew up.

    Linear momentum is kept exactly: each family (parent and its new nodes, which share the
    parent's mass) moves by one velocity shift that cancels what the fit added."""
    if len(new) == 0:
        return
    nodes, nbr = world.nodes, world.neighborhood
    skip = np.zeros(nodes.count, bool)
    skip[new] = True
    values = np.concatenate([nodes.displacement, nodes.velocity], axis=1)
    X, h = nodes.rest_position, nodes.support_radius
    weight = nbr.mls_weight
    fitted, _, fine = linear_fit(nbr.offsets, nbr.indices, weight, X, h, values, new, skip)
    if not fine.all():
        families, local = np.unique(parent[~fine], return_inverse=True)
        _, G, _ = linear_fit(nbr.offsets, nbr.indices, weight, X, h, values, families, skip,
                             through_node=True)
        offset = X[new[~fine]] - X[parent[~fine]]
        fitted[~fine] = values[parent[~fine]] + np.einsum("kab,kb->ka", G[local], offset)
    added = nodes.mass[new, None] * (fitted[:, 3:] - nodes.velocity[parent])
    nodes.displacement[new] = fitted[:, :3]
    nodes.velocity[new] = fitted[:, 3:]
    families, local = np.unique(parent, return_inverse=True)
    excess = np.zeros((len(families), 3))
    np.add.at(excess, local, added)
    family_mass = nodes.mass[families].copy()
    np.add.at(family_mass, local, nodes.mass[new])
    shift = excess / family_mass[:, None]
    nodes.velocity[new] -= shift[local]
    nodes.velocity[families] -= shift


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
        first = world.nodes.count
        changed, owner = _split(world, parents[order], counts[order], rng)
        if not changed.any():
            break
        lineage.append(owner)
        rebuild_derived(world, changed)
        inherit_cuts(world, np.arange(first, world.nodes.count), owner)
        take_field(world, np.arange(first, world.nodes.count), owner)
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
