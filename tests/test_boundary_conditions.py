"""Constraints, obstacle contact, friction and explosions against closed-form answers."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from phyxel import Simulation
from tests.physics_scenes import box_scene, material


def test_twisting_constraints_carry_their_nodes_rigidly():
    """Both ends of a bar turn by ±ω t about its axis; the middle twists in between."""
    omega = 2.0
    ends = f"""
[[constraints]]
kind = "moving"
body = "b"
region = {{ min = [-0.5, -0.2, -0.2], max = [-0.35, 0.2, 0.2] }}
angular_velocity = [{omega}, 0.0, 0.0]
[[constraints]]
kind = "moving"
body = "b"
region = {{ min = [0.35, -0.2, -0.2], max = [0.5, 0.2, 0.2] }}
angular_velocity = [{-omega}, 0.0, 0.0]
"""
    sim = Simulation(box_scene((0.8, 0.1, 0.1), 4, mat=material(young=1e5), constraints=ends))
    sim.advance(0.2)
    X, x = sim.nodes.rest_position, sim.nodes.position
    for c, sign in ((0, 1.0), (1, -1.0)):
        held = sim.nodes.constraint == c
        R = Rotation.from_rotvec([sign * omega * sim.time, 0.0, 0.0]).as_matrix()
        np.testing.assert_allclose(x[held], X[held] @ R.T, atol=1e-12)
        v = np.cross([sign * omega, 0.0, 0.0], x[held])
        np.testing.assert_allclose(sim.nodes.velocity[held], v, atol=1e-12)
    middle = np.abs(X[:, 0]) < 0.05
    angle = np.arctan2(x[middle, 2] - 0.0, x[middle, 1]) - np.arctan2(X[middle, 2], X[middle, 1])
    assert np.abs(np.angle(np.exp(1j * angle))).max() < 0.5 * omega * sim.time


def test_block_rests_on_the_ground_without_sinking():
    """Penalty contact: after settling, the lowest surface point is within a quarter of the
    node spacing of the ground."""
    scene = box_scene((0.2, 0.2, 0.2), 3, mat=material(young=2e5, damping=0.001),
                      position=(0, 0.1005, 0), gravity=(0, -9.81, 0),
                      obstacles='[[obstacles]]\nkind = "plane"\nfriction = 0.5')
    sim = Simulation(scene)
    for _ in range(int(0.4 / sim.time_step)):
        sim.step()
        sim.nodes.velocity[:] *= 1.0 - 20.0 * sim.time_step
    lowest = sim.surfels.position()[:, 1].min()
    spacing = float(np.median(sim.nodes.spacing))
    assert abs(lowest) < 0.25 * spacing, (lowest, spacing)
    assert np.linalg.norm(sim.nodes.velocity, axis=1).max() < 0.05


def test_sliding_block_stops_where_coulomb_friction_says():
    """A block sliding at v₀ on a plane with friction μ decelerates at μg and stops after
    v₀²/(2μg)."""
    mu, v0, g = 0.4, 1.0, 9.81
    scene = box_scene((0.2, 0.1, 0.2), 3, mat=material(young=5e5, damping=0.001),
                      position=(0, 0.0502, 0), gravity=(0, -g, 0), velocity=(v0, 0, 0),
                      obstacles=f'[[obstacles]]\nkind = "plane"\nfriction = {mu}')
    sim = Simulation(scene)
    x0 = sim.nodes.position[:, 0].mean()
    sim.advance(1.5 * v0 / (mu * g))
    travelled = sim.nodes.position[:, 0].mean() - x0
    expected = v0**2 / (2 * mu * g)
    assert abs(travelled - expected) / expected < 0.10, (travelled, expected)
    assert abs(sim.nodes.velocity[:, 0].mean()) < 0.02


def test_sphere_and_box_obstacles_stop_a_falling_body():
    for obstacle in ('kind = "sphere"\ncenter = [0.0, -0.3, 0.0]\nradius = 0.3',
                     'kind = "box"\ncenter = [0.0, -0.25, 0.0]\nsize = [1.0, 0.5, 1.0]'):
        scene = box_scene((0.15, 0.15, 0.15), 3, mat=material(young=2e5, damping=0.001),
                          position=(0, 0.2, 0), gravity=(0, -9.81, 0),
                          obstacles=f"[[obstacles]]\n{obstacle}\nfriction = 0.5")
        sim = Simulation(scene)
        sim.advance(0.5)
        assert sim.nodes.position[:, 1].min() > -0.02  # held up by the obstacle top at y = 0


def test_explosion_gives_the_radial_impulse():
    """strength × (1 − r/R) away from the centre, once, at the given time."""
    forces = """
[[forces]]
kind = "explosion"
center = [0.0, 0.0, 0.0]
strength = 4.0
radius = 0.5
time = 0.0
"""
    sim = Simulation(box_scene((0.3, 0.3, 0.3), 3, mat=material(young=1.0), constraints=forces))
    X = sim.nodes.rest_position
    sim.step()
    r = np.linalg.norm(X, axis=1)
    expected = 4.0 * np.clip(1 - r / 0.5, 0, None)[:, None] * X / r[:, None]
    # one step of (very soft) elastic forces perturbs the impulse only slightly
    np.testing.assert_allclose(sim.nodes.velocity, expected, atol=0.02 * 4.0)
    before = sim.nodes.velocity.copy()
    sim.step()
    # not fired again: a second impulse would add `expected` once more
    assert np.abs(sim.nodes.velocity - before).max() < 0.1 * np.abs(expected).max()
