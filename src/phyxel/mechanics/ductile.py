"""Ductile tearing of highly plastic materials (Pauly et al. 2005, Fig. 10; O'Brien et al.
2002).

Plastic flow caps the stress near the yield stress: a fracture threshold above it is never
reached, and one below it breaks the material before it flows. So a material with a finite
``ductile_strain`` tears where it has been drawn past that true strain: the norm of the
true (Hencky) strain of the deformation it went through, accumulated as a tensor over the
re-references of its body (``Nodes.drawn_strain``, ``accumulated_drawn_strain``) plus the
strain since the last one, averaged over the node's support (``nonlocal_drawn_strain``).
There its fracture threshold drops to its uniaxial yield stress E × ``plastic_yield`` /
√(1 + 2ν²) (``exhausted_threshold``): drawn-out material can carry no more than that, and
the usual stress criterion (§3) starts the crack. A crack front in such a material then
tears through all material ahead of it that flows at that stress, whatever its drawn strain
(``tears_at_tip``: the strain at a flowing crack tip is singular), and stops where the torn
ends relax below it.
Nodes whose threshold is inf (held by a constraint or next to one, or near a crack whose
front owns the growth there) keep it.
"""

from __future__ import annotations

import numpy as np

from phyxel.mechanics import _kernels as mech

__all__ = ["exhausted_threshold", "hencky_norm", "accumulated_drawn_strain",
           "local_drawn_strain", "nonlocal_drawn_strain",
           "drawn_past_limit", "tears_at_tip", "ductile_stage"]


def exhausted_threshold(params: np.ndarray, material: np.ndarray) -> np.ndarray:
    """Fracture threshold [Pa] of material drawn past its ``ductile_strain``: its uniaxial
    yield stress σ_y = E y / √(1 + 2ν²) (params: the kernels' material table; material:
    (k,) rows). The flow rule yields where the Frobenius norm of the elastic strain reaches
    y = ``plastic_yield``; under a uniaxial stress σ (St. Venant–Kirchhoff) the strain is
    σ/E (1, −ν, −ν), of norm σ √(1 + 2ν²) / E. (E y itself is above it, 15% for ν = 0.4: a
    front in a drawn gum that flows at its yield stress, with little viscous overstress, read
    6–8 kPa against E y = 8 kPa and arrested for seven frames while the neck drew out.)"""
    lam = params[material, mech.LAMBDA]
    mu = params[material, mech.MU]
    nu = lam / (2.0 * (lam + mu))
    return params[material, mech.YOUNG] * params[material, mech.YIELD] / np.sqrt(
        1.0 + 2.0 * nu ** 2)


def _gram(F: np.ndarray) -> np.ndarray:
    return np.matmul(np.swapaxes(F, 1, 2), F)


def hencky_norm(F: np.ndarray) -> np.ndarray:
    """(n,) |ln U| (Frobenius) of F = R U (F (n, 3, 3)): the true strain of the deformation."""
    stretch2 = np.linalg.eigvalsh(_gram(F))
    return np.sqrt(np.sum((0.5 * np.log(np.maximum(stretch2, 1e-300))) ** 2, axis=1))


def _log_stretch(F: np.ndarray, rotation: bool = False):
    """ln U of F = R U (n, 3, 3), and R too if ``rotation``; 0 and I where F is not finite."""
    ln_U = np.zeros_like(F)
    R = np.broadcast_to(np.eye(3), F.shape).copy() if rotation else None
    good = np.isfinite(F).all(axis=(1, 2))
    F = F[good]
    stretch2, Q = np.linalg.eigh(_gram(F))
    log = 0.5 * np.log(np.maximum(stretch2, 1e-300))
    Qt = np.swapaxes(Q, 1, 2)
    ln_U[good] = np.matmul(Q * log[:, None, :], Qt)
    if not rotation:
        return ln_U
    R[good] = np.matmul(F, np.matmul(Q * np.exp(-log)[:, None, :], Qt))
    return ln_U, R


def _tensor(voigt: np.ndarray) -> np.ndarray:
    i, j = np.array([0, 1, 2, 1, 0, 0]), np.array([0, 1, 2, 2, 2, 1])
    out = np.empty((len(voigt), 3, 3))
    out[:, i, j] = voigt
    out[:, j, i] = voigt
    return out


def _voigt(tensor: np.ndarray) -> np.ndarray:
    return tensor[:, [0, 1, 2, 1, 0, 0], [0, 1, 2, 2, 2, 1]]


