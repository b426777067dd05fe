"""The stress at the crack fronts (paper §3.2): a front whose nodes all stay below their
threshold sleeps, and where its stress is read is kept while it sleeps; it wakes when the
stress rises, exactly as if it had been read afresh at every update."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.fracture import front_stress
from phyxel.fracture.front_stress import ReadingPlaces, read_fronts
from phyxel.scene import Scene


def _notched_bar() -> Scene:
    """A bar with a notch in one face, pulled slowly by its ends: the notch's front sleeps
    for the first 17 frames, then runs through the bar (two pieces at frame 20)."""
    pull = 0.05
    return Scene.from_dict({
        "name": "notched_bar",
        "simulation": {"frames": 30, "fps": 100, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "damping": 0.002, "fracture_threshold": 6000.0}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": [0.36, 0.12, 0.12]},
                    "resolution": 4, "surfels": 2000}],
        "notches": [{"body": "bar", "center": [0, 0.06, 0], "normal": [1, 0, 0],
                     "radius": 0.03}],
        "constraints": [
            {"kind": "moving", "body": "bar", "velocity": [-pull, 0, 0],
             "region": {"min": [-0.3, -0.2, -0.2], "max": [-0.13, 0.2, 0.2]}},
            {"kind": "moving", "body": "bar", "velocity": [pull, 0, 0],
             "region": {"min": [0.13, -0.2, -0.2], "max": [0.3, 0.2, 0.2]}},
        ],
    })


def _run_until_broken(frames_after: int = 1) -> tuple[Simulation, dict]:
    sim = Simulation(_notched_bar())
    w = sim._world
    seen = {"kept": 0, "asleep": 0, "most_crack_nodes": 0}
    broken_at = None
    for frame in range(sim.model.frames):
        for _ in range(sim.model.substeps):
            before = w.reading_places
            sim.step()
            updated = bool(w.fronts) and w.step_count % sim.model.fracture_interval == 0
            if updated and before is not None and w.reading_places is before:
                seen["kept"] += 1
            seen["asleep"] += int(all(not f.active.any() for f in w.fronts))
            seen["most_crack_nodes"] = max(seen["most_crack_nodes"],
                                           sum(f.count for f in w.fronts))
        if broken_at is None and sim.fragments().max() >= 1:
            broken_at = frame
        if broken_at is not None and frame >= broken_at + frames_after:
            break
    seen["broken_at"] = broken_at
    return sim, seen


def _digest(sim) -> str:
    w = sim._world
    h = hashlib.sha256()
    for a in (w.nodes.displacement, w.nodes.velocity, w.neighborhood.transparency_weight,
              w.embedding.weight, *[f.nodes for f in w.fronts]):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_a_sleeping_front_wakes_as_if_its_stress_had_been_read_afresh(monkeypatch):
    sim, seen = _run_until_broken()
    # the front slept (its reading places kept) for most of the pull, then ran through
    assert seen["kept"] > 200 and seen["asleep"] > 400
    assert seen["most_crack_nodes"] > 13 and seen["broken_at"] is not None
    kept = _digest(sim)
    monkeypatch.setattr(ReadingPlaces, "hold", lambda self, world: False)
    fresh_sim, fresh = _run_until_broken()
    assert fresh["kept"] == 0
    assert fresh["broken_at"] == seen["broken_at"]
    assert _digest(fresh_sim) == kept


def test_the_reading_places_are_found_again_when_a_front_moves():
    sim = Simulation(_notched_bar())
    w = sim._world
    first = read_fronts(w).places
    assert read_fronts(w).places is first  # nothing moved
    w.fronts[0].nodes = w.fronts[0].nodes + [0.0, -1e-3, 0.0]
    moved = read_fronts(w).places
    assert moved is not first
    assert np.allclose(moved.nodes, first.nodes + [0.0, -1e-3, 0.0])


@pytest.mark.parametrize("scale, awake", [(0.5, False), (3.0, True)])
def test_a_front_is_awake_where_its_smoothed_stress_reaches_its_threshold(scale, awake):
    """The notch's front under a uniform tension across its plane, at half and at three
    times its nodes' thresholds: asleep, and awake at every node."""
    sim = Simulation(_notched_bar())
    w = sim._world
    threshold = read_fronts(w).threshold
    w.buffers.stress[:] = 0.0
    w.buffers.stress[:, 0] = scale * threshold.max() if awake else scale * threshold.min()
    reading = read_fronts(w)
    assert reading.awake.tolist() == [awake]
    assert bool(reading.active.all()) is awake and bool(reading.active.any()) is awake
    assert np.allclose(reading.stress[:, 0], w.buffers.stress[0, 0])


def test_the_probes_lie_ahead_of_the_crack_nodes():
    sim = Simulation(_notched_bar())
    w = sim._world
    places = read_fronts(w).places
    points, away, closest = front_stress.probe_directions(w)
    ahead = np.einsum("ij,ij->i", places.probes - points, away)
    assert np.allclose(ahead, front_stress.AHEAD * w.nodes.spacing[closest])
