"""A change of shape functions at a fixed displacement adds no elastic energy.

Cutting a body at a fixed displacement field cannot raise its strain energy: the strain away
from the cut is unchanged and the cut removes material. The discrete measurement can: a node
whose pairs a crack cuts fits its gradient to fewer, one-sided neighbours, and for a strongly
non-affine field (a bar twisted through 200°, Fig. 11) that fit reads a larger strain than the
centred one (measured: cuts at the grips raised single nodes from 1.6 to 7.9 J, and the sum
over a frame by up to 130 J, which the bar then threw off as debris).

So when a fracture update changes a node's d_ij and its new strain would store more energy
(per volume, St. Venant–Kirchhoff) than its old one, the node keeps its old elastic strain:
the difference of the two measured Green strains is added to its plastic strain E_p, which
for a brittle material (no yield) is otherwise zero, and which plastic flow (O'Brien et al.
2002) treats as any plastic strain. Where the new strain stores less, it is taken as it is:
that is the energy the crack releases. The test is on the density, not on the node's
energy: a node cut stiffer than the cap also has its energy weighted down
(``Neighborhood.stiffness_weight``), which must not license a larger strain.
"""

from __future__ import annotations

import numpy as np

from phyxel._jit import njit, njit_parallel, prange
from phyxel.mechanics._kernels import LAMBDA, MU
from phyxel.mls._kernels import nodal_gradient

__all__ = ["keep_energy_across_cuts"]


def keep_energy_across_cuts(world, update, gradients: np.ndarray) -> int:
    """Run ``update()`` (a fracture update, which may refresh shape functions) at the current
    displacement, whose gradients are ``gradients`` ((n, 3, 3), the step's force evaluation),
    then offset E_p of the nodes whose refreshed d_ij would raise their energy density.
    Returns the number of nodes offset."""
    nbr, nodes = world.neighborhood, world.nodes
    before = gradients.copy()
    nbr.refreshed = np.zeros(nodes.count, bool)
    try:
        update()
        rows = np.flatnonzero(nbr.refreshed)
    finally:
        nbr.refreshed = None
    if len(rows) == 0 or world.neighborhood is not nbr:  # (a rebuild starts afresh)
        return 0
    return int(_keep(rows, nbr.offsets, nbr.indices, nbr.d, nbr.transparency_weight,
                     nodes.displacement, before, nodes.material, world.model.material_params,
                     nodes.plastic_strain))


@njit_parallel
def _keep(rows, offsets, indices, d, w, u, G_before, material, params, plastic_strain):
    kept = np.zeros(len(rows), np.int64)
    for r in prange(len(rows)):
        i = rows[r]
        g = nodal_gradient(i, offsets[i], offsets[i + 1], indices, d, w, u)
        old = _green(G_before[i, 0, 0], G_before[i, 0, 1], G_before[i, 0, 2],
                     G_before[i, 1, 0], G_before[i, 1, 1], G_before[i, 1, 2],
                     G_before[i, 2, 0], G_before[i, 2, 1], G_before[i, 2, 2])
        new = _green(g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8])
        lam = params[material[i], LAMBDA]
        mu = params[material[i], MU]
        p = plastic_strain[i]
        if _density(new, p, lam, mu) > _density(old, p, lam, mu):
            for c in range(6):
                plastic_strain[i, c] += new[c] - old[c]
            kept[r] = 1
    return kept.sum()


@njit(inline="always")
def _green(g00, g01, g02, g10, g11, g12, g20, g21, g22):
    """Green strain ½(FᵀF − I) of F = I + G, Voigt order."""
    f00, f11, f22 = 1.0 + g00, 1.0 + g11, 1.0 + g22
    e = np.empty(6)
    e[0] = 0.5 * (f00 * f00 + g10 * g10 + g20 * g20 - 1.0)
    e[1] = 0.5 * (g01 * g01 + f11 * f11 + g21 * g21 - 1.0)
    e[2] = 0.5 * (g02 * g02 + g12 * g12 + f22 * f22 - 1.0)
    e[3] = 0.5 * (g01 * g02 + f11 * g12 + g21 * f22)
    e[4] = 0.5 * (f00 * g02 + g10 * g12 + g20 * f22)
    e[5] = 0.5 * (f00 * g01 + g10 * f11 + g20 * g21)
    return e


@njit(inline="always")
def _density(e, p, lam, mu):
    """St. Venant–Kirchhoff energy density of the elastic strain e − p [J/m³]."""
    e0, e1, e2 = e[0] - p[0], e[1] - p[1], e[2] - p[2]
    e3, e4, e5 = e[3] - p[3], e[4] - p[4], e[5] - p[5]
    tr = e0 + e1 + e2
    return 0.5 * lam * tr * tr + mu * (e0 * e0 + e1 * e1 + e2 * e2
                                       + 2.0 * (e3 * e3 + e4 * e4 + e5 * e5))
