"""Dynamic resampling (Pauly et al. 2005, §4) and re-referencing (§5): conservation laws and
the geometric guarantees of the insertion."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.fracture.surface import planar_cut
from phyxel.mechanics.rereference import rereference, rereference_stage
from phyxel.sampling.resample import resample
from phyxel.scene import Scene

CUBE = """
name = "cube"
[simulation]
frames = 1
gravity = [0.0, 0.0, 0.0]
resample_omega = 10.0
[materials.m]
density = 1000.0
young = 1.0e5
poisson = 0.3
[[bodies]]
name = "b"
material = "m"
shape = { kind = "box", size = [0.2, 0.2, 0.2] }
resolution = 3
surfels = 2000
"""


def _cube() -> Simulation:
    return Simulation(Scene.from_toml(CUBE, base_dir="."))


def _deficient(sim) -> np.ndarray:
    nodes = sim.nodes
    omega = sim.neighborhood.omega()
    floor = np.minimum(sim.model.resample_omega, nodes.initial_omega)
    above = nodes.support_radius > sim.model.min_support_radius[nodes.body] * (1 + 1e-9)
    return (omega < floor - 1e-9) & above & (nodes.constraint < 0)


def test_resampling_a_sliver_conserves_mass_and_momentum_and_restores_omega():
    sim = _cube()
    nodes = sim.nodes
    rng = np.random.default_rng(3)
    nodes.velocity[:] = [0.3, -0.2, 0.1] + np.cross([1.0, 2.0, -1.0], nodes.rest_position)
    nodes.velocity[:] += 0.01 * rng.normal(size=nodes.velocity.shape)
    mass, count = nodes.mass.sum(), nodes.count
    momentum = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    # two slanted cuts leave a thin sliver whose nodes see few neighbours
    sim.add_crack_surface(planar_cut([0.0, 0.0, 0.013], [0.1, 0.0, 1.0], 0.3))
    sim.add_crack_surface(planar_cut([0.0, 0.0, -0.03], [0.0, 0.1, 1.0], 0.3))
    assert _deficient(sim).any() and (sim.neighborhood.rank < 3).any()
    parents = resample(sim._world, np.arange(count), np.random.default_rng(0))
    nodes = sim.nodes
    assert nodes.count == count + len(parents) > count
    assert abs(nodes.mass.sum() - mass) <= 1e-12 * mass
    after = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    np.testing.assert_allclose(after, momentum, rtol=0, atol=1e-12 * np.abs(momentum).max())
    assert not _deficient(sim).any()
    assert (sim.neighborhood.rank == 3).all()  # no passive sliver node is left
    weights = np.bincount(sim._world.embedding.source(), weights=sim._world.embedding.weight)
    np.testing.assert_allclose(weights, 1.0, atol=1e-12)
    assert np.isfinite(sim.surfels.position()).all()


def test_new_nodes_stay_on_their_parents_side_of_every_crack():
    sim = _cube()
    count = sim.nodes.count
    planes = [(np.array([0.0, 0.0, 0.004]), np.array([0.0, 0.0, 1.0])),
              (np.array([0.0, 0.0, 0.024]), np.array([0.0, 0.0, 1.0]))]
    for point, normal in planes:  # two full cuts one node layer apart
        sim.add_crack_surface(planar_cut(point, normal, 0.3))
    parents = resample(sim._world, np.arange(count), np.random.default_rng(1))
    assert len(parents) > 0
    X = sim.nodes.rest_position
    new = X[count:]
    for point, normal in planes:
        side_new = np.sign((new - point) @ normal)
        side_parent = np.sign((X[parents] - point) @ normal)
        np.testing.assert_array_equal(side_new, side_parent)
    # the body's outer surface bounds them too
    assert (np.abs(new) < 0.1).all()


def test_resampling_in_a_step_mends_what_a_crack_left():
    sim = _cube()
    mass = sim.nodes.mass.sum()
    sim.add_crack_surface(planar_cut([0.0, 0.0, 0.013], [0.1, 0.0, 1.0], 0.3))
    sim.add_crack_surface(planar_cut([0.0, 0.0, -0.03], [0.0, 0.1, 1.0], 0.3))
    count = sim.nodes.count
    sim.step()
    assert sim.nodes.count > count
    assert abs(sim.nodes.mass.sum() - mass) <= 1e-12 * mass
    assert not _deficient(sim).any()
    sim.advance(0.01)
    assert np.isfinite(sim.nodes.displacement).all()


def test_nodes_split_into_lighter_ones_leave_the_stable_step():
    """A quarter of a bar's nodes split in four (their supports kept): the new nodes carry
    a quarter of their parent's share of the MLS sums, so the discrete operator, and with it
    the highest frequency ω_max (the leap-frog limit 2/ω_max), barely changes. Counted fully,
    they were as stiff as their parent at a quarter of its mass: ω_max grew 1.85×."""
    from phyxel.integrate.timestep import max_frequency
    from phyxel.sampling.rebuild import rebuild_derived
    from phyxel.sampling.resample import _split

    sim = Simulation(Scene.from_toml(GUM_BAR, base_dir="."))
    world = sim._world

    def omega():
        nodes = world.nodes
        return max_frequency(nodes, world.neighborhood, sim.model.material_params,
                             world.buffers.stab_coef, iterations=200)

    before = omega()
    n = sim.nodes.count
    rng = np.random.default_rng(0)
    parents = np.sort(rng.choice(n, size=n // 4, replace=False))
    h = sim.nodes.support_radius.copy()
    changed, owner = _split(world, parents, np.full(len(parents), 3), rng)
    sim.nodes.support_radius[parents] = h[parents]
    sim.nodes.support_radius[n:] = h[owner]
    rebuild_derived(world, changed)
    assert sim.nodes.count > 1.7 * n
    assert omega() < 1.15 * before


def test_a_lone_split_node_keeps_a_support_that_reaches_its_neighbours():
    """A node split in seven (as one with Ω = 4 would be): by the density rule its radius
    would shrink to 7^(-1/3) = 0.52 of its own and reach a handful of nodes; it shrinks only
    as far as Ω_min nodes stay within 1/REACH of it, and never grows."""
    from phyxel.sampling.resample import _split
    from phyxel.sampling.supports import REACH

    sim = _cube()
    world = sim._world
    X = sim.nodes.rest_position
    i = int(np.argmin(np.linalg.norm(X, axis=1)))
    h = sim.nodes.support_radius[i]
    n = sim.nodes.count
    changed, _ = _split(world, np.array([i]), np.array([6]), np.random.default_rng(0))
    family = np.flatnonzero(changed)
    assert len(family) == 7
    nodes = sim.nodes
    for j in family:
        dist = np.linalg.norm(nodes.rest_position - nodes.rest_position[j], axis=1)
        seen = np.count_nonzero(dist < nodes.support_radius[j] / REACH * (1 + 1e-9)) - 1
        assert seen >= 10 or nodes.support_radius[j] == h
        assert nodes.support_radius[j] <= h
    assert nodes.count == n + 6


def _tensor(voigt):
    return np.array([[voigt[0], voigt[5], voigt[4]], [voigt[5], voigt[1], voigt[3]],
                     [voigt[4], voigt[3], voigt[2]]])


def _deformed_cube(F, elastic):
    """A cube in the homogeneous deformation F whose elastic Green strain is ``elastic``."""
    sim = _cube()
    nodes = sim.nodes
    nodes.displacement[:] = nodes.rest_position @ (F - np.eye(3)).T
    Ep = 0.5 * (F.T @ F - np.eye(3)) - elastic
    nodes.plastic_strain[:] = [Ep[0, 0], Ep[1, 1], Ep[2, 2], Ep[1, 2], Ep[0, 2], Ep[0, 1]]
    sim._update_forces()
    return sim


def _cauchy(sim, node, F):
    return F @ _tensor(sim.stress[node]) @ F.T / np.linalg.det(F)


@pytest.mark.parametrize("F, elastic", [
    # a large purely plastic stretch: stress-free before, stress-free after
    (np.array([[1.6, 0.1, 0.0], [0.0, 0.8, 0.05], [0.0, 0.0, 0.9]]), np.zeros((3, 3))),
    # a small elastic strain and no plastic strain: the same Cauchy stress after
    (np.array([[1.004, 0.001, 0.0], [0.0, 0.998, 0.0005], [0.0, 0.0, 1.001]]), None),
    # a node crushed plastically to 0.7 of its height that still carries a load (the clay
    # lump's nodes at the ground): its Cauchy stress, not its strain, is carried over (the
    # strain pushed forward, F⁻ᵀ E_e F⁻¹, had multiplied the vertical stress by 4)
    (np.array([[1.2, 0.05, 0.0], [0.0, 0.7, 0.03], [0.0, 0.0, 1.15]]),
     np.array([[0.0, 0.01, 0.0], [0.01, -0.03, 0.0], [0.0, 0.0, 0.0]])),
    # a strand drawn out to twice its length under tension (the bubble gum)
    (np.array([[2.0, 0.0, 0.0], [0.0, 0.72, 0.0], [0.0, 0.0, 0.69]]),
     np.diag([0.02, -0.004, -0.004])),
])
def test_rereference_keeps_mass_shape_and_stress(F, elastic):
    if elastic is None:
        elastic = 0.5 * (F.T @ F - np.eye(3))
    sim = _deformed_cube(F, elastic)
    nodes = sim.nodes
    inner = np.flatnonzero(np.all(np.abs(nodes.rest_position) < 0.05, axis=1))
    before = np.array([_cauchy(sim, i, F) for i in inner])
    scale = max(np.abs(before).max(), 1e5 * 1e-3)  # the stress, or E × 1e-3 when it is 0
    mass, x = nodes.mass.sum(), nodes.position.copy()
    surfels = sim.surfels.position()
    volume = nodes.volume.sum()
    rereference(sim._world, [0])
    sim._update_forces()
    nodes = sim.nodes
    assert abs(nodes.mass.sum() - mass) <= 1e-12 * mass
    np.testing.assert_allclose(nodes.position[: len(x)], x, atol=1e-12)
    assert np.abs(nodes.displacement).max() < 1e-12  # an affine field has no residual
    np.testing.assert_allclose(nodes.volume.sum(), volume * np.linalg.det(F), rtol=1e-12)
    np.testing.assert_allclose(sim.surfels.position(), surfels, atol=1e-9)
    after = np.array([_tensor(sim.stress[i]) for i in inner])
    assert np.abs(after - before).max() < 0.03 * scale + 1e-9


def test_a_cracked_body_does_not_rereference():
    text = CUBE.replace("poisson = 0.3", "poisson = 0.3\nrereference_strain = 0.01")
    sim = Simulation(Scene.from_toml(text, base_dir="."))
    sim.add_crack_surface(planar_cut([0.0, 0.0, 0.013], [0.0, 0.0, 1.0], 0.05))
    sim.nodes.displacement[:] = 0.1 * sim.nodes.rest_position
    sim.nodes.plastic_strain[:, :3] = 0.1  # flowed far past the bound
    sim._update_forces()
    assert not rereference_stage(sim._world)


def test_only_plastic_flow_rereferences_and_at_most_once_in_a_while():
    """An elastic strain past the bound leaves the rest shape (a re-reference would keep it
    anyway); the plastic strain that flowed since the last re-reference moves it, at most
    once in MIN_INTERVAL of a frame; the rest volumes keep one density per body."""
    from phyxel.mechanics.rereference import MIN_INTERVAL

    text = CUBE.replace("poisson = 0.3", "poisson = 0.3\nrereference_strain = 0.1")
    sim = Simulation(Scene.from_toml(text, base_dir="."))
    nodes = sim.nodes
    X = nodes.rest_position
    nodes.displacement[:] = 0.2 * X + 0.3 * X * X  # elastic, not homogeneous
    sim._update_forces()
    world = sim._world
    assert not rereference_stage(world)
    G = sim.displacement_gradient.copy()
    F = np.eye(3) + G
    E = 0.5 * (np.einsum("nab,nac->nbc", F, F) - np.eye(3))
    nodes.plastic_strain[:] = np.stack([E[:, 0, 0], E[:, 1, 1], E[:, 2, 2], E[:, 1, 2],
                                        E[:, 0, 2], E[:, 0, 1]], axis=1)
    volume = (nodes.volume * np.linalg.det(F)).sum()
    assert rereference_stage(world)
    nodes = sim.nodes
    np.testing.assert_allclose(nodes.volume.sum(), volume, rtol=1e-12)
    density = nodes.mass / nodes.volume
    np.testing.assert_allclose(density, density[0], rtol=1e-12)
    nodes.plastic_strain[:, :3] += 0.2  # flows again at once: it must wait
    sim._update_forces()
    assert not rereference_stage(world)
    world.time += MIN_INTERVAL * sim.model.frame_time
    assert rereference_stage(world)


GUM_BAR = """
name = "gum_bar"
[simulation]
frames = 1
gravity = [0.0, 0.0, 0.0]
resample_omega = 10.0
stabilization = 1.0
[materials.gum]
density = 1000.0
young = 1.0e4
poisson = 0.4
plastic_yield = 0.02
plastic_creep = 500.0
plastic_max = 10.0
rereference_strain = 0.1
[[bodies]]
name = "bar"
material = "gum"
shape = { kind = "box", size = [0.4, 0.1, 0.1] }
resolution = 4
surfels = 3000
"""


def test_a_plastic_bar_stretched_to_three_times_its_length_stays_whole_and_inside():
    from phyxel.geometry.point_shape import PointSetShape

    sim = Simulation(Scene.from_toml(GUM_BAR, base_dir="."))
    nodes = sim.nodes
    nodes.velocity[:, 0] = 10.0 * nodes.rest_position[:, 0]  # a uniform stretching rate
    mass, count = nodes.mass.sum(), nodes.count
    while np.ptp(sim.nodes.position[:, 0]) < 1.2:
        sim.advance(1 / 30)
        assert sim.time < 0.5, "the bar stopped stretching"
    nodes = sim.nodes
    assert sim._world.rereferences >= 5
    assert np.isfinite(nodes.position).all() and np.isfinite(nodes.velocity).all()
    assert abs(nodes.mass.sum() - mass) <= 1e-12 * mass
    assert nodes.count > 1.5 * count  # the stretch opened gaps and nodes filled them
    assert sim.fragments().max() == 0  # still one piece
    boundary = sim.surfels.kind == 0
    x, n = sim.surfels.deformed()
    surface = PointSetShape(x[boundary], n[boundary], sim.surfels.radius[boundary])
    assert surface.signed_distance(nodes.position).max() < 0.25 * nodes.spacing.min()


def _stretched_cube(stretch: float, extra: str = ""):
    """The cube under a purely plastic, volume-keeping uniaxial stretch along x."""
    text = CUBE.replace("poisson = 0.3", "poisson = 0.3\nrereference_strain = 0.1" + extra)
    sim = Simulation(Scene.from_toml(text, base_dir="."))
    F = np.diag([stretch, stretch ** -0.5, stretch ** -0.5])
    nodes = sim.nodes
    nodes.displacement[:] = nodes.rest_position @ (F - np.eye(3)).T
    Ep = 0.5 * (F.T @ F - np.eye(3))
    nodes.plastic_strain[:] = [Ep[0, 0], Ep[1, 1], Ep[2, 2], 0.0, 0.0, 0.0]
    rng = np.random.default_rng(5)
    nodes.velocity[:] = rng.normal(size=nodes.velocity.shape)
    sim._update_forces()
    return sim, F


def test_a_stretch_gets_nodes_in_its_gaps_with_mass_and_momentum_kept():
    sim, F = _stretched_cube(1.8)
    nodes = sim.nodes
    count, mass = nodes.count, nodes.mass.sum()
    momentum = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    x = nodes.position.copy()
    h = nodes.support_radius.copy()
    assert rereference_stage(sim._world)
    nodes = sim.nodes
    assert nodes.count > count
    assert abs(nodes.mass.sum() - mass) <= 1e-12 * mass
    after = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    np.testing.assert_allclose(after, momentum, rtol=0, atol=1e-12 * np.abs(momentum).max())
    np.testing.assert_allclose(nodes.position[:count], x, atol=1e-12)  # old nodes stay put
    assert (nodes.support_radius[:count] <= h + 1e-15).all()           # fixed supports
    # the new nodes lie inside the stretched box, and every node still sees a 3-D
    # neighbourhood: no layer of nodes came apart from the next
    half = 0.1 * np.diag(F)
    assert (np.abs(nodes.rest_position[count:]) <= half + 1e-9).all()
    assert (sim.neighborhood.rank == 3).all()
    assert sim.fragments().max() == 0


def test_hencky_norm_of_a_rotated_uniaxial_stretch():
    from phyxel.integrate.constraints import rotation_matrix
    from phyxel.mechanics.ductile import hencky_norm

    lam = 2.5
    F = rotation_matrix([0.3, -0.2, 0.9]) @ np.diag([lam, lam ** -0.5, lam ** -0.5])
    np.testing.assert_allclose(hencky_norm(F[None]), [np.log(lam) * np.sqrt(1.5)], rtol=1e-12)


def test_a_body_drawn_past_its_ductile_strain_loses_its_strength():
    from phyxel.mechanics.ductile import ductile_stage

    extra = ("\nfracture_threshold = 1.0e9\nductile_strain = 0.5\nplastic_yield = 0.1"
             "\nplastic_creep = 1.0")
    sim, _ = _stretched_cube(1.4, extra)  # true strain |ln U| = 1.5^0.5 ln 1.4 = 0.41
    rereference(sim._world, [0])
    sim._update_forces()
    ductile_stage(sim._world)
    assert (sim.nodes.threshold == 1.0e9).all()
    sim, F = _stretched_cube(1.6, extra)  # 0.58 > 0.5, before and after a re-reference
    ductile_stage(sim._world)
    # its uniaxial yield stress E y / √(1 + 2ν²), ν = 0.3
    np.testing.assert_allclose(sim.nodes.threshold, 1.0e5 * 0.1 / np.sqrt(1.18), rtol=1e-12)
    sim, F = _stretched_cube(1.6, extra)
    count = sim.nodes.count
    rereference(sim._world, [0])
    sim._update_forces()
    H = sim.nodes.drawn_strain[:count]
    drawn = np.sqrt((H[:, :3] ** 2).sum(1) + 2 * (H[:, 3:] ** 2).sum(1))
    np.testing.assert_allclose(drawn, np.log(1.6) * np.sqrt(1.5), rtol=1e-6)
    assert (sim.nodes.threshold == 1.0e9).all()
    ductile_stage(sim._world)
    np.testing.assert_allclose(sim.nodes.threshold, 1.0e5 * 0.1 / np.sqrt(1.18), rtol=1e-12)


def test_drawn_strain_adds_up_a_drawing_and_cancels_a_reversal():
    """The drawn strain is the true strain of the whole deformation over re-references: two
    coaxial draws add their logarithms, rotated or not; a bend one way and back (a strand
    leaving a grip) leaves nothing, where a sum of norms |ln U| would count it twice."""
    from phyxel.integrate.constraints import rotation_matrix
    from phyxel.mechanics.ductile import accumulated_drawn_strain

    def norm(H):
        return np.sqrt((H[:, :3] ** 2).sum(1) + 2 * (H[:, 3:] ** 2).sum(1))

    def draw(lam):
        return np.diag([lam, lam ** -0.5, lam ** -0.5])

    R1, R2 = rotation_matrix([0.3, -0.2, 0.9]), rotation_matrix([-0.5, 0.4, 0.1])
    H = accumulated_drawn_strain(np.zeros((1, 6)), (R1 @ draw(1.3))[None])
    np.testing.assert_allclose(norm(H), np.sqrt(1.5) * np.log(1.3), rtol=1e-12)
    # the next draw along the same material line, now turned by R1, then the frame turns by R2
    second = R2 @ R1 @ draw(1.5) @ R1.T
    np.testing.assert_allclose(norm(accumulated_drawn_strain(H, second[None])),
                               np.sqrt(1.5) * np.log(1.3 * 1.5), rtol=1e-12)
    back = R2 @ R1 @ draw(1.3) @ R1.T @ np.linalg.inv(R1 @ draw(1.3) @ draw(1.3) @ R1.T)
    assert norm(accumulated_drawn_strain(H, back[None]))[0] < 1e-12


def test_one_node_drawn_far_does_not_tear_a_body_drawn_little():
    """The drawn strain that tears is the mean over a node's support (a nonlocal damage
    variable): one node's value past the limit is not enough, a region's is."""
    from phyxel.mechanics.ductile import drawn_past_limit, nonlocal_drawn_strain

    extra = ("\nfracture_threshold = 1.0e9\nductile_strain = 0.5\nplastic_yield = 0.1"
             "\nplastic_creep = 1.0")
    sim, _ = _stretched_cube(1.4, extra)  # true strain 1.5^0.5 ln 1.4 = 0.41 everywhere
    world, nodes = sim._world, sim.nodes
    rows = np.arange(nodes.count)
    np.testing.assert_allclose(nonlocal_drawn_strain(world), np.sqrt(1.5) * np.log(1.4),
                               rtol=1e-9)
    lone = int(np.argmin(np.linalg.norm(nodes.rest_position, axis=1)))
    nodes.drawn_strain[lone] = [0.12, -0.06, -0.06, 0.0, 0.0, 0.0]  # 0.56 alone
    assert not drawn_past_limit(world, rows).any()
    nodes.drawn_strain[:] = [0.12, -0.06, -0.06, 0.0, 0.0, 0.0]     # the whole body
    assert drawn_past_limit(world, rows).all()


def test_new_nodes_take_an_affine_field_exactly_beside_cracks():
    """In a cracked cube under an affine deformation and an affine velocity field (a large
    rotation with a stretch, a spin), every new node starts in the field: its displacement
    is the affine one at its rest position, and momentum is kept. The first-order expansion about
    the parent with the parent's shape functions was not: a cut node's d_ij are scaled down
    (the stiffness cap) or zeroed (a sliver node, rank < 3), and its new nodes started with
    the parent's displacement off by a fraction of the rotation."""
    from phyxel.integrate.constraints import rotation_matrix

    sim = _cube()
    nodes = sim.nodes
    F = rotation_matrix([0.0, 0.0, 0.8]) @ np.diag([1.05, 0.97, 1.0])
    L = np.array([[0.0, -2.0, 0.5], [2.0, 0.1, 0.0], [-0.5, 0.0, -0.1]])
    X = nodes.rest_position
    nodes.displacement[:] = X @ (F - np.eye(3)).T
    nodes.velocity[:] = [0.3, -0.2, 0.1] + X @ L.T
    sim.add_crack_surface(planar_cut([0.0, 0.0, 0.013], [0.1, 0.0, 1.0], 0.3))
    sim.add_crack_surface(planar_cut([0.0, 0.0, -0.03], [0.0, 0.1, 1.0], 0.3))
    count = sim.nodes.count
    momentum = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    parents = resample(sim._world, np.arange(count), np.random.default_rng(0))
    assert len(parents) > 0
    nodes = sim.nodes
    X = nodes.rest_position
    u = X @ (F - np.eye(3)).T
    # exact where the nodes a new node sees span 3D; in the sliver they barely do and the
    # regularised fit is off by < 0.1% of the field (the parent's expansion: 20%)
    assert np.abs(nodes.displacement - u).max() < 3e-3 * np.abs(u).max()
    # the velocities are the field's up to one shift per family, which keeps momentum
    after = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    np.testing.assert_allclose(after, momentum, rtol=0, atol=1e-12 * np.abs(momentum).max())


