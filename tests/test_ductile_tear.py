"""Ductile fracture (Pauly et al. 2005, §4–5, Fig. 10): a highly plastic bar drawn by two
grips necks and tears in two, along a crack through its drawn-out middle, not at a grip.
Mass is conserved through the re-references, the gap filling and the tear."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.scene import Scene

BAR = """
name = "gum_bar"
[simulation]
frames = 1
gravity = [0.0, -9.81, 0.0]
stabilization = 1.0
resample_omega = 10.0
[materials.gum]
density = 1000.0
young = 1.0e5
poisson = 0.4
damping = 0.0002
plastic_yield = {yield_}
plastic_creep = {creep}
plastic_max = 10.0
rereference_strain = 0.15
fracture_threshold = 1.0e5
ductile_strain = {ductile}
crack_speed = 2.0e-4
[[bodies]]
name = "gum"
material = "gum"
shape = { kind = "cylinder", radius = 0.05, height = 0.3 }
rotation = [0.0, 0.0, 90.0]
resolution = 4
surfels = 1500
[[constraints]]
kind = "moving"
body = "gum"
region = { min = [-0.2, -0.1, -0.1], max = [-0.11, 0.1, 0.1] }
velocity = [-0.4, 0.0, 0.0]
[[constraints]]
kind = "moving"
body = "gum"
region = { min = [0.11, -0.1, -0.1], max = [0.2, 0.1, 0.1] }
velocity = [0.4, 0.0, 0.0]
"""


def _section_radii(position: np.ndarray, mass: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(len(edges) − 1,) the mass-weighted RMS distance of the nodes from the axis of each
    slab between ``edges`` along x, times √2 (the radius of a uniform disc); NaN if empty."""
    out = np.full(len(edges) - 1, np.nan)
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        s = (position[:, 0] >= a) & (position[:, 0] < b)
        if s.sum() >= 3:
            centre = np.average(position[s, 1:], axis=0, weights=mass[s])
            spread = ((position[s, 1:] - centre) ** 2).sum(1)
            out[k] = np.sqrt(2.0 * np.average(spread, weights=mass[s]))
    return out


MATERIALS = {
    # scenes/bubble_gum.toml: it necks in its middle and tears in the neck
    "gum": {"yield_": 0.05, "creep": 100.0, "ductile": 2.0},
    # a more viscous gum: the whole middle is drawn down alike (a diffuse neck). Without
    # the front rule of mechanics.ductile.tears_at_tip its crack crept on and never parted it
    "viscous": {"yield_": 0.02, "creep": 30.0, "ductile": 1.2},
}


def _bar(material: str) -> Simulation:
    text = BAR
    for key, value in MATERIALS[material].items():
        text = text.replace("{" + key + "}", str(value))
    return Simulation(Scene.from_toml(text, base_dir="."))


@pytest.mark.slow
@pytest.mark.parametrize("material", list(MATERIALS))
def test_a_drawn_plastic_bar_necks_and_tears_in_two_away_from_its_grips(material):
    sim = _bar(material)
    nodes = sim.nodes
    mass, count = float(nodes.mass.sum()), nodes.count
    before = None  # the nodes of the last frame in one piece
    while sim.fragments().max() == 0:
        before = (sim.nodes.position.copy(), sim.nodes.mass.copy(),
                  sim.nodes.constraint.copy())
        sim.advance(1 / 30)
        assert sim.time < 1.0, "the bar did not tear"
    # where it tore: between the facing ends of the two pieces, in the frame it parted
    labels, x = sim.fragments(), sim.nodes.position[:, 0]
    left = labels[np.argmin(sim.nodes.rest_position[:, 0])]
    tear = 0.5 * (x[labels != left].min() + x[labels == left].max())
    for _ in range(4):  # the tear is through: the two pieces stay two, and part
        sim.advance(1 / 30)
    nodes = sim.nodes
    labels = sim.fragments()
    assert abs(float(nodes.mass.sum()) - mass) <= 1e-12 * mass
    assert nodes.count > count  # drawn out, it was resampled
    assert labels.max() == 1, f"{labels.max() + 1} fragments, expected exactly two"
    assert not sim.rigid_fragments()  # no chip
    # each piece holds one grip and a good part of the drawn-out material between them
    held = nodes.constraint >= 0
    free = ~held
    grips = [set(labels[held & (nodes.rest_position[:, 0] < 0)]),
             set(labels[held & (nodes.rest_position[:, 0] > 0)])]
    assert len(grips[0]) == len(grips[1]) == 1 and grips[0] != grips[1]
    share = np.bincount(labels[free], weights=nodes.mass[free]) / nodes.mass[free].sum()
    assert share.min() > 0.2, f"torn next to a grip: free mass shares {share}"
    # the pieces are apart: the gap between their facing ends is open
    x = nodes.position[:, 0]
    left = int(labels[held & (nodes.rest_position[:, 0] < 0)][0])
    assert x[labels != left].min() > x[labels == left].max()
    # it necked, and tore in the neck: in the last frame before the tear, the drawn-out
    # middle is thinner than the shoulders at the grips, and the section where it tore is
    # among the thin ones (below the median section, and 10% below the thickest). The neck
    # may be diffuse: a viscous flow draws the whole middle down alike (BENCHMARKS.md).
    position, m, constraint = before
    span = position[constraint < 0, 0]
    edges = np.linspace(span.min(), span.max(), 11)
    radii = _section_radii(position, m, edges)
    where = int(np.clip(np.searchsorted(edges, tear) - 1, 0, len(radii) - 1))
    here = radii[where]
    assert np.nanmin(radii[3:7]) < 0.9 * min(radii[0], radii[-1]), radii
    assert here <= np.nanmedian(radii) and here < 0.9 * np.nanmax(radii), (here, radii)


def test_the_exhausted_threshold_is_the_stress_at_which_a_uniaxial_pull_yields():
    """σ_y = E y / √(1 + 2ν²): a uniaxial stress state whose elastic (Green) strain has the
    Frobenius norm y = plastic_yield, E = ε (1, −ν, −ν), carries S₁₁ = σ_y (S₂₂ = S₃₃ = 0),
    evaluated by the force kernel at the nodes of a body deformed that way."""
    from phyxel.mechanics.ductile import exhausted_threshold

    sim = _bar("gum")
    nodes, model = sim.nodes, sim.model
    nu, y = 0.4, 0.05
    eps = y / np.sqrt(1 + 2 * nu ** 2)
    F = np.diag(np.sqrt(1 + 2 * eps * np.array([1.0, -nu, -nu])))
    nodes.displacement[:] = nodes.rest_position @ (F - np.eye(3)).T
    sim._update_forces()
    stress = sim.stress[nodes.constraint < 0]
    sigma = exhausted_threshold(model.material_params, nodes.material[:1])[0]
    np.testing.assert_allclose(sigma, 1.0e5 * y / np.sqrt(1 + 2 * nu ** 2), rtol=1e-12)
    np.testing.assert_allclose(stress[:, 0], sigma, rtol=1e-6)
    np.testing.assert_allclose(stress[:, 1:], 0.0, atol=1e-6 * sigma)
