"""Re-referencing of highly plastic bodies (Pauly et al. 2005, §5 "Data Structures").

A fixed reference configuration serves elastic and moderately plastic materials; a body that
flows far from its rest shape (bubble gum, clay) takes its current shape as its new rest shape
when the plastic strain that flowed since its last re-reference grows past its material's
``rereference_strain`` (see ``rereference_stage``):

* X ← x̄, the affine part of x = X + u about each node, u ← x − x̄ (zero for a smooth
  deformation; see ``_smooth_positions``), V ← the body's Σ V det F (the rest volume of the
  current shape) shared out by mass (``_rest_volumes``); velocities stay; support radii
  stay (the paper's fixed supports), and every node pair the flow stretched out of reach
  gets a node between its ends (``sampling.stretch.fill_stretched_gaps``), so the body stays
  connected and its node count grows as it is drawn out;
* the plastic strain is absorbed by the new rest shape; the elastic strain is kept as a
  negative plastic strain, E_p ← −E_e', where E_e' is the strain whose stress is the old
  Cauchy stress σ = F S Fᵀ / det F, so the forces do not jump (``_pushed_elastic_strain``);
* the true strain of F is added to the tensor ``Nodes.drawn_strain``; past the material's
  ``ductile_strain`` a node's fracture threshold drops to its yield stress
  (``mechanics.ductile``);
* neighbours are found anew in the new rest space (a KD-tree, see ``sampling.rebuild``), and
  moment matrices, shape functions and stabilisation follow; nodes that now see too few
  neighbours are resampled (§4: "strong deformations ... require a dynamic adaptation");
* surfels move to their world positions and normals and grow by their largest tangential
  stretch, both from the whole derivative of the map that moves them
  (``sampling.surfel_stretch``), so a stretched surface stays closed; the body's inside
  test becomes the point-set surface of its boundary surfels (``geometry.point_shape``).

Limitation: crack surfaces live in rest space and open into two faces, so they cannot be
carried to a new rest shape by one deformation field. A body with cracks no longer
re-references (it keeps its last rest shape; fracture then proceeds in that frame).
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from phyxel.fracture.surfel_cuts import settle_surfel_cuts
from phyxel.geometry.point_shape import PointSetShape
from phyxel.mechanics import _kernels as mech
from phyxel.mechanics.ductile import accumulated_drawn_strain, ductile_stage
from phyxel.mechanics.forces import displacement_gradients
from phyxel.model import BodyGeometry
from phyxel.sampling.rebuild import rebuild_derived
from phyxel.sampling.stretch import fill_stretched_gaps
from phyxel.sampling.surfel_stretch import carry_surfels
from phyxel.state import SHEET_BOUNDARY

__all__ = ["rereference_stage", "rereference", "strain_norm", "plastic_flow",
           "cracked_bodies"]

log = logging.getLogger(__name__)

_VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))

MIN_INTERVAL = 0.25
"""A body re-references at most once in this fraction of a frame (see ``rereference_stage``)."""


def _tensor(voigt: np.ndarray) -> np.ndarray:
    out = np.empty((len(voigt), 3, 3))
    for k, (a, b) in enumerate(_VOIGT):
        out[:, a, b] = voigt[:, k]
        out[:, b, a] = voigt[:, k]
    return out


def _voigt(tensor: np.ndarray) -> np.ndarray:
    return np.stack([tensor[:, a, b] for a, b in _VOIGT], axis=1)


def strain_norm(G: np.ndarray) -> np.ndarray:
    """(n,) Frobenius norm of the Green strain E = ½(FᵀF − I), F = I + G (G (n, 3, 3))."""
    F = np.eye(3) + G
    E = 0.5 * (np.einsum("nab,nac->nbc", F, F) - np.eye(3))
    return np.sqrt(np.einsum("nab,nab->n", E, E))


def cracked_bodies(world) -> set[int]:
    """The bodies some crack has started in (a prescribed crack surface, which has no
    sheets, counts for every body)."""
    if len(world.crack_surfaces) > len(world.crack_sheets):
        return set(range(len(world.model.bodies)))
    return {int(world.sheets[world.crack_sheets[c]].body)
            for c in range(len(world.crack_surfaces))}


def plastic_flow(nodes) -> np.ndarray:
    """(n,) norm of the plastic strain that flowed since each node's last re-reference,
    |E_p − E_p,ref| (``Nodes.reference_plastic_strain``), off-diagonals counted twice."""
    flow = _tensor(nodes.plastic_strain - nodes.reference_plastic_strain)
    return np.sqrt(np.einsum("nab,nab->n", flow, flow))


def rereference_stage(world) -> bool:
    """Re-reference every uncracked body in which the plastic strain that flowed since its
    last re-reference (``plastic_flow``) exceeds its material's ``rereference_strain`` at
    some node. Returns True if any body did.

    The criterion is on the plastic flow, not on the whole strain: a re-reference only
    moves the rest shape, and keeps the elastic strain (as a negative plastic strain), so an
    elastic strain past the bound re-referenced at every step in which it lasted (the clay
    lump of ``scenes/clay_drop.toml`` hits the ground at v/c ≈ 0.27: 34 re-references in
    its impact frame, each one packing its nodes closer, until the step collapsed). And a
    body re-references at most once in MIN_INTERVAL of a frame: a few nodes crushed at a
    contact flow fast enough to pass any bound at every step, and each re-reference rebuilds
    the node graph and re-embeds the surfels. Nodes drawn past their
    ductile strain lose their strength first (``mechanics.ductile``), checked in the step
    before each fracture update, the only reader of the thresholds (every step cost 1.5 ms
    of Hencky strains at the paper's gum resolution, with the update every ~10 steps)."""
    if (world.step_count + 1) % world.model.fracture_interval == 0:
        ductile_stage(world, cracked_bodies(world))
    bound = world.model.rereference_strain
    if bound is None or not np.isfinite(bound).any():
        return False
    nodes = world.nodes
    limit = bound[nodes.material]
    if not (np.isfinite(limit).any()):
        return False
    over = np.unique(nodes.body[plastic_flow(nodes) > limit])
    if len(over) == 0:
        return False
    cracked = cracked_bodies(world)
    last = getattr(world, "last_rereference", None)
    if last is None:
        last = world.last_rereference = {}
    wait = MIN_INTERVAL * world.model.frame_time
    bodies = [int(b) for b in over if int(b) not in cracked
              and world.time - last.get(int(b), -np.inf) >= wait - 1e-12]
    if not bodies:
        return False
    rereference(world, bodies)
    for b in bodies:
        last[b] = world.time
    return True


def _smooth_positions(world, G: np.ndarray) -> np.ndarray:
    """(n, 3) each node's position as its visible neighbours' first-order expansions place it,
    x̄_i = Σ_j ŵ_ij (x_j + F_j (X_i − X_j)) (ŵ the normalised transparency weights): the
    affine part of the deformation about the node. Nodes with no visible neighbour keep x_i.

    The new rest shape is x̄, not x: the non-affine part x − x̄ (the hourglass pattern that
    point collocation does not see, only the stabilisation does) stays a displacement that the
    stabilisation keeps pulling back, instead of being frozen into the rest shape at every
    re-reference, where it would pile up into a gap between two node layers."""
    nodes, nbr = world.nodes, world.neighborhood
    source = nbr.sources()
    total = np.bincount(source, weights=nbr.transparency_weight, minlength=nodes.count)
    weight = np.divide(nbr.transparency_weight, total[source],
                       out=np.zeros_like(nbr.transparency_weight), where=total[source] > 0)
    X, x = nodes.rest_position, nodes.position
    j = nbr.indices
    guess = x[j] + np.einsum("kab,kb->ka", np.eye(3) + G[j], X[source] - X[j])
    out = np.zeros((nodes.count, 3))
    for c in range(3):
        out[:, c] = np.bincount(source, weights=weight * guess[:, c], minlength=nodes.count)
    return np.where((total > 0)[:, None], out, x)


def _rest_volumes(nodes, rows: np.ndarray, det: np.ndarray) -> np.ndarray:
    """(len(rows),) the rest volumes of the re-referenced nodes ``rows``: each body's current
    volume Σ V det F shared out in proportion to mass, so the rest density stays uniform in
    a body. Exact for a homogeneous deformation (V det F at every node).

    Not V_i det F_i node by node: where the flow leaves a node few, one-sided neighbours its
    MLS gradient is poor, and det F compounds over the re-references. In the clay drop's
    impact, ρV/m went from 1 to between −3.5 and 145 within one frame (det F of single nodes
    from −1.3 to 2.3), and a node 63 times too voluminous for its mass was 63 times too stiff
    for the time step."""
    body = nodes.body[rows]
    out = np.empty(len(rows))
    for b in np.unique(body):
        mine = body == b
        current = float(np.sum(nodes.volume[rows[mine]] * det[mine]))
        mass = nodes.mass[rows[mine]]
        out[mine] = mass * (current / float(mass.sum()))
    return out


def _pushed_elastic_strain(F: np.ndarray, elastic: np.ndarray, params: np.ndarray,
                           material: np.ndarray) -> np.ndarray:
    """(n, 3, 3) the elastic strain a node keeps when its current shape becomes its rest
    shape: the strain whose stress, in the new frame, is the Cauchy stress of the old one,
    E_e' = C⁻¹ : σ with σ = F S Fᵀ / det F and S = C : E_e (St. Venant–Kirchhoff, the
    material's λ and μ), so the forces do not jump (``mechanics/_kernels``: a node's pair
    force is V P d with P = F S; the new frame has F' = I, V' = V det F and d' = F⁻ᵀ d, so
    V' S' d' = V F S d needs S' = σ).

    Not the strain pushed forward, F⁻ᵀ E_e F⁻¹: that carries a strain, not a stress, and
    scales each principal component by λ_k⁻² where the stress scales by λ_k²/det F. A node
    crushed to 0.7 of its height at a contact had its vertical stress multiplied by four at
    each re-reference, flowed on at once, and the resting clay lump of
    ``scenes/clay_drop.toml`` re-referenced four times a frame until it broke."""
    lam = params[material, mech.LAMBDA][:, None, None]
    mu = params[material, mech.MU][:, None, None]
    eye = np.eye(3)
    trace = np.trace(elastic, axis1=1, axis2=2)[:, None, None]
    S = lam * trace * eye + 2.0 * mu * elastic
    sigma = np.einsum("nab,nbc,ndc->nad", F, S, F) / np.linalg.det(F)[:, None, None]
    trace = np.trace(sigma, axis1=1, axis2=2)[:, None, None]
    return (sigma - lam / (3.0 * lam + 2.0 * mu) * trace * eye) / (2.0 * mu)


def rereference(world, bodies: list[int]) -> None:
    """Make the current shape of ``bodies`` their rest shape (see the module docstring)."""
    settle_surfel_cuts(world)  # the surfels move with the field of this step's cracks
    nodes, surfels = world.nodes, world.surfels
    members = np.isin(nodes.body, bodies)
    rows = np.flatnonzero(members)
    G = displacement_gradients(nodes, world.neighborhood)
    F = np.eye(3) + G[rows]
    E = 0.5 * (np.einsum("nab,nac->nbc", F, F) - np.eye(3))
    elastic = E - _tensor(nodes.plastic_strain[rows])
    pushed = _pushed_elastic_strain(F, elastic, world.model.material_params,
                                    nodes.material[rows])
    # surfels first: they are carried by the old field
    chosen = np.flatnonzero(np.isin(surfels.body, bodies))
    if len(chosen):
        x, n, r = carry_surfels(world, chosen, G)
        surfels.rest_position[chosen] = x
        surfels.rest_normal[chosen] = n
        surfels.radius[chosen] = r
    old_rest = nodes.rest_position.copy()
    smooth = _smooth_positions(world, G)[rows]
    x = nodes.rest_position[rows] + nodes.displacement[rows]
    free = nodes.constraint[rows] < 0
    new_rest = np.where(free[:, None], smooth, x)
    nodes.rest_position[rows] = new_rest
    nodes.displacement[rows] = x - new_rest
    nodes.volume[rows] = _rest_volumes(nodes, rows, np.linalg.det(F))
    nodes.spacing[rows] *= np.cbrt(np.clip(np.linalg.det(F), 0.5, 2.0))
    nodes.plastic_strain[rows] = -_voigt(pushed)
    nodes.reference_plastic_strain[rows] = nodes.plastic_strain[rows]
    nodes.drawn_strain[rows] = accumulated_drawn_strain(nodes.drawn_strain[rows], F)
    bodies_geometry = list(world.model.bodies)
    for b in bodies:
        boundary = np.flatnonzero((surfels.body == b) & (surfels.kind == SHEET_BOUNDARY))
        if len(boundary) >= 4:
            shape = PointSetShape(surfels.rest_position[boundary], surfels.rest_normal[boundary],
                                  surfels.radius[boundary])
            bodies_geometry[b] = BodyGeometry(shape, np.eye(3), np.zeros(3))
    world.model = dataclasses.replace(world.model, bodies=tuple(bodies_geometry))
    touched = world.neighborhood.touched is not None
    new = fill_stretched_gaps(world, old_rest, members)
    members = np.concatenate([members, np.ones(len(new), bool)])
    rows = np.concatenate([rows, new])
    rebuild_derived(world, members, surfel_rows=chosen)
    if touched:
        world.neighborhood.touched[rows] = True
    world.rereferences = getattr(world, "rereferences", 0) + 1
    log.info("bodies %s re-referenced (max strain reached), %d nodes", bodies, len(rows))
