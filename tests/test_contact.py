"""Contact between parts, moving obstacles and rigid fragments against conservation laws and
closed-form answers (issue 6)."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Scene, Simulation
from phyxel.fracture.surface import CrackSet, CrackSurface, planar_cut
from tests.physics_scenes import material


def _scene(bodies: list[dict], *, gravity=(0.0, -9.81, 0.0), simulation="", obstacles="",
           mat=None) -> Scene:
    text = f"""
name = "contact"
[simulation]
frames = 2
fps = 30
gravity = [{gravity[0]}, {gravity[1]}, {gravity[2]}]
{simulation}
[materials.m]
{mat or material(young=2e5, damping=0.001)}
"""
    for index, body in enumerate(bodies):
        velocity = body.get("velocity", (0.0, 0.0, 0.0))
        spin = body.get("angular_velocity", (0.0, 0.0, 0.0))
        text += f"""
[[bodies]]
name = "b{index}"
material = "m"
shape = {body["shape"]}
position = [{body["position"][0]}, {body["position"][1]}, {body["position"][2]}]
velocity = [{velocity[0]}, {velocity[1]}, {velocity[2]}]
angular_velocity = [{spin[0]}, {spin[1]}, {spin[2]}]
resolution = {body.get("resolution", 3)}
surfels = {body.get("surfels", 1500)}
"""
    return Scene.from_toml(text + obstacles, base_dir=".")


GROUND = '[[obstacles]]\nkind = "plane"\nfriction = 0.5\n'


def _settle(sim: Simulation, duration: float) -> None:
    """Run with a little extra velocity damping so the stack comes to rest."""
    for _ in range(int(duration / sim.time_step)):
        sim.step()
        sim.nodes.velocity[:] *= 1.0 - 20.0 * sim.time_step


def _surface_y(sim: Simulation, body: int) -> np.ndarray:
    return sim.surfels.position()[sim._world.surfels.body == body, 1]


@pytest.mark.parametrize("rigid_bottom", [False, True], ids=["elastic", "rigid_bottom"])
def test_block_resting_on_another_does_not_sink_into_it(rigid_bottom):
    """The upper block's bottom face settles on the lower block's top face: within a quarter
    of the node spacing of it, neither sunk in nor floating; also when the lower block has
    few enough nodes to move as a rigid body (rigid pieces still collide, with the ground
    and with the block on them)."""
    scene = _scene([
        {"shape": '{ kind = "box", size = [0.2, 0.1, 0.2] }', "position": (0.0, 0.05, 0.0)},
        {"shape": '{ kind = "box", size = [0.12, 0.1, 0.12] }',
         "position": (0.01, 0.1505, 0.0)},
    ], obstacles=GROUND, simulation="rigid_fragment_nodes = 300" if rigid_bottom else "")
    sim = Simulation(scene)
    rigid = sim.rigid_fragments()
    assert len(rigid) == int(rigid_bottom)
    if rigid_bottom:  # 256 nodes below, 328 above (the smaller box gets finer cells)
        assert (sim.nodes.body[rigid[0]] == 0).all()
    _settle(sim, 0.4)
    spacing = float(np.median(sim.nodes.spacing))
    overlap = _surface_y(sim, 0).max() - _surface_y(sim, 1).min()
    assert abs(overlap) < 0.25 * spacing, (overlap, spacing)
    assert np.linalg.norm(sim.nodes.velocity, axis=1).max() < 0.05
    assert sim._world.contact.pair_count > 20


def test_piece_cut_off_rests_on_the_fracture_face():
    """A column cut through by a prescribed crack is two fragments; the upper one rests on
    the fracture face of the lower one instead of falling through it."""
    scene = _scene([{"shape": '{ kind = "box", size = [0.12, 0.24, 0.12] }',
                     "position": (0.0, 0.1205, 0.0)}], obstacles=GROUND)
    sim = Simulation(scene)
    sim.add_crack_surface(planar_cut([0.0, 0.13, 0.0], [0.0, 1.0, 0.0], 0.2))
    labels = sim.fragments()
    assert labels.max() == 1
    upper = labels == labels[np.argmax(sim.nodes.rest_position[:, 1])]
    _settle(sim, 0.3)
    spacing = float(np.median(sim.nodes.spacing))
    drop = (sim.nodes.rest_position[upper, 1] - sim.nodes.position[upper, 1]).mean()
    lower_drop = (sim.nodes.rest_position[~upper, 1] - sim.nodes.position[~upper, 1]).mean()
    assert drop - lower_drop < 0.25 * spacing, (drop, lower_drop, spacing)


def _momentum(sim):
    nodes = sim.nodes
    return (nodes.mass[:, None] * nodes.velocity).sum(0)


def test_head_on_collision_conserves_momentum_and_bounces():
    """Two free bodies meet head on without gravity: the contact forces are equal and
    opposite (momentum to round-off), the bodies separate afterwards and the total energy
    does not grow."""
    scene = _scene([
        {"shape": '{ kind = "box", size = [0.1, 0.1, 0.1] }', "position": (-0.07, 0.0, 0.0),
         "velocity": (1.0, 0.0, 0.0)},
        {"shape": '{ kind = "sphere", radius = 0.06 }', "position": (0.08, 0.01, 0.0),
         "velocity": (-0.5, 0.0, 0.0)},
    ], gravity=(0.0, 0.0, 0.0), mat=material(young=1e5))
    sim = Simulation(scene)
    nodes = sim.nodes
    p0 = _momentum(sim)
    scale = float(np.sum(nodes.mass * np.linalg.norm(nodes.velocity, axis=1)))
    e0 = sim.energy()["total"]
    touched, worst = False, 0.0
    for _ in range(int(0.2 / sim.time_step)):
        sim.step()
        touched |= sim._world.contact.pair_count > 0
        worst = max(worst, float(np.linalg.norm(_momentum(sim) - p0)) / scale)
    assert touched
    assert worst < 1e-12, worst
    a = nodes.body == 0
    va = (nodes.mass[a, None] * nodes.velocity[a]).sum(0) / nodes.mass[a].sum()
    vb = (nodes.mass[~a, None] * nodes.velocity[~a]).sum(0) / nodes.mass[~a].sum()
    assert vb[0] - va[0] > 0.3 * 1.5, (va, vb)  # separating, with restitution > 0.3
    assert sim.energy()["total"] <= e0 * (1.0 + 1e-3)


@pytest.mark.parametrize("rigid", [False, True], ids=["elastic", "rigid"])
def test_energy_does_not_grow_through_contact(rigid):
    """An undamped, frictionless block dropped onto another: kinetic + elastic + potential
    energy never rises above its initial value (the penalty springs only store and damp);
    also when both blocks move as rigid bodies (the rigid leap-frog with contact kicks)."""
    scene = _scene([
        {"shape": '{ kind = "box", size = [0.2, 0.1, 0.2] }', "position": (0.0, 0.05, 0.0)},
        {"shape": '{ kind = "box", size = [0.1, 0.1, 0.1] }', "position": (0.02, 0.2, 0.01)},
    ], simulation="contact_friction = 0.0" + ("\nrigid_fragment_nodes = 1000" if rigid else ""),
        obstacles=GROUND.replace("0.5", "0.0"), mat=material(young=2e5))
    sim = Simulation(scene)
    assert len(sim.rigid_fragments()) == (2 if rigid else 0)
    e0 = sim.energy()["total"]
    energies, pairs = [], 0
    for step in range(int(0.25 / sim.time_step)):
        sim.step()
        pairs = max(pairs, sim._world.contact.pair_count)
        if step % 10 == 0:
            energies.append(sim.energy()["total"])
    assert pairs > 10
    drop = abs(sim.nodes.rest_position[:, 1].min())  # potential energy scale m g h
    mass = float(sim.nodes.mass[sim.nodes.body == 1].sum())
    assert max(energies) - e0 < 1e-3 * mass * 9.81 * (0.2 - 0.1 + drop), (max(energies), e0)


def test_rigid_fragment_keeps_its_angular_momentum_in_free_flight():
    """A piece below rigid_fragment_nodes tumbles about a non-principal axis under gravity:
    it stays exactly rigid, its centre follows the parabola, its angular momentum about the
    centre stays constant to round-off and its rotational energy is kept, while its angular
    velocity precesses (Euler's equations, no torque)."""
    scene = _scene([{"shape": '{ kind = "box", size = [0.2, 0.08, 0.04] }',
                     "position": (0.0, 0.5, 0.0), "velocity": (0.3, 1.0, 0.0),
                     "angular_velocity": (4.0, 2.0, 1.0), "resolution": 3}],
                   simulation="rigid_fragment_nodes = 100000", mat=material(young=1e5))
    sim = Simulation(scene)
    nodes = sim.nodes
    assert len(sim.rigid_fragments()) == 1
    m = nodes.mass

    def state():
        x, v = nodes.position, nodes.velocity
        c = (m[:, None] * x).sum(0) / m.sum()
        r = x - c
        L = (m[:, None] * np.cross(r, v)).sum(0)
        I = np.einsum("i,ij->", m, r * r) * np.eye(3) - np.einsum("i,ij,ik->jk", m, r, r)
        omega = np.linalg.solve(I, L)
        return c, L, omega, 0.5 * omega @ L, x.copy()

    c0, L0, w0, k0, x0 = state()
    v0 = (m[:, None] * nodes.velocity).sum(0) / m.sum()
    sim.advance(0.5)
    c1, L1, w1, k1, x1 = state()
    t = sim.time
    np.testing.assert_allclose(c1, c0 + v0 * t + 0.5 * np.array([0, -9.81, 0]) * t * t,
                               atol=1e-10)
    assert np.linalg.norm(L1 - L0) < 1e-10 * np.linalg.norm(L0)
    assert abs(k1 - k0) < 1e-4 * k0
    pick = np.arange(0, nodes.count, max(1, nodes.count // 40))
    d0 = np.linalg.norm(x0[pick, None] - x0[None, pick], axis=2)
    d1 = np.linalg.norm(x1[pick, None] - x1[None, pick], axis=2)
    assert np.abs(d1 - d0).max() < 1e-10
    assert np.linalg.norm(w1 - w0) > 0.1 * np.linalg.norm(w0)  # it precesses


def test_moving_obstacle_pushes_a_block_at_up_to_twice_its_speed():
    """A kinematic sphere at speed V hits a free block head on: like a collision with an
    infinitely heavy body, the block leaves at V(1 + e), 0 < e ≤ 1, and the sphere is where
    its prescribed motion says."""
    speed = 2.0
    obstacles = f"""
[[obstacles]]
kind = "sphere"
center = [-0.2, 0.0, 0.0]
radius = 0.05
velocity = [{speed}, 0.0, 0.0]
friction = 0.0
"""
    scene = _scene([{"shape": '{ kind = "box", size = [0.1, 0.1, 0.1] }',
                     "position": (0.0, 0.0, 0.0)}], gravity=(0.0, 0.0, 0.0),
                   obstacles=obstacles, mat=material(young=1e5))
    sim = Simulation(scene)
    sim.advance(0.2)
    nodes = sim.nodes
    v = (nodes.mass[:, None] * nodes.velocity).sum(0) / nodes.mass.sum()
    assert speed * 1.2 < v[0] <= speed * 2.0 + 1e-9, v
    geometry, velocity = sim.model.obstacles.at(sim.time)
    np.testing.assert_allclose(geometry[0, :3], [-0.2 + speed * sim.time, 0.0, 0.0])
    np.testing.assert_allclose(velocity[0], [speed, 0.0, 0.0])


def test_press_stops_at_its_stop_time():
    """A box press moving down stops at stop_time and stays there."""
    obstacles = """
[[obstacles]]
kind = "box"
center = [0.0, 1.0, 0.0]
size = [0.5, 0.1, 0.5]
velocity = [0.0, -0.5, 0.0]
stop_time = 0.4
"""
    scene = _scene([{"shape": '{ kind = "box", size = [0.1, 0.1, 0.1] }',
                     "position": (0.0, 0.05, 0.0)}], obstacles=obstacles)
    obstacles_at = Simulation(scene).model.obstacles.at
    for time, y, vy in ((0.2, 0.9, -0.5), (0.4, 0.8, 0.0), (3.0, 0.8, 0.0)):
        geometry, velocity = obstacles_at(time)
        assert abs(geometry[0, 1] - y) < 1e-12 and velocity[0, 1] == vy


def _patch_contact(self_distance: float, overlap: float, last_gap: float = -np.inf,
                   velocity: float = 0.0):
    """Two 4 × 4 patches of contact nodes of one part, far apart at rest, one put
    ``overlap`` [m] into the other in world space (planes: the lower patch's top face, the
    upper one's bottom face, each at depth 0.005 below its nodes). ``last_gap``: every
    node's effective gap at the last search; ``velocity``: the upper patch's along −y."""
    from phyxel.contact import _kernels

    spacing, depth = 0.01, 0.005
    grid = np.stack(np.meshgrid(np.arange(4), np.arange(4), indexing="ij"), -1).reshape(-1, 2)
    lower = np.column_stack([grid[:, 0] * spacing, np.zeros(16), grid[:, 1] * spacing])
    upper = lower + [0.0, 2 * depth - overlap, 0.0]
    position = np.concatenate([lower, upper])
    rest = np.concatenate([lower, lower + [1.0, 0.0, 0.0]])
    m = len(position)
    normal = np.zeros((m, _kernels.PLANES, 3))
    normal[:16, 0, 1], normal[16:, 0, 1] = 1.0, -1.0
    plane_depth = np.full((m, _kernels.PLANES), np.inf)
    plane_depth[:, 0] = depth
    candidates = np.arange(m, dtype=np.int64)
    active = candidates.copy()
    reach = 1.5 * spacing
    cells = np.zeros((m, 3), np.int64)
    table = _kernels.hash_table_size(m)
    offsets = np.zeros(table + 1, np.int64)
    entries = np.zeros(m, np.int64)
    _kernels.build_hash(position, active, reach, table, cells, offsets, entries)
    partner, force = np.zeros(m, np.int64), np.zeros((m, 3))
    v = np.zeros((m, 3))
    v[16:, 1] = -velocity
    k = 1e4
    _kernels.pair_contacts(active, candidates, position, normal, plane_depth,
                           np.zeros(m, np.int32), rest, self_distance, v,
                           np.ones(m), np.full(m, spacing), reach, cells, offsets, entries,
                           table, k, 0.0, 0.5, 1e-3, np.zeros(m), np.zeros(m, np.int32),
                           np.full(m, last_gap), partner, force, np.zeros(m))
    total = np.zeros((m, 3))
    _kernels.scatter_pairs(active, candidates, partner, force, total)
    return partner, force, total, k


def test_self_contact_pushes_far_apart_parts_of_one_piece_apart():
    """Nodes of one piece collide only with self contact on and when far apart at rest; the
    pair force is μ k (penetration) along the face normal, equal and opposite."""
    partner, _, _, _ = _patch_contact(self_distance=0.0, overlap=0.002)
    assert (partner < 0).all()
    partner, force, total, k = _patch_contact(self_distance=0.5, overlap=0.002)
    assert (partner >= 0).all()
    np.testing.assert_allclose(force[:16], np.tile([0.0, -0.5 * k * 0.002, 0.0], (16, 1)),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(total.sum(0), 0.0, atol=1e-12)
    partner, _, _, _ = _patch_contact(self_distance=0.5, overlap=-0.001)  # a gap: no contact
    assert (partner < 0).all()
    partner, _, _, _ = _patch_contact(self_distance=2.0, overlap=0.002)  # near at rest
    assert (partner < 0).all()


def test_penalty_springs_are_loaded_only_by_the_approach():
    """The effective gap may fall per step by at most 2 max(−w·n, 0) Δt: a deeper reading
    is the surface model moving, not the nodes, and a penalty force on it would create
    energy (the wall shot's exploding nodes). The helper's Δt = 1 ms, overlap 2 mm, μ = 0.5."""
    overlap = 0.002
    # the bodies as placed (−inf: no bound) get the full force μ k (overlap)
    _, force, _, k = _patch_contact(self_distance=0.5, overlap=overlap)
    np.testing.assert_allclose(force[:16, 1], -0.5 * k * overlap, rtol=1e-9)
    # a first reading after t = 0 (NaN: not searched last step) is measured from 0: no force
    partner, _, _, _ = _patch_contact(self_distance=0.5, overlap=overlap, last_gap=np.nan)
    assert (partner < 0).all()
    # last gap −1 mm, at rest: the spring keeps that 1 mm and no more
    _, force, _, _ = _patch_contact(self_distance=0.5, overlap=overlap, last_gap=-0.001)
    np.testing.assert_allclose(force[:16, 1], -0.5 * k * 0.001, rtol=1e-9)
    # approaching at 0.5 m/s: the gap may fall by 2 × 0.5 × Δt = 1 mm, the full 2 mm counts
    # (damping off in the helper's kernel call, so the force is the spring's)
    _, force, _, _ = _patch_contact(self_distance=0.5, overlap=overlap, last_gap=-0.001,
                                    velocity=0.5)
    np.testing.assert_allclose(force[:16, 1], -0.5 * k * overlap, rtol=1e-9)


def test_single_node_rigid_fragment_flies_on_a_parabola():
    """A fragment of one node has no rotational inertia: the rigid steps move it like a
    point mass (round-off in its centre must not be read as a spin)."""
    from phyxel.contact import _kernels

    X = np.array([[0.1, 0.2, 0.3], [5.0, 5.0, 5.0]])
    u, v = np.zeros((2, 3)), np.array([[0.3, -1.0, 6.0], [0.0, 0.0, 0.0]])
    mass, force = np.array([0.06, 1.0]), np.zeros((2, 3))
    offsets, members = np.array([0, 1], np.int64), np.array([0], np.int64)
    g, dt = np.array([0.0, -9.81, 0.0]), 1e-3
    v0 = v[0].copy()
    for _ in range(100):
        _kernels.rigid_kick_drift(offsets, members, X, u, v, mass, force, g, 0.5 * dt, dt)
        _kernels.rigid_kick(offsets, members, X, u, v, mass, force, g, 0.5 * dt)
    t = 100 * dt
    np.testing.assert_allclose(v[0], v0 + g * t, atol=1e-12)
    np.testing.assert_allclose(u[0], v0 * t + 0.5 * g * t * t, atol=1e-12)
    assert (v[1] == 0).all() and (u[1] == 0).all()


def test_crack_plane_takes_a_slot_from_three_boundary_planes():
    """A node with three shallow boundary planes next to a crack still gets the crack's
    plane (replacing the deepest): the crack is the surface between its part and the piece
    just cut off, and without it the node reads as reaching a spacing into that piece."""
    from phyxel.contact import _kernels

    X = np.zeros((1, 3))
    normal = np.zeros((1, _kernels.PLANES, 3))
    normal[0, :3] = np.eye(3)  # three boundary faces (a corner) ...
    depth = np.array([[0.0, 0.002, 0.004]])  # ... all shallower than the crack
    crack = np.array([[[-1.0, -1.0, -0.006], [1.0, -1.0, -0.006], [0.0, 1.0, -0.006]]])
    _, closest, distance = CrackSet([CrackSurface(crack)]).closest(X, 0.02)
    _kernels.add_crack_planes(X, np.array([0]), closest, distance, np.array([0.02]), normal,
                              depth)
    np.testing.assert_allclose(normal[0, 2], [0.0, 0.0, -1.0])
    assert depth[0, 2] == pytest.approx(0.006)
    np.testing.assert_array_equal(normal[0, :2], np.eye(3)[:2])


def test_a_node_cut_out_alone_is_not_a_contact_node():
    """Three cuts around a corner node of a block leave it a one-node part (dust): it has no
    surface of its own, so it takes no part in part–part contact (the block would read it
    as deep inside itself and fire it off); the block's nodes next to the cuts do."""
    from phyxel.contact.topology import current_topology

    scene = _scene([{"shape": '{ kind = "box", size = [0.12, 0.12, 0.12] }',
                     "position": (0.0, 0.5, 0.0)}])
    sim = Simulation(scene)
    X = sim.nodes.rest_position
    corner = int(np.argmin(X.sum(axis=1)))
    others = np.delete(np.arange(sim.nodes.count), corner)
    for axis in range(3):  # halfway between the corner node and the next layer
        nearest = np.min(X[others, axis][X[others, axis] > X[corner, axis] + 1e-9])
        point = X[corner].copy()
        point[axis] = 0.5 * (X[corner, axis] + nearest)
        normal = np.zeros(3)
        normal[axis] = 1.0
        sim.add_crack_surface(planar_cut(point, normal, 0.04))
    labels = sim.fragments()
    assert (labels == labels[corner]).sum() == 1  # the corner node is alone
    top = current_topology(sim._world)
    assert top.part_count >= 2
    assert corner not in top.candidates
    assert np.isin(np.flatnonzero(labels != labels[corner]), top.candidates).any()


def test_pieces_born_pressed_together_are_not_fired_apart():
    """An undamped column squeezed by 5% is cut through: its halves are born 5% inside each
    other's planes. Only the released elastic energy may push them apart; a penalty spring
    on the birth depth would add ~½ μ ω_c² g² per pair (≈ 20% here). The total energy never
    rises above its value just after the cut."""
    scene = _scene([{"shape": '{ kind = "box", size = [0.12, 0.24, 0.12] }',
                     "position": (0.0, 0.0, 0.0)}], gravity=(0.0, 0.0, 0.0),
                   simulation="contact_friction = 0.0", mat=material(young=2e5))
    sim = Simulation(scene)
    X = sim.nodes.rest_position
    sim.nodes.displacement[:, 1] = -0.05 * X[:, 1]
    sim.add_crack_surface(planar_cut([0.0, 0.0025, 0.0], [0.0, 1.0, 0.0], 0.2))
    assert sim.fragments().max() == 1
    e0 = sim.energy()["total"]
    worst, pairs = e0, 0
    for _ in range(int(0.03 / sim.time_step)):
        sim.step()
        pairs = max(pairs, sim._world.contact.pair_count)
        worst = max(worst, sim.energy()["total"])
    assert pairs > 10  # they are in contact
    assert worst <= e0 * (1.0 + 1e-3), (worst, e0)


def _greedy_planes(X, spacing, positions, normals, planes, cosine):
    """The reference selection: a node's surfel planes sorted by depth, the nearest kept,
    then each next one whose normal differs from all kept (behind −spacing/4: skipped)."""
    depth = (positions - X) @ np.eye(3) * normals
    depth = depth.sum(axis=1)
    kept_depth, kept_normal = [], []
    for q in np.lexsort((np.arange(len(depth)), depth)):
        if len(kept_depth) == planes:
            break
        if depth[q] < -0.25 * spacing:
            continue
        if all(float(n @ normals[q]) <= cosine for n in kept_normal):
            kept_depth.append(max(depth[q], 0.0))
            kept_normal.append(normals[q])
    return kept_depth, kept_normal


def test_surface_planes_from_the_surfel_grid_are_the_greedy_planes_of_the_surfels_in_reach():
    """A node's contact planes (one scan of the kept surfel grid) are those of the surfels of
    its body within its reach, chosen greedily by depth as a brute-force search and sort
    chooses them, also after surfels were appended to the grid."""
    from types import SimpleNamespace

    from scipy.spatial import cKDTree

    from phyxel.contact import _kernels
    from phyxel.contact.surfel_grid import surfel_planes

    rng = np.random.default_rng(4)
    count = 20000

    def normals(k):
        n = rng.normal(size=(k, 3))
        n[: k // 2] = [0.0, 0.0, 1.0]  # half of them on one face: ties in the normals
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    surfels = SimpleNamespace(rest_position=rng.uniform(-1.0, 1.0, (count, 3)),
                              rest_normal=normals(count), body=rng.integers(0, 2, count),
                              count=count)
    nodes = SimpleNamespace(rest_position=rng.uniform(-1.2, 1.2, (60, 3)),
                            body=rng.integers(0, 2, 60), spacing=np.full(60, 0.05))
    world = SimpleNamespace(surfels=surfels, nodes=nodes, contact_grid=None, rereferences=0)
    rows = np.arange(0, 60, 2)
    reach = rng.uniform(0.1, 0.2, len(rows))
    planes, cosine = _kernels.PLANES, _kernels.PLANE_COSINE
    for grow in (False, True):
        if grow:  # new surfels appended: the grid is extended
            surfels.rest_position = np.concatenate([surfels.rest_position,
                                                    rng.uniform(-1.0, 1.0, (3000, 3))])
            surfels.rest_normal = np.concatenate([surfels.rest_normal, normals(3000)])
            surfels.body = np.concatenate([surfels.body, rng.integers(0, 2, 3000)])
            surfels.count = len(surfels.body)
        depth = np.zeros((60, planes))
        normal = np.zeros((60, planes, 3))
        surfel_planes(world, rows, reach, planes, cosine, normal, depth)
        tree = cKDTree(surfels.rest_position)
        used, corners = 0, 0
        for s, i in enumerate(rows):
            within = np.array(tree.query_ball_point(nodes.rest_position[i], reach[s]), np.int64)
            within = within[surfels.body[within] == nodes.body[i]]
            want_depth, want_normal = _greedy_planes(
                nodes.rest_position[i], nodes.spacing[i], surfels.rest_position[within],
                surfels.rest_normal[within], planes, cosine)
            k = len(want_depth)
            used, corners = used + k, corners + (k == planes)
            np.testing.assert_allclose(depth[i, :k], want_depth, rtol=0, atol=1e-15)
            np.testing.assert_array_equal(normal[i, :k], np.reshape(want_normal, (k, 3)))
            assert np.isinf(depth[i, k:]).all() and not normal[i, k:].any()
        assert used > len(rows) and corners > 0  # faces, edges and corners
        assert world.contact_grid.count == surfels.count


def test_part_labels_are_the_weak_components_of_the_live_pairs_as_scipy_numbers_them():
    """``component_labels`` (union–find) against scipy's connected components of the
    graph over pairs with ω' > 0, on random sparse graphs with cut pairs and lone nodes."""
    from types import SimpleNamespace

    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from phyxel.contact.topology import component_labels

    rng = np.random.default_rng(11)
    for n in (1, 7, 60, 400):
        degree = rng.integers(0, 4, n)
        offsets = np.concatenate([[0], np.cumsum(degree)]).astype(np.int64)
        indices = rng.integers(0, n, int(offsets[-1])).astype(np.int32)
        weight = np.where(rng.random(len(indices)) < 0.3, 0.0, rng.random(len(indices)))
        nbr = SimpleNamespace(offsets=offsets, indices=indices, transparency_weight=weight)
        parts, labels = component_labels(nbr, n)
        live = weight > 0
        graph = coo_matrix((np.ones(int(live.sum())), (np.repeat(np.arange(n), degree)[live],
                                                       indices[live])), shape=(n, n))
        expected_parts, expected = connected_components(graph, directed=True,
                                                        connection="weak")
        assert parts == expected_parts
        np.testing.assert_array_equal(labels, expected)


def test_kept_surface_planes_equal_planes_computed_afresh_while_a_plate_shatters(monkeypatch):
    """The contact planes are refreshed only near what changed (new surfels, newly cut
    pairs, new crack triangles) and kept when the parts change, and the closest crack points
    from each step's new triangles only; after every contact stage of a shattering plate they
    must equal the planes and points computed from scratch (as sets: the slot order may
    differ). Missing the crack triangles that grow past a node whose pairs were
    already cut left nodes reading their fracture face up to 7 mm (half a spacing) away."""
    from pathlib import Path

    import phyxel.contact.topology as topology
    import phyxel.simulation as simulation
    from phyxel import load_scene

    stage = simulation.contact_stage
    checked = []

    def checking(world):
        stage(world)
        top = world.contact.topology if world.contact is not None else None
        if top is None or top.depth is None:
            return
        point, distance = topology._closest_crack_points(world)  # over every triangle
        depth, _ = topology._surface_planes(world, point, distance)
        close = distance < world.nodes.spacing  # kept from the new triangles of each step
        checked.append(int(np.count_nonzero(np.abs(top.crack_distance[close] - distance[close])
                                            > 1e-12)))
        fresh = np.sort(np.where(np.isinf(depth), -1.0, depth), axis=1)
        kept = np.sort(np.where(np.isinf(top.depth), -1.0, top.depth), axis=1)
        checked.append(int(np.count_nonzero(np.abs(fresh - kept).max(axis=1) > 1e-12)))

    monkeypatch.setattr(simulation, "contact_stage", checking)
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "plate_drop.toml")
    sim = Simulation(scene)
    for _ in range(8):  # the plate breaks apart within its first frames after impact
        sim.advance(1.0 / scene.simulation.fps)
        if len(checked) > 20 and sim.fragments().max() > 0:
            break
    assert len(checked) > 20 and sim.fragments().max() > 0
    assert max(checked) == 0
