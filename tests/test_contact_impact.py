"""A heavy rigid ball into a brittle wall block (a small version of scenes/wall_shot.toml,
issue 6): the impact must not create energy, and no wall node may be thrown off much faster
than the ball."""

from __future__ import annotations

import numpy as np

from phyxel import Scene, Simulation
from phyxel.contact.stage import contact_energy

SPEED = 3.5
"""Impact speed of the ball [m/s]."""

SCENE = f"""
name = "ball_into_block"
[simulation]
frames = 1
fps = 60
contact_friction = 0.5
rigid_fragment_nodes = 40
gravity = [0.0, 0.0, 0.0]
[materials.plaster]
density = 1500.0
young = 1.0e7
poisson = 0.25
damping = 0.0001
fracture_threshold = 2.0e4
[materials.iron]
density = 11000.0
young = 7.3e7
poisson = 0.25
[[bodies]]
name = "wall"
material = "plaster"
shape = {{ kind = "box", size = [0.3, 0.3, 0.1] }}
position = [0.0, 0.0, 0.0]
resolution = 3
surfels = 3000
[[bodies]]
name = "ball"
material = "iron"
shape = {{ kind = "sphere", radius = 0.06 }}
position = [0.01, 0.005, -0.115]
velocity = [0.0, 0.0, {SPEED}]
resolution = 2
surfels = 600
[[constraints]]
kind = "fixed"
body = "wall"
region = {{ min = [-0.2, -0.2, -0.1], max = [0.2, -0.12, 0.1] }}
"""


def test_rigid_ball_impact_on_a_brittle_block_creates_no_energy():
    """A 10 kg iron ball (32 nodes, rigid) at 3.5 m/s into a plaster block (128 nodes) held
    at its foot, which cracks. The system only dissipates (Kelvin–Voigt and contact
    damping, friction), so the total energy — kinetic + elastic + the penalty springs'
    energy between the parts — must never exceed its initial value by more than the
    leap-frog's bounded energy error of a stiff spring at ω_c Δt = 0.3, ~(ω_c Δt)²/4 ≈ 2%.
    A free light node struck by a much heavier elastic ball leaves at most at twice its
    speed; the wall's own waves may add some, so no wall node may exceed 3 × the impact
    speed. Before the fix (a contact reach that jumped with the direction, birth tolerances
    forgiving the ball when a chip broke off the wall, penalty forces on gaps that jumped
    with no motion) the energy rose to 3.0 × its initial value and a wall node reached 41 m/s
    (measured 1.000 and 6.6 m/s after)."""
    sim = Simulation(Scene.from_toml(SCENE, base_dir="."))
    world = sim._world
    wall = world.nodes.body == 0
    e0 = sim.energy()["total"]
    worst, fastest, pairs = e0, 0.0, 0
    for _ in range(int(0.03 / sim.time_step)):
        sim.step()
        energy = sim.energy()
        assert energy["contact"] == contact_energy(world)  # the springs are in the total
        worst = max(worst, energy["total"])
        fastest = max(fastest, float(np.linalg.norm(sim.nodes.velocity[wall], axis=1).max()))
        pairs = max(pairs, world.contact.pair_count)
    assert pairs > 0  # the ball struck
    assert sim.fragments().max() >= 2  # and the block cracked: a piece broke off
    assert worst <= 1.02 * e0, (worst, e0)
    assert fastest <= 3.0 * SPEED, fastest
