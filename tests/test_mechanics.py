"""Mechanics against theory: MLS consistency, invariance, exact gradients, constitutive law
(VALIDATION.md B1, B2)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phyxel.integrate import timestep
from phyxel.integrate.leapfrog import drift, kick
from phyxel.mechanics.cut_continuity import keep_energy_across_cuts
from phyxel.mechanics.forces import (
    ForceBuffers,
    compute_internal_forces,
    displacement_gradients,
    stabilization_coefficients,
)
from phyxel.mls import neighborhood
from phyxel.mls.neighborhood import build_neighborhood
from phyxel.state import Nodes
from tests import reference as ref

E_SOFT, NU = 1e6, 0.3
LAM = E_SOFT * NU / ((1 + NU) * (1 - 2 * NU))
MU = E_SOFT / (2 * (1 + NU))


def _params(kv=0.0, damping=0.0):
    return np.array([[LAM, MU, kv, damping, 0.0, 0.0, 0.0, E_SOFT]])


def _block(shape=(7, 6, 5), jitter=0.25, seed=0, stabilization=0.1, h_factor=2.05):
    spacing = 0.1
    X = ref.lattice(shape, spacing, jitter, seed)
    n = len(X)
    nodes = Nodes(n, rest_position=X, volume=np.full(n, spacing**3),
                  mass=np.full(n, 1000 * spacing**3), constraint=np.full(n, -1))
    nbr = build_neighborhood(X, np.full(n, h_factor * spacing), np.zeros(n, int))
    buffers = ForceBuffers.allocate(n, nbr.pair_count)
    buffers.stab_coef[:] = stabilization_coefficients(stabilization, np.full(n, E_SOFT),
                                                      nodes.volume, nbr)
    return nodes, nbr, buffers


def test_affine_field_is_reproduced_exactly():
    """B1.1: the MLS gradient of u = G x + b equals G at every node, any sampling."""
    nodes, nbr, buffers = _block()
    G = np.random.default_rng(1).normal(size=(3, 3))
    nodes.displacement[:] = nodes.rest_position @ G.T + np.array([0.3, -0.2, 0.1])
    compute_internal_forces(nodes, nbr, _params(), buffers)
    assert np.all(nbr.rank == 3)
    assert np.max(np.abs(buffers.G - G)) / np.linalg.norm(G) < 1e-10


@pytest.mark.parametrize("kv", [0.0, 1e6])
def test_rigid_rotation_gives_zero_strain_and_force(kv):
    """B1.2: u = (R − I)X + b, R a 40° rotation: Green strain and forces vanish."""
    nodes, nbr, buffers = _block()
    R = Rotation.from_rotvec(np.deg2rad(40) * np.array([1.0, 2.0, -0.5]) / np.sqrt(5.25))
    nodes.displacement[:] = nodes.rest_position @ (R.as_matrix() - np.eye(3)).T + 0.7
    compute_internal_forces(nodes, nbr, _params(kv=kv), buffers)
    assert np.max(np.abs(buffers.stress)) < 1e-10 * E_SOFT
    V, h = 1e-3, 0.2
    assert np.max(np.abs(buffers.force)) < 1e-10 * E_SOFT * V / h
    # zero up to round-off: far below the energy of a 1e-6 strain, ½ E ε² V
    assert buffers.energy.sum() < 1e-13 * E_SOFT * nodes.volume.sum()


def _deformed(seed=2, amplitude=0.02):
    nodes, nbr, buffers = _block(seed=seed)
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed).as_matrix()
    G = np.eye(3) + rng.normal(size=(3, 3)) * 0.05
    x = nodes.rest_position @ (R @ G).T + rng.normal(size=nodes.rest_position.shape) * amplitude
    nodes.displacement[:] = x - nodes.rest_position
    return nodes, nbr, buffers


@pytest.mark.parametrize("kv", [0.0, 3e5])
def test_forces_are_the_negative_energy_gradient(kv):
    """B2c: central finite differences of Σ W_i with respect to single coordinates."""
    nodes, nbr, buffers = _deformed()
    params = _params(kv=kv)
    force = compute_internal_forces(nodes, nbr, params, buffers).copy()
    worst = max(abs(_energy_slope(nodes, nbr, params, buffers, node, axis) - force[node, axis])
                for node, axis in [(0, 0), (17, 1), (80, 2), (101, 0), (150, 1)])
    assert worst / np.abs(force).max() < 1e-6


def _energy_slope(nodes, nbr, params, buffers, node: int, axis: int, eps: float = 1e-7):
    """−∂(Σ W_i)/∂u[node, axis] by central differences (the displacement is restored)."""
    u0 = nodes.displacement.copy()
    energies = []
    for sign in (1, -1):
        nodes.displacement[:] = u0
        nodes.displacement[node, axis] += sign * eps
        compute_internal_forces(nodes, nbr, params, buffers)
        energies.append(buffers.energy.sum())
    nodes.displacement[:] = u0
    return -(energies[0] - energies[1]) / (2 * eps)


def test_internal_forces_are_free_of_net_force_and_torque():
    """B1.3–B1.4: Σ f = 0 and Σ x × f = 0 to round-off in a deformed, rotated state."""
    nodes, nbr, buffers = _deformed()
    f = compute_internal_forces(nodes, nbr, _params(kv=2e5, damping=0.01), buffers)
    nodes.velocity[:] = np.random.default_rng(4).normal(size=f.shape)
    f = compute_internal_forces(nodes, nbr, _params(kv=2e5, damping=0.01), buffers)
    total = np.abs(f).sum()
    assert np.abs(f.sum(0)).max() < 1e-12 * total
    torque = np.cross(nodes.position, f).sum(0)
    assert np.abs(torque).max() < 1e-11 * total * np.abs(nodes.position).max()
    # with the stabilisation and its damping (central pair forces) too
    buffers.stab_coef[:] = np.random.default_rng(5).uniform(10.0, 100.0, len(f))
    f = compute_internal_forces(nodes, nbr, _params(kv=2e5, damping=0.01), buffers)
    total = np.abs(f).sum()
    assert np.abs(f.sum(0)).max() < 1e-12 * total
    torque = np.cross(nodes.position, f).sum(0)
    assert np.abs(torque).max() < 1e-11 * total * np.abs(nodes.position).max()


def _single_patch_stress(J):
    """Stress of a homogeneous deformation x = J X on a regular patch (centre node)."""
    nodes, nbr, buffers = _block(shape=(5, 5, 5), jitter=0.0)
    nodes.displacement[:] = nodes.rest_position @ (J - np.eye(3)).T
    compute_internal_forces(nodes, nbr, _params(), buffers)
    centre = np.argmin(np.linalg.norm(nodes.rest_position - 0.2, axis=1))
    S = ref.from_voigt(buffers.stress[centre])
    F = np.eye(3) + buffers.G[centre]
    return F @ S @ F.T / np.linalg.det(F)


def test_uniaxial_stress_gives_youngs_modulus():
    """B2a: J = diag(1+e, 1−νe, 1−νe), e = 1e-6: σ_xx = E e, lateral stresses ≈ 0."""
    e = 1e-6
    sigma = _single_patch_stress(np.diag([1 + e, 1 - NU * e, 1 - NU * e]))
    assert abs(sigma[0, 0] - E_SOFT * e) < 1e-4 * E_SOFT * e
    assert abs(sigma[1, 1]) < 1e-4 * E_SOFT * e and abs(sigma[2, 2]) < 1e-4 * E_SOFT * e
    e = 1e-3
    sigma = _single_patch_stress(np.diag([1 + e, 1 - NU * e, 1 - NU * e]))
    assert abs(sigma[0, 0] - E_SOFT * e) < 5e-3 * E_SOFT * e


def test_constitutive_law_is_isotropic():
    """B2b: rotating the uniaxial deformation rotates the stress (catches the ½ pitfall)."""
    e = 1e-3
    J = np.diag([1 + e, 1 - NU * e, 1 - NU * e])
    Q = Rotation.random(random_state=3).as_matrix()
    sigma = _single_patch_stress(J)
    rotated = _single_patch_stress(Q @ J @ Q.T)
    np.testing.assert_allclose(rotated, Q @ sigma @ Q.T, rtol=0, atol=1e-8 * np.abs(sigma).max())


def test_volume_term_gives_bulk_pressure():
    """B2d: under J = (1+e) I the k_v term adds the pressure k_v (det J − 1)."""
    kv, e = 4e5, 1e-4
    nodes, nbr, buffers = _block(shape=(5, 5, 5), jitter=0.0)
    nodes.displacement[:] = nodes.rest_position * e
    compute_internal_forces(nodes, nbr, _params(kv=kv), buffers)
    centre = np.argmin(np.linalg.norm(nodes.rest_position - 0.2, axis=1))
    F = np.eye(3) + buffers.G[centre]
    J = np.linalg.det(F)
    # Cauchy stress of the volume term: k_v (J − 1) cof(F) Fᵀ / J = k_v (J − 1) I
    S = ref.from_voigt(buffers.stress[centre])
    sigma_elastic = F @ S @ F.T / J
    k_bulk = LAM + 2 * MU / 3
    # the elastic part alone is the bulk response (the volume term's pressure k_v (J − 1)
    # follows from its energy below, and forces = −∇energy is tested separately)
    assert abs(sigma_elastic[0, 0] - k_bulk * 3 * e) < 2e-3 * k_bulk * 3 * e
    # the volume energy is ½ k_v (J − 1)² V on top of the elastic energy
    energy_without = buffers.energy[centre]
    compute_internal_forces(nodes, nbr, _params(kv=0.0), buffers)
    assert abs(energy_without - buffers.energy[centre] - 0.5 * kv * (J - 1) ** 2 * 1e-3) \
        < 1e-6 * energy_without


def _checkerboard_amplitudes(stabilization, steps=1500):
    """Interior checkerboard amplitude (relative to the initial one) over time, undamped."""
    nodes, nbr, buffers = _block(shape=(8, 8, 8), jitter=0.0, stabilization=stabilization)
    idx = np.rint(nodes.rest_position / 0.1).astype(int)
    pattern = (-1.0) ** idx.sum(1)
    interior = np.all((idx >= 2) & (idx <= 5), axis=1)
    nodes.displacement[:, 2] = 1e-4 * pattern
    params = _params()
    dt = 2e-5
    force = compute_internal_forces(nodes, nbr, params, buffers).copy()
    no_extra = np.zeros_like(force)
    amplitudes = []
    for _ in range(steps):
        kick(nodes, force, no_extra, np.zeros(3), 0.5 * dt)
        drift(nodes, dt)
        force = compute_internal_forces(nodes, nbr, params, buffers).copy()
        kick(nodes, force, no_extra, np.zeros(3), 0.5 * dt)
        amplitudes.append(np.mean(nodes.displacement[interior, 2] * pattern[interior]) / 1e-4)
    return np.array(amplitudes)


def test_stabilization_restores_the_checkerboard_mode_but_not_affine_motion():
    """Collocation's zero-energy mode: without stabilisation an interior checkerboard costs no
    energy (G = 0 by symmetry); with it the mode is resisted, swinging through zero and back
    with bounded amplitude. Affine fields feel no stabilisation force at all."""
    energies = []
    for stab in (0.0, 0.1):
        nodes, nbr, buffers = _block(shape=(8, 8, 8), jitter=0.0, stabilization=stab)
        idx = np.rint(nodes.rest_position / 0.1).astype(int)
        interior = np.all((idx >= 2) & (idx <= 5), axis=1)
        nodes.displacement[:, 2] = 1e-4 * (-1.0) ** idx.sum(1)
        compute_internal_forces(nodes, nbr, _params(), buffers)
        energies.append(buffers.energy[interior].sum())
    assert energies[0] < 1e-12 * energies[1]  # a zero-energy mode of plain collocation
    held = _checkerboard_amplitudes(0.1)
    assert held.min() < -0.5 and np.abs(held).max() < 1.2
    for stab in (0.0, 0.3):
        nodes, nbr, buffers = _block(stabilization=stab)
        G = np.random.default_rng(0).normal(size=(3, 3)) * 0.01
        nodes.displacement[:] = nodes.rest_position @ G.T
        if stab == 0.0:
            reference_force = compute_internal_forces(nodes, nbr, _params(), buffers).copy()
        else:
            np.testing.assert_allclose(compute_internal_forces(nodes, nbr, _params(), buffers),
                                       reference_force, rtol=1e-9, atol=1e-12)


def _cut_to_a_slab(nodes, nbr, keep=0.35):
    """Cut the central node off every neighbour more than ``keep`` spacings above or below
    it: its visible neighbours form a thin slab, so its A is ill-conditioned but full rank
    and its d_ij (stiffness ∝ tr A⁻¹) many times the uncut ones. Returns the node."""
    X = nodes.rest_position
    i = int(np.argmin(np.linalg.norm(X - X.mean(axis=0), axis=1)))
    pairs = slice(nbr.offsets[i], nbr.offsets[i + 1])
    rise = X[nbr.indices[pairs], 2] - X[i, 2]
    nbr.transparency_weight[pairs][np.abs(rise) > keep * 0.1] = 0.0
    mask = np.zeros(nodes.count, bool)
    mask[i] = True
    nbr.refresh(X, mask)
    return i


def _omega(nodes, nbr, buffers):
    probe = SimpleNamespace(count=nodes.count, constraint=nodes.constraint,
                            rest_position=nodes.rest_position, volume=nodes.volume,
                            material=np.zeros(nodes.count, np.int32), mass=nodes.mass,
                            spacing=np.full(nodes.count, 0.1),
                            plastic_strain=np.zeros((nodes.count, 6)))
    return timestep.max_frequency(probe, nbr, _params(), buffers.stab_coef)


def test_a_cut_node_is_capped_in_stiffness(monkeypatch):
    """A node that cracks leave a thin slab of neighbours would raise ω_max (and shrink the
    stable step) by √(its tr A⁻¹ ratio); the cap holds it to √STIFFNESS_CAP at most."""
    ratios, capped = {}, neighborhood.STIFFNESS_CAP
    for cap in (capped, np.inf):
        monkeypatch.setattr(neighborhood, "STIFFNESS_CAP", cap)
        nodes, nbr, buffers = _block()
        uncut = _omega(nodes, nbr, buffers)
        i = _cut_to_a_slab(nodes, nbr)
        assert nbr.rank[i] == 3
        assert np.trace(nbr.A_inv[i]) > 10 * capped * nbr.stiffness_ref[i]
        ratios[cap] = _omega(nodes, nbr, buffers) / uncut
    assert ratios[np.inf] > 2.0  # the cut node alone would set the step
    assert ratios[capped] < np.sqrt(capped)


def test_a_capped_node_stays_strain_free_under_rigid_rotation():
    """B1.2 for a node whose stiffness is capped: the cap weakens its energy, not its strain
    measure, so a rigid rotation by 125° (a grip's turn in Fig. 11) still gives zero strain,
    force and energy. Shrinking d_ij instead measured F = I + s (R − I), 0.6 E of stress
    from nothing."""
    nodes, nbr, buffers = _block()
    i = _cut_to_a_slab(nodes, nbr)
    assert np.trace(nbr.A_inv[i]) > 10 * neighborhood.STIFFNESS_CAP * nbr.stiffness_ref[i]
    assert 0.0 < nbr.stiffness_weight[i] < 1.0  # capped, not passive
    R = Rotation.from_rotvec(np.array([2.0, 0.5, 0.3])).as_matrix()
    nodes.displacement[:] = nodes.rest_position @ (R - np.eye(3)).T + 0.3
    compute_internal_forces(nodes, nbr, _params(kv=1e6), buffers)
    assert np.max(np.abs(buffers.stress)) < 1e-10 * E_SOFT
    assert np.max(np.abs(buffers.force)) < 1e-10 * E_SOFT * 1e-3 / 0.2
    assert buffers.energy.sum() < 1e-13 * E_SOFT * nodes.volume.sum()


def test_a_passive_node_stays_strain_free_under_rigid_rotation():
    """A node that cracks leave only coplanar neighbours cannot measure its strain (rank 2):
    it goes passive, with no strain energy of its own, and its stabilisation measures the
    rotation of its neighbours, so a rigid turn costs nothing. With G = 0 its stabilisation
    alone resisted the turn: ½ c Σ w̃ |u_j − u_i|², an energy from nothing."""
    nodes, nbr, buffers = _block(jitter=0.0)
    i = _cut_to_a_slab(nodes, nbr, keep=0.01)
    assert nbr.rank[i] < 3
    R = Rotation.from_rotvec(np.array([2.0, 0.5, 0.3])).as_matrix()
    nodes.displacement[:] = nodes.rest_position @ (R - np.eye(3)).T + 0.3
    compute_internal_forces(nodes, nbr, _params(kv=1e6), buffers)
    assert np.max(np.abs(buffers.force)) < 1e-10 * E_SOFT * 1e-3 / 0.2
    assert buffers.energy.sum() < 1e-13 * E_SOFT * nodes.volume.sum()
    assert np.allclose(buffers.G[i], R - np.eye(3), atol=1e-12)  # it turns with them


def test_a_node_seeing_only_nearly_cut_pairs_goes_passive(monkeypatch):
    """A node whose pairs are all but cut (1% of their weight left, Ω_i ≈ 0.2) still spans 3D,
    but its fit rests on pairs that reach across an opened crack: with the crack beyond it
    open by a support radius it would hold 2% of E V_i (a strain of about 20%). Below
    PASSIVE_OMEGA it holds none."""
    energies, passive = {}, neighborhood.PASSIVE_OMEGA
    for threshold in (passive, 0.0):
        monkeypatch.setattr(neighborhood, "PASSIVE_OMEGA", threshold)
        nodes, nbr, buffers = _block()
        X = nodes.rest_position
        i = int(np.argmin(np.linalg.norm(X - X.mean(axis=0), axis=1)))
        pairs = slice(nbr.offsets[i], nbr.offsets[i + 1])
        nbr.transparency_weight[pairs] *= 0.01
        mask = np.zeros(nodes.count, bool)
        mask[i] = True
        nbr.refresh(X, mask)
        assert nbr.rank[i] == 3 and nbr.omega()[i] < 0.5
        beyond = nbr.indices[pairs][X[nbr.indices[pairs], 0] > X[i, 0]]
        nodes.displacement[beyond] = np.array([0.2, 0.0, 0.0])  # the crack beyond opens
        compute_internal_forces(nodes, nbr, _params(), buffers)
        energies[threshold] = buffers.energy[i] / (E_SOFT * nodes.volume[i])
    assert energies[0.0] > 0.01
    # what is left is its tether: the stabilisation of the 1% pairs (test below)
    assert energies[passive] < 0.1 * energies[0.0]


def _passive_deformed(seed=3, amplitude=0.01, shares=False):
    """A deformed, turned block with a passive node (its neighbours cut to a plane); with
    ``shares``, the nodes weigh unequally in the MLS fits (as after resampling)."""
    nodes, nbr, buffers = _block(jitter=0.0)
    if shares:
        nbr.node_weight = np.random.default_rng(seed).uniform(0.3, 1.0, nodes.count)
        nbr.refresh(nodes.rest_position)
    i = _cut_to_a_slab(nodes, nbr, keep=0.01)
    assert nbr.rank[i] < 3 and nbr.stiffness_weight[i] == 0.0
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed).as_matrix()
    G = np.eye(3) + rng.normal(size=(3, 3)) * 0.05
    X = nodes.rest_position
    nodes.displacement[:] = X @ (R @ G).T - X + rng.normal(size=X.shape) * amplitude
    return nodes, nbr, buffers, i


def test_a_passive_node_is_held_by_its_neighbours_rotation():
    """A passive node's energy is its stabilisation with the best-fit rotation of its
    visible neighbours for its gradient, ½ c Σ w̃ |x_ij − R X_ij|² (R here by scipy's
    Kabsch fit), and it reports that rotation as its gradient, R − I. Without it, a sliver
    of passive nodes between cracks (the plate's top layer cut from the bottom one) drifted
    off its piece, its surfels up to 8 support radii from any node."""
    nodes, nbr, buffers, i = _passive_deformed()
    compute_internal_forces(nodes, nbr, _params(), buffers)
    pairs = slice(nbr.offsets[i], nbr.offsets[i + 1])
    j, w = nbr.indices[pairs], nbr.mls_weight[pairs]
    seen = (nbr.transparency_weight[pairs] > 0) & (j != i)
    X = nodes.rest_position[j] - nodes.rest_position[i]
    x = X + nodes.displacement[j] - nodes.displacement[i]
    R = Rotation.align_vectors(x[seen], X[seen], weights=w[seen])
    R = R[0].as_matrix()
    r = x - X @ R.T
    expected = 0.5 * buffers.stab_coef[i] * np.sum(w[seen] * np.sum(r[seen] ** 2, axis=1))
    assert expected > 0.0
    assert buffers.energy[i] == pytest.approx(expected, rel=1e-9)
    assert np.allclose(buffers.G[i], R - np.eye(3), atol=1e-9)
    assert np.allclose(displacement_gradients(nodes, nbr)[i], R - np.eye(3), atol=1e-9)
    assert np.all(buffers.stress[i] == 0.0)


@pytest.mark.parametrize("shares", [False, True])
def test_a_passive_nodes_tether_is_conservative_and_free_of_net_force_and_torque(shares):
    """The tether's forces are the negative gradient of its energy (R minimises it, so its
    change drops out), and with its damping they add no net force or torque; also where
    the nodes weigh unequally in the fits (R must be fitted with the energy's weights)."""
    nodes, nbr, buffers, i = _passive_deformed(shares=shares)
    params = _params()
    force = compute_internal_forces(nodes, nbr, params, buffers).copy()
    neighbour = int(nbr.indices[nbr.offsets[i]])
    worst = max(abs(_energy_slope(nodes, nbr, params, buffers, node, axis) - force[node, axis])
                / np.abs(force[node]).max()
                for node, axis in [(i, 0), (i, 1), (i, 2), (neighbour, 2)])
    assert worst < 1e-5
    nodes.velocity[:] = np.random.default_rng(4).normal(size=force.shape)
    f = compute_internal_forces(nodes, nbr, _params(damping=0.01), buffers)
    total = np.abs(f).sum()
    assert np.abs(f.sum(0)).max() < 1e-12 * total
    torque = np.cross(nodes.position, f).sum(0)
    assert np.abs(torque).max() < 1e-11 * total * np.abs(nodes.position).max()


def test_a_passive_node_reports_no_stress():
    """A passive node measures no strain, so it reports no stress, even when its plastic
    strain holds an offset from an earlier cut (the kernel's −C : E_p is no stress of the
    material, and the fracture stage reads the stresses)."""
    nodes, nbr, buffers = _block(jitter=0.0)
    i = _cut_to_a_slab(nodes, nbr, keep=0.01)
    nodes.plastic_strain[i] = [0.2, 0.0, 0.0, 0.0, 0.0, 0.1]
    compute_internal_forces(nodes, nbr, _params(), buffers)
    assert np.all(buffers.stress[i] == 0.0)
    assert buffers.energy[i] < 1e-13 * E_SOFT * nodes.volume[i]  # at rest: round-off only


def _twisted(nodes, turns_per_metre=0.8):
    """u of a twist about the x axis by θ(x) = 2π k x: far from affine over a support."""
    X = nodes.rest_position
    c = X.mean(axis=0)
    theta = 2 * np.pi * turns_per_metre * (X[:, 0] - c[0])
    y, z = X[:, 1] - c[1], X[:, 2] - c[2]
    u = np.zeros_like(X)
    u[:, 1] = y * np.cos(theta) - z * np.sin(theta) - y
    u[:, 2] = y * np.sin(theta) + z * np.cos(theta) - z
    return u


def test_a_cut_at_fixed_displacement_adds_no_energy():
    """Cutting a body at a fixed displacement cannot raise its strain energy. The one-sided
    fit of a node whose pairs across a crack are cut can read a larger strain of a twisted
    field than its centred fit; the node then keeps its old elastic strain (its energy
    density stays, up to round-off), and a node whose new fit reads less keeps that (the
    release). Nodes whose shape functions did not change are left exactly as they were.
    (Density, not energy: a node cut stiffer than the cap also has its energy weighted down,
    which must not license a larger strain.)"""
    nodes, nbr, buffers = _block(shape=(9, 6, 6), jitter=0.1, stabilization=0.0)
    nodes.displacement[:] = _twisted(nodes)
    params = _params()
    world = SimpleNamespace(nodes=nodes, neighborhood=nbr,
                            model=SimpleNamespace(material_params=params))

    def density():
        compute_internal_forces(nodes, nbr, params, buffers)
        scale = nodes.volume * nbr.stiffness_weight
        return np.divide(buffers.energy, scale, out=np.zeros(nodes.count), where=scale > 0)

    before = density()
    X = nodes.rest_position
    plane = X[:, 0].mean()
    sources = nbr.sources()
    crossing = (X[sources, 0] - plane) * (X[nbr.indices, 0] - plane) < 0  # a crack x = plane
    cut = np.zeros(nodes.count, bool)
    cut[sources[crossing]] = True

    def crack():
        nbr.transparency_weight[crossing] = 0.0
        nbr.refresh(X, cut)

    kept = keep_energy_across_cuts(world, crack, buffers.G)
    after, offsets = density(), nodes.plastic_strain.copy()
    nodes.plastic_strain[:] = 0.0
    raw = density()
    rising = cut & (raw > before * (1 + 1e-9))
    assert rising.sum() >= 10 and (cut & ~rising).sum() >= 10
    assert kept == rising.sum()
    np.testing.assert_allclose(after[rising], before[rising], rtol=1e-9)
    np.testing.assert_array_equal(after[cut & ~rising], raw[cut & ~rising])
    np.testing.assert_array_equal(after[~cut], before[~cut])
    assert np.all(offsets[~rising] == 0.0)


def test_a_node_left_a_thin_slab_of_neighbours_goes_passive(monkeypatch):
    """Cut to the neighbours within a quarter spacing of its plane (eigenvalue ratio of A
    about 0.003), a node fits the gradient across the slab from those small offsets alone:
    under a twist it reads a G twenty times off its uncut one. Below PASSIVE_RCOND it reads
    no strain and holds only its tether's energy."""
    errors, energies, passive = {}, {}, neighborhood.PASSIVE_RCOND
    for threshold in (passive, 0.0):
        monkeypatch.setattr(neighborhood, "PASSIVE_RCOND", threshold)
        nodes, nbr, buffers = _block()
        nodes.displacement[:] = _twisted(nodes)
        compute_internal_forces(nodes, nbr, _params(), buffers)
        uncut = buffers.G.copy()
        i = _cut_to_a_slab(nodes, nbr, keep=0.25)
        spread = np.linalg.eigvalsh(nbr.A[i])
        assert nbr.rank[i] == 3 and spread[0] < passive * spread[2]
        compute_internal_forces(nodes, nbr, _params(), buffers)
        errors[threshold] = np.linalg.norm(buffers.G[i] - uncut[i]) / np.linalg.norm(uncut[i])
        energies[threshold] = buffers.energy[i]
    assert errors[0.0] > 5.0
    # passive, only its tether is left: the stabilisation against its neighbours' rotation
    assert energies[passive] < 0.01 * energies[0.0]
