"""The public API of DESIGN.md as a user calls it."""

from __future__ import annotations

import numpy as np

import phyxel
from phyxel import Simulation
from tests.physics_scenes import box_scene, material


def _sim():
    return Simulation(box_scene((0.3, 0.2, 0.1), 3, mat=material(young=1e5), surfels=800))


def test_public_names():
    for name in ("Scene", "Simulation", "load_scene", "SceneError", "SimulationBlowUp"):
        assert hasattr(phyxel, name) and name in phyxel.__all__


def test_displacement_and_velocity_are_writable_views_of_the_state():
    sim = _sim()
    sim.nodes.displacement[:, 1] += 0.01
    sim.nodes.velocity[:, 0] = 0.5
    np.testing.assert_allclose(sim.nodes.position, sim.nodes.rest_position + [0, 0.01, 0])
    t0 = sim.time
    sim.step()
    assert sim.time == t0 + sim.time_step
    assert np.allclose(sim.nodes.displacement[:, 0], sim.time_step * 0.5, rtol=1e-3)


def test_surfels_follow_an_affine_deformation_exactly():
    """Free-form deformation reproduces x = F X + b for positions and F⁻ᵀ for normals."""
    sim = _sim()
    F = np.array([[1.1, 0.2, 0.0], [0.0, 0.9, 0.1], [0.05, 0.0, 1.2]])
    b = np.array([0.1, -0.2, 0.3])
    X = sim.nodes.rest_position
    sim.nodes.displacement[:] = X @ F.T + b - X
    P = sim.surfels.rest_position
    position, normal = sim.surfels.deformed()
    np.testing.assert_allclose(position, P @ F.T + b, atol=1e-10)
    expected = sim._world.surfels.rest_normal @ np.linalg.inv(F)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(normal, expected, atol=1e-10)
    assert sim.surfels.count == len(sim.surfels.radius) == len(sim.surfels.sheet)
    assert set(np.unique(sim.surfels.kind)) == {0}


def test_energy_and_fragments():
    sim = _sim()
    energy = sim.energy()
    assert set(energy) >= {"kinetic", "elastic", "gravity"}
    assert energy["elastic"] == 0.0
    sim.nodes.displacement[:, 0] = 0.01 * sim.nodes.rest_position[:, 0]  # a 1% stretch
    assert sim.energy()["elastic"] > 0.0  # the energy of the state as it is now
    assert np.all(sim.fragments() == 0)
    assert sim.crack_fronts == []


def test_advance_reports_a_blow_up():
    import dataclasses

    import pytest

    sim = _sim()
    sim.model = dataclasses.replace(sim.model, time_step=sim.model.time_step * 10)
    sim._world.model = sim.model
    sim.nodes.velocity[:] = np.random.default_rng(0).normal(size=sim.nodes.velocity.shape)
    with pytest.raises(phyxel.SimulationBlowUp, match="t = "):
        sim.advance(200 * sim.time_step)
