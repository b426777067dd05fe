"""The solver against theory (VALIDATION.md B3–B6, B13): conservation, wave speed, beam
deflection, Poisson contraction, plasticity."""

from __future__ import annotations

import numpy as np

from phyxel import Simulation
from tests.physics_scenes import box_scene, material, momentum

SOFT = material(young=1e6, poisson=0.3, density=1000.0)


def _free_block(**kw):
    sim = Simulation(box_scene((0.4, 0.3, 0.2), 3, mat=SOFT, velocity=(0.3, -0.2, 0.1),
                               angular_velocity=(1.0, 2.0, -0.5), **kw))
    rng = np.random.default_rng(0)
    sim.nodes.velocity[:] += rng.normal(size=sim.nodes.velocity.shape) * 0.05
    return sim


def test_linear_and_angular_momentum_are_conserved():
    """B3: a free, spinning, deforming block; 1000 steps."""
    sim = _free_block()
    p0, L0 = momentum(sim)
    speed_sum = float((sim.nodes.mass * np.linalg.norm(sim.nodes.velocity, axis=1)).sum())
    for _ in range(1000):
        sim.step()
    p1, L1 = momentum(sim)
    assert np.abs(sim.nodes.displacement).max() > 0.01  # it did move and deform
    assert np.linalg.norm(p1 - p0) / (np.linalg.norm(p0) + speed_sum) < 1e-12
    lever = float(np.abs(sim.nodes.position).max())
    assert np.linalg.norm(L1 - L0) / (np.linalg.norm(L0) + speed_sum * lever) < 1e-10


def test_damping_keeps_momentum_and_leaves_rigid_rotation_alone():
    """Kelvin–Voigt damping acts on the strain rate only: momentum is kept and a rigidly
    spinning body keeps its kinetic energy."""
    sim = Simulation(box_scene((0.4, 0.3, 0.2), 3, mat=material(damping=0.01),
                               angular_velocity=(0.0, 3.0, 0.0)))
    e0 = sim.energy()["kinetic"]
    p0, L0 = momentum(sim)
    for _ in range(300):
        sim.step()
    p1, L1 = momentum(sim)
    assert np.linalg.norm(L1 - L0) < 1e-10 * np.linalg.norm(L0)
    speed_sum = float((sim.nodes.mass * np.linalg.norm(sim.nodes.velocity, axis=1)).sum())
    assert np.linalg.norm(p1 - p0) < 1e-12 * speed_sum
    energy = sim.energy()
    # the centrifugal stretch takes a little energy; rigid rotation itself is not damped
    assert energy["kinetic"] > 0.99 * e0


def test_undamped_energy_does_not_drift():
    """B3: total energy of a vibrating free block stays within 1% over 10 periods."""
    sim = Simulation(box_scene((0.5, 0.1, 0.1), 4, mat=SOFT))
    X = sim.nodes.rest_position
    # first free–free longitudinal mode of the bar: u_x ∝ sin(π x / L)
    sim.nodes.velocity[:, 0] = 0.05 * np.sin(np.pi * X[:, 0] / 0.5)
    c0 = np.sqrt(1e6 / 1000)
    period = 2 * 0.5 / c0
    sim.step()
    e0 = sim.energy()["total"]
    energies = []
    for _ in range(int(10 * period / sim.time_step)):
        sim.step()
        energies.append(sim.energy()["total"])
    energies = np.array(energies)
    assert np.abs(energies - e0).max() / e0 < 1e-2
    slope = np.polyfit(np.arange(len(energies)) * sim.time_step / period, energies, 1)[0]
    assert abs(slope) < 1e-3 * e0


def test_free_free_bar_axial_period_matches_thin_bar_theory():
    """B5: free–free bar, first longitudinal mode T = 2L/c₀ within 8%."""
    L = 1.0
    sim = Simulation(box_scene((L, 0.06, 0.06), 6, mat=SOFT))
    X = sim.nodes.rest_position
    sim.nodes.velocity[:, 0] = 0.01 * np.cos(np.pi * (X[:, 0] + L / 2) / L)
    left = X[:, 0] < X[:, 0].min() + 0.03
    right = X[:, 0] > X[:, 0].max() - 0.03
    c0 = np.sqrt(1e6 / 1000)
    expected = 2 * L / c0
    times, stretch = [], []
    while sim.time < 2.2 * expected:
        sim.step()
        u = sim.nodes.displacement[:, 0]
        times.append(sim.time)
        stretch.append(u[right].mean() - u[left].mean())
    stretch = np.array(stretch)
    crossings = np.flatnonzero(np.diff(np.sign(stretch)) > 0)
    t = np.array(times)
    # interpolate the upward zero crossings, one period apart
    up = [t[k] - stretch[k] * (t[k + 1] - t[k]) / (stretch[k + 1] - stretch[k])
          for k in crossings]
    assert len(up) >= 1
    first_down = np.flatnonzero(np.diff(np.sign(stretch)) < 0)
    down = [t[k] - stretch[k] * (t[k + 1] - t[k]) / (stretch[k + 1] - stretch[k])
            for k in first_down]
    # the stretch starts at 0 going down (cos velocity): zero crossings every half period
    zeros = np.sort(np.array(up + down))
    measured = 2 * np.mean(np.diff(zeros))
    assert abs(measured - expected) / expected < 0.08, (measured, expected)


