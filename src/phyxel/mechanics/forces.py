"""Internal elastic, volume, damping and stabilisation forces (launcher for the kernels).

Pauly et al. 2005, §2; Müller et al. 2004, §3–4; formulas in ``mechanics/_kernels.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.mechanics import _kernels
from phyxel.mls._kernels import displacement_gradients as displacement_gradients_kernel
from phyxel.mls.neighborhood import Neighborhood

__all__ = ["ForceBuffers", "compute_internal_forces", "displacement_gradients",
           "node_stabilization", "passive_nodes",
           "stabilization_coefficients", "material_table"]


@dataclass
class ForceBuffers:
    """Per-step derived quantities, allocated once and reused (no allocation in the loop).

    G : (n, 3, 3) displacement gradients ∂u/∂X; stress : (n, 6) elastic 2nd Piola–Kirchhoff
    stress [Pa], Voigt; energy : (n,) node energies W_i [J]; pair : (nnz, 3) ∂W_i/∂u_j [N];
    self_term : (n, 3) [N]; force : (n, 3) internal force on each node [N];
    stab_coef : (n,) stabilisation stiffness c_i [N/m].
    """

    G: np.ndarray
    stress: np.ndarray
    energy: np.ndarray
    pair: np.ndarray
    self_term: np.ndarray
    force: np.ndarray
    stab_coef: np.ndarray

    @classmethod
    def allocate(cls, node_count: int, pair_count: int) -> ForceBuffers:
        n = node_count
        return cls(
            G=np.zeros((n, 3, 3)), stress=np.zeros((n, 6)), energy=np.zeros(n),
            pair=np.zeros((pair_count, 3)), self_term=np.zeros((n, 3)), force=np.zeros((n, 3)),
            stab_coef=np.zeros(n),
        )


def material_table(materials) -> np.ndarray:
    """(m, 8) float64 kernel table from scene materials (``_kernels.MATERIAL_COLUMNS``)."""
    table = np.zeros((len(materials), len(_kernels.MATERIAL_COLUMNS)))
    for row, mat in enumerate(materials):
        table[row] = (mat.lame_lambda, mat.lame_mu, mat.volume_stiffness, mat.damping,
                      mat.plastic_yield, mat.plastic_creep, mat.plastic_max, mat.young)
    return table


def stabilization_coefficients(strength: float, young: np.ndarray, volume: np.ndarray,
                               nbr: Neighborhood) -> np.ndarray:
    """c_i = κ E_i V_i / Σ_j w̃_ij |X_ij|²  [N/m] (w̃ the MLS weights, ``Neighborhood``).

    The stabilisation energy ½ c_i Σ_j w̃_ij |r_ij|² then reads κ E V × (weighted mean squared
    non-affine strain), so κ (``simulation.stabilization``) is dimensionless and
    resolution independent. It vanishes for any affine field, hence for rigid motion.
    Computed once, for the uncut body: cracks remove pairs from the sum Σ ω' |r|², so a
    node's stabilisation weakens with its visible neighbours instead of stiffening as its
    cut moment matrix shrinks.
    """
    moment = np.trace(nbr.A, axis1=1, axis2=2)
    return np.divide(strength * young * volume, moment, out=np.zeros_like(volume),
                     where=moment > 0)


def node_stabilization(strength: float, params: np.ndarray, nodes, nbr: Neighborhood):
    """(n,) float64 c_i of every node from the material table (see the function above)."""
    young = params[nodes.material, _kernels.YOUNG]
    return stabilization_coefficients(strength, young, nodes.volume, nbr)


def compute_internal_forces(nodes, nbr: Neighborhood, params: np.ndarray, buffers: ForceBuffers,
                            dt: float = 0.0, update_plastic: bool = False) -> np.ndarray:
    """Fill ``buffers`` from the current displacement and velocity; returns buffers.force.

    With ``update_plastic`` the plastic strain of the nodes advances by one step of ``dt``.
    """
    volume, stab = nodes.volume, buffers.stab_coef
    passive = passive_nodes(nbr)
    if nbr.stiffness_weight is not None:  # capped and passive cut nodes (Neighborhood)
        volume = volume * nbr.stiffness_weight
        stab = np.where(nbr.stiffness_weight > 0.0, stab, 0.0)
    _kernels.internal_forces(
        nbr.offsets, nbr.indices, nbr.d, nbr.mls_weight, nbr.A,
        nodes.displacement, nodes.velocity, volume, stab, nodes.material,
        params, dt, update_plastic, nodes.plastic_strain, buffers.G, buffers.stress,
        buffers.energy, buffers.pair, buffers.self_term,
    )
    if len(passive):
        # a passive node measures no strain (G = 0 from its d): its kernel stress, −C : E_p,
        # is not a stress of the material (E_p may hold a cut-continuity offset), and cracks
        # read it. It is held to its visible neighbours by its stabilisation measured
        # against their rotation (``_kernels.passive_tether``): with nothing, a sliver of
        # passive nodes left between cracks drifted off its piece with its surfels.
        buffers.stress[passive] = 0.0
        _kernels.passive_tether(passive, nbr.offsets, nbr.indices, nbr.mls_weight,
                                nodes.rest_position, nodes.displacement,
                                nodes.velocity, buffers.stab_coef, nodes.material, params,
                                buffers.G, buffers.energy, buffers.pair, buffers.self_term)
    _kernels.gather_forces(nbr.incoming_offsets, nbr.incoming_pairs, buffers.pair,
                           buffers.self_term, buffers.force)
    return buffers.force


def passive_nodes(nbr: Neighborhood) -> np.ndarray:
    """(p,) int64 the passive nodes (``Neighborhood``: stiffness_weight 0)."""
    if nbr.stiffness_weight is None:
        return np.zeros(0, np.int64)
    return np.flatnonzero(nbr.stiffness_weight == 0.0)


def displacement_gradients(nodes, nbr: Neighborhood) -> np.ndarray:
    """(n, 3, 3) float64 ∂u/∂X at the nodes for the current displacement (a new array); at
    the passive nodes, which measure none, R − I of their neighbours' rotation."""
    G = np.empty((nodes.count, 3, 3))
    displacement_gradients_kernel(nbr.offsets, nbr.indices, nbr.d, nbr.transparency_weight,
                                  nodes.displacement, G)
    passive = passive_nodes(nbr)
    if len(passive):  # the rotation of their visible neighbours (as in the forces)
        weight = nbr.transparency_weight if nbr.mls_weight is None else nbr.mls_weight
        _kernels.passive_gradients(passive, nbr.offsets, nbr.indices, weight,
                                   nodes.rest_position, nodes.displacement, G)
    return G
