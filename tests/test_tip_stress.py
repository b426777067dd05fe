"""The stress a crack front reads at its tip's scale (``phyxel.fracture.tip_stress``, Pauly
et al. 2005, §3.2), on prescribed node stresses with closed-form means: a weighted mean of a
field that is constant over the averaging window is that constant."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.fracture import stage, tip_stress
from phyxel.fracture.front import principal_stress
from phyxel.fracture.stress import sample_stress
from phyxel.scene import Scene

pytestmark = pytest.mark.slow

THRESHOLD = 6000.0
RADIUS = 0.03


def _area(triangles: np.ndarray) -> float:
    if len(triangles) == 0:
        return 0.0
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    return 0.5 * float(np.linalg.norm(n, axis=1).sum())


def _notched():
    """A block with a penny notch of RADIUS in the plane x = 0 (its rim the only front)."""
    sim = Simulation(Scene.from_dict({
        "name": "block",
        "simulation": {"frames": 1, "fps": 100, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "fracture_threshold": THRESHOLD}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": [0.36, 0.12, 0.12]},
                    "resolution": 5, "surfels": 3000}],
        "notches": [{"body": "bar", "center": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0],
                     "radius": RADIUS}],
    }))
    w = sim._world
    assert len(w.fronts) == 1 and w.fronts[0].closed
    return sim, w


def _rim(w):
    """The rim's nodes, their outward unit directions and nearest nodes."""
    front = w.fronts[0]
    away = front.nodes - front.nodes.mean(axis=0)
    away /= np.linalg.norm(away, axis=1, keepdims=True)
    _, closest = w.rest_tree.query(front.nodes)
    return front.nodes, away, closest


def _uniaxial(value: float, count: int) -> np.ndarray:
    out = np.zeros((count, 6))
    out[:, 0] = value  # σ_xx: across the notch plane
    return out


def _grows(sim, w) -> tuple[bool, float]:
    before = _area(w.crack_surfaces[0].triangles)
    stage.fracture_stage(w, sim.model.time_step)
    return bool(w.fronts and all(f.active.all() for f in w.fronts)), \
        _area(w.crack_surfaces[0].triangles) - before


def test_a_front_whose_tip_nodes_are_over_the_threshold_grows_though_the_wide_mean_is_not():
    """Node stresses 1.5× the threshold within one spacing of the tip probes and relaxed (0)
    elsewhere: the tip-scale reading is exactly 1.5× (a mean of a constant), the support-wide
    reading half a spacing ahead is diluted below the threshold (so the wide rule alone
    arrests), and the front grows everywhere."""
    sim, w = _notched()
    nodes = w.nodes
    points, away, closest = _rim(w)
    probes = points + tip_stress.TIP_AHEAD * nodes.spacing[closest, None] * away
    gap = np.linalg.norm(nodes.rest_position[:, None] - probes[None], axis=2).min(axis=1)
    loaded = gap < tip_stress.TIP_RADIUS * nodes.spacing
    stress = _uniaxial(1.5 * THRESHOLD, nodes.count) * loaded[:, None]
    w.buffers.stress[:] = stress
    tip, anchor = tip_stress.tip_reading(w, points, away, closest, stress)
    assert (anchor >= 0).all()
    np.testing.assert_allclose(principal_stress(tip)[0], 1.5 * THRESHOLD, rtol=1e-12)
    wide_probes = points + stage.AHEAD * nodes.spacing[closest, None] * away
    wide, _ = sample_stress(w.rest_tree, w.neighborhood, nodes.rest_position,
                            nodes.support_radius, stress, wide_probes)
    assert np.median(principal_stress(wide)[0]) < THRESHOLD
    grows, area = _grows(sim, w)
    assert grows and area > 0


@pytest.mark.parametrize("factor, grows", [(0.9, False), (1.2, True)])
def test_in_a_uniform_field_both_readings_are_the_field_and_the_threshold_decides(factor, grows):
    """σ_xx = factor × threshold everywhere: both means are the field itself, so the front
    arrests below the threshold and grows above it (no growth is made up by the tip
    reading)."""
    sim, w = _notched()
    stress = _uniaxial(factor * THRESHOLD, w.nodes.count)
    w.buffers.stress[:] = stress
    points, away, closest = _rim(w)
    tip, anchor = tip_stress.tip_reading(w, points, away, closest, stress)
    np.testing.assert_allclose(principal_stress(tip[anchor >= 0])[0], factor * THRESHOLD,
                               rtol=1e-12)
    active, area = _grows(sim, w)
    assert active == grows
    assert (area > 0) == grows