def accumulated_drawn_strain(drawn: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(n, 6) the drawn strain H (Voigt, ``Nodes.drawn_strain``) after a re-reference whose
    deformation is F = R U: H ← R (H + ln U) Rᵀ, the true strain of the whole deformation
    carried into the new rest frame (exact when the steps share principal axes). A strand
    drawn out in steps adds them up; material bent one way and back (where a sagging strand
    leaves a grip) adds nothing, as a sum of norms |ln U| would."""
    ln_U, R = _log_stretch(F, rotation=True)
    return _voigt(np.matmul(np.matmul(R, _tensor(drawn) + ln_U), np.swapaxes(R, 1, 2)))


def local_drawn_strain(world) -> np.ndarray:
    """(n,) each node's own drawn strain |H + ln U|: the true strain of the deformation its
    body went through, over the re-references (``Nodes.drawn_strain``) and since the last
    (a numba kernel: it runs before every fracture update)."""
    out = np.empty(world.nodes.count)
    mech.drawn_strain_norms(world.buffers.G, world.nodes.drawn_strain, out)
    return out


def _support_mean(world, values: np.ndarray) -> np.ndarray:
    """(n,) the mean of ``values`` (n,) over each node's support, weighted by ω'_ij s_j and
    the node itself by s_i (see ``nonlocal_drawn_strain``)."""
    nodes, nbr = world.nodes, world.neighborhood
    out = np.empty(nodes.count)
    mech.support_mean(nbr.offsets, nbr.indices, nbr.transparency_weight,
                      nodes.mass * nodes.weight_per_mass, values, out)
    return out


def nonlocal_drawn_strain(world) -> np.ndarray:
    """(n,) the drawn strain that tears a node: the mean of its own and its visible
    neighbours' ``local_drawn_strain``, weighted by ω'_ij s_j (the transparency weights, so
    no average reaches across a crack, times each node's share s of its initial sample, as
    in the MLS sums; the node itself with ω(0) = 1).

    A nonlocal average of the variable that drives the damage, as in nonlocal damage models
    (Pijaudier-Cabot and Bažant 1987): strain that softens the material localises, and a
    single node's value follows its discretisation, not the drawn material. Summed over the
    re-references, the jitter of single nodes' gradients builds up: in the bubble gum drawn
    to 1.6 times its length, the material's drawn strain is √1.5 ln 1.6 = 0.58 and the
    median node's 0.6, but a few light nodes had 1.0, and the gum tore at the first of them,
    next to a grip, at 1.7 times its length, instead of where it is drawn thinnest."""
    return _support_mean(world, local_drawn_strain(world))


def drawn_past_limit(world, rows: np.ndarray) -> np.ndarray:
    """(len(rows),) bool: the nodes ``rows`` drawn past their material's ductile strain
    (``nonlocal_drawn_strain``: accumulated over the re-references plus the current strain,
    averaged over the node's support)."""
    limit = world.model.ductile_strain
    rows = np.asarray(rows, np.int64)
    if limit is None or len(rows) == 0:
        return np.zeros(len(rows), bool)
    nodes = world.nodes
    bound = limit[nodes.material[rows]]
    out = np.zeros(len(rows), bool)
    finite = np.isfinite(bound)
    if finite.any():
        drawn = nonlocal_drawn_strain(world)[rows[finite]]
        out[finite] = drawn > bound[finite]
    return out


def tears_at_tip(world, rows: np.ndarray) -> np.ndarray:
    """(len(rows),) bool: a crack front next to the nodes ``rows`` tears through them at
    their yield stress (``exhausted_threshold``): those of a material with a finite
    ``ductile_strain``.

    The drawn strain that starts a tear (``drawn_past_limit``) is a support mean; at the tip
    of a crack in material that flows, the strain is singular (the centred fan of a
    perfectly plastic crack tip, strain ~ 1/r; the HRR field with hardening), so the
    material just ahead of a front is drawn past any finite limit as soon as it yields,
    however far the support mean is from it. The node spacing cannot resolve that zone,
    so a front reads it from the stress: it moves where the stress ahead of it reaches the
    yield stress (the material there flows) and arrests where it falls below (the torn ends
    relax). Measured in ``scenes/bubble_gum.toml`` without this rule: the front's stress
    was 7–13 kPa (yield 2 kPa), but 80% of its nodes read the material's 100 kPa, their
    support means 0.9–1.1 < 1.2, and the front crept for six frames without parting the gum."""
    rows = np.asarray(rows, np.int64)
    limit = world.model.ductile_strain
    if limit is None or len(rows) == 0:
        return np.zeros(len(rows), bool)
    return np.isfinite(limit[world.nodes.material[rows]])


def ductile_stage(world, cracked: set[int] = frozenset()) -> None:
    """Lower the fracture threshold of the breakable nodes drawn past their ductile strain,
    in the bodies not yet ``cracked``: once a body tears, its fronts carry the tear on (the
    fronts see the exhausted material through ``drawn_past_limit``), and no new crack starts
    wherever the rest of the drawn-out strand passes the limit a moment later."""
    limit = world.model.ductile_strain
    if limit is None or not np.isfinite(limit).any():
        return
    nodes = world.nodes
    lowered = exhausted_threshold(world.model.material_params, nodes.material)
    rows = np.flatnonzero(np.isfinite(nodes.threshold) & (nodes.threshold > lowered)
                          & np.isfinite(limit[nodes.material])
                          & ~np.isin(nodes.body, list(cracked)))
    exhausted = rows[drawn_past_limit(world, rows)]
    nodes.threshold[exhausted] = lowered[exhausted]