def test_a_pair_cut_for_good_stays_cut_when_its_nodes_are_rebuilt():
    """Cracks do not heal (§3.2): a pair whose ω' fell to 0 keeps it through the rebuild of
    the graph after resampling, also where its node changed (its pairs tested again)."""
    from phyxel.sampling.rebuild import rebuild_derived

    sim = _cube()
    sim.add_crack_surface(planar_cut([0.0, 0.0, 0.013], [0.0, 0.0, 1.0], 0.05))
    world, nbr = sim._world, sim.neighborhood
    source = nbr.sources()
    # a pair the crack does not cross, cut earlier (a front that passed and moved on)
    k = int(np.flatnonzero((nbr.transparency_weight >= nbr.weight) & (nbr.weight > 0.1))[0])
    i, j = int(source[k]), int(nbr.indices[k])
    nbr.transparency_weight[k] = 0.0
    world.pair_cuts.crack[k] = -1
    changed = np.zeros(sim.nodes.count, bool)
    changed[i] = True
    rebuild_derived(world, changed)
    nbr = sim.neighborhood
    row = slice(nbr.offsets[i], nbr.offsets[i + 1])
    assert nbr.transparency_weight[row][nbr.indices[row] == j] == 0.0


def test_resampling_a_twisted_cracked_bar_keeps_its_energy():
    """The paper's Fig. 11 bar (preview size) twisted 8 frames until a dozen fronts run
    through it, then resampled everywhere at once (Ω_min = 10): mass and momentum are kept
    exactly and the kinetic + elastic energy changes by under 2%. Before: +43% (17 J of
    40 J), most of it in new nodes at 8× their parent's strain energy density (new nodes
    around fronts measuring the opening of partly transparent cracks, new nodes seeing round
    the edge of a crack their parent sees cut, and the parent's capped gradient)."""
    import dataclasses
    from pathlib import Path

    from phyxel import load_scene

    root = Path(__file__).resolve().parents[1]
    sim = Simulation(load_scene(root / "scenes/paper/fig11_twisted_bar.toml").preview())
    sim.advance(8 / 30)
    assert len(sim.crack_fronts) >= 3

    def energy():
        e = sim.energy()
        return e["kinetic"] + e["elastic"]

    world, nodes = sim._world, sim.nodes
    count, mass, before = nodes.count, nodes.mass.sum(), energy()
    momentum = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    world.model = dataclasses.replace(world.model, resample_omega=10.0)
    resample(world, np.arange(count), np.random.default_rng(0))
    nodes = sim.nodes
    assert nodes.count > count
    assert abs(nodes.mass.sum() - mass) <= 1e-12 * mass
    after = (nodes.mass[:, None] * nodes.velocity).sum(axis=0)
    np.testing.assert_allclose(after, momentum, rtol=0, atol=1e-12 * nodes.mass.sum())
    assert abs(energy() - before) < 0.02 * before
