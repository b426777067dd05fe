"""Ductile tearing of highly plastic materials (Pauly et al. 2005, Fig. 10; O'Brien et al.
2002).

Plastic flow caps the stress near the yield stress: a fracture threshold above it is never
reached, and one below it breaks the material before it flows. So a material with a finite
``ductile_strain`` tears where it has been drawn past that true strain: the Hencky strain
norm |ln U| (F = R U) summed over the re-references of its body (``Nodes.drawn_strain``) plus
the strain since the last one. There its fracture threshold drops to its yield stress
E × ``plastic_yield`` (``exhausted_threshold``): drawn-out material can carry no more than
that; for crack initiation at the nodes and for the crack fronts alike, so the usual stress
criterion (§3) starts the crack and drives it through the part that is still being drawn,
and stops it where the torn ends relax.
Nodes whose threshold is inf (held by a constraint or next to one, or near a crack whose
front owns the growth there) keep it.
"""

from __future__ import annotations

import numpy as np

from phyxel.mechanics import _kernels as mech

__all__ = ["exhausted_threshold", "hencky_norm", "drawn_past_limit", "ductile_stage"]


def exhausted_threshold(params: np.ndarray, material: np.ndarray) -> np.ndarray:
    """Fracture threshold [Pa] of material drawn past its ``ductile_strain``: its yield
    stress E × plastic_yield (params: the kernels' material table; material: (k,) rows)."""
    return params[material, mech.YOUNG] * params[material, mech.YIELD]


def hencky_norm(F: np.ndarray) -> np.ndarray:
    """(n,) |ln U| (Frobenius) of F = R U (F (n, 3, 3)): the true strain of the deformation."""
    stretch2 = np.linalg.eigvalsh(np.einsum("nab,nac->nbc", F, F))
    return np.sqrt(np.sum((0.5 * np.log(np.maximum(stretch2, 1e-300))) ** 2, axis=1))


def drawn_past_limit(world, rows: np.ndarray) -> np.ndarray:
    """(len(rows),) bool: the nodes ``rows`` drawn past their material's ductile strain
    (accumulated over the re-references plus the current strain)."""
    limit = world.model.ductile_strain
    rows = np.asarray(rows, np.int64)
    if limit is None or len(rows) == 0:
        return np.zeros(len(rows), bool)
    nodes = world.nodes
    bound = limit[nodes.material[rows]]
    out = np.zeros(len(rows), bool)
    finite = np.isfinite(bound)
    if finite.any():
        at = rows[finite]
        G = world.buffers.G[at]
        drawn = nodes.drawn_strain[at] + hencky_norm(np.eye(3) + G)
        out[finite] = drawn > bound[finite]
    return out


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