def _settle(sim, duration, rate):
    """Mass-proportional damping in the test loop (VALIDATION.md: static answers from
    explicit dynamics): v ← v (1 − rate Δt) after every step."""
    keep = 1.0 - rate * sim.time_step
    for _ in range(int(duration / sim.time_step)):
        sim.step()
        sim.nodes.velocity[:] *= keep


def test_cantilever_tip_deflection_under_gravity():
    """B6: tip deflection qL⁴/(8EI) within 15% (Timoshenko adds 1%)."""
    L, b = 1.0, 0.1
    clamp = 0.1
    E, rho, g = 1e8, 1000.0, 9.81
    scene = box_scene(
        (L + clamp, b, b), 6, mat=material(young=E, poisson=0.3, density=rho),
        position=(L / 2 - clamp / 2, 0, 0), gravity=(0, -g, 0),
        constraints="""
[[constraints]]
kind = "fixed"
body = "b"
region = { min = [-0.2, -0.2, -0.2], max = [0.0, 0.2, 0.2] }
""")
    sim = Simulation(scene)
    _settle(sim, 0.3, rate=60.0)
    X = sim.nodes.rest_position
    tip = X[:, 0] > X[:, 0].max() - 0.02
    deflection = -sim.nodes.displacement[tip, 1].mean()
    I = b**4 / 12
    q = rho * g * b * b
    w_eb = q * L**4 / (8 * E * I)
    w_timo = w_eb + q * L**2 / (2 * (5 / 6) * (E / 2.6) * b * b)
    assert abs(deflection - w_timo) / w_timo < 0.15, (deflection, w_timo)
    # no lateral deflection of the beam axis (local u_z = ν κ y z of anticlastic bending,
    # up to ~4e-5 m at the clamp here, is physical and averages out over a section)
    assert abs(sim.nodes.displacement[tip, 2].mean()) < 1e-3 * deflection


def test_poisson_contraction_under_uniaxial_tension():
    """B4: a 4:1:1 bar pulled by end tractions: ε_lat/ε_ax = −ν within 0.03, σ = Eε ±10%."""
    nu, E = 0.3, 1e6
    sim = Simulation(box_scene((0.8, 0.2, 0.2), 5, mat=material(young=E, poisson=nu)))
    X = sim.nodes.rest_position
    ends = 0.06
    left = X[:, 0] < X[:, 0].min() + ends
    right = X[:, 0] > X[:, 0].max() - ends
    stress = 1e-3 * E
    area = 0.2 * 0.2
    force = stress * area
    per_node_left = force / left.sum()
    per_node_right = force / right.sum()
    keep = 1.0 - 60.0 * sim.time_step
    for _ in range(int(0.4 / sim.time_step)):
        sim.step()
        sim.nodes.velocity[left, 0] -= per_node_left * sim.time_step / sim.nodes.mass[left]
        sim.nodes.velocity[right, 0] += per_node_right * sim.time_step / sim.nodes.mass[right]
        sim.nodes.velocity[:] *= keep
    mid = np.abs(X[:, 0]) < 0.8 / 6
    G = sim.displacement_gradient[mid].mean(0)
    axial = G[0, 0]
    lateral = 0.5 * (G[1, 1] + G[2, 2])
    assert abs(-lateral / axial - nu) < 0.03, (-lateral / axial)
    assert abs(axial * E - stress) / stress < 0.10, (axial * E, stress)


def test_plastic_strain_is_bounded_and_permanent():
    """B13: above yield the plastic strain grows but never beyond plastic_max, and the bar
    keeps a permanent set after release; below yield nothing changes permanently."""
    def pull(yield_strain):
        mat = material(young=1e5, poisson=0.3, damping=0.002, plastic_yield=yield_strain,
                       plastic_creep=200.0, plastic_max=0.05)
        sim = Simulation(box_scene((0.6, 0.15, 0.15), 4, mat=mat))
        X = sim.nodes.rest_position
        # a stretching velocity field, then free vibration with test-side damping
        sim.nodes.velocity[:, 0] = 0.4 * X[:, 0] / 0.3
        worst = 0.0
        for _ in range(int(0.3 / sim.time_step)):
            sim.step()
            sim.nodes.velocity[:] *= 1.0 - 60.0 * sim.time_step
            norms = np.sqrt((sim.nodes.plastic_strain[:, :3] ** 2).sum(1)
                            + 2 * (sim.nodes.plastic_strain[:, 3:] ** 2).sum(1))
            worst = max(worst, norms.max())
        length = np.ptp(sim.nodes.position[:, 0]) - np.ptp(X[:, 0])
        return worst, length, sim

    worst, set_length, _ = pull(0.01)
    assert 0.01 < worst <= 0.05 + 1e-12
    residual = set_length / 0.6
    assert 1e-3 < residual <= 0.05  # permanently longer, by at most plastic_max
    worst, set_length, sim = pull(10.0)
    assert worst == 0.0
    assert abs(set_length) / 0.6 < 1e-4
    assert np.abs(sim.nodes.displacement).max() < 2e-3
