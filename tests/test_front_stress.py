"""The stress at the crack fronts (paper §3.2): a front whose nodes all stay below their
threshold sleeps, and where its stress is read is kept while it sleeps; it wakes when the
stress rises, exactly as if it had been read afresh at every update."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from scipy.spatial import cKDTree

from phyxel import Simulation
from phyxel.fracture import front_stress, stage
from phyxel.fracture.control import CrackSettings
from phyxel.fracture.front import tangents
from phyxel.fracture.front_stress import ReadingPlaces, read_fronts
from phyxel.fracture.propagation import smooth_along
from phyxel.fracture.stage import fracture_stage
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
    with monkeypatch.context() as patch:  # where the stress is read found at every update
        patch.setattr(ReadingPlaces, "hold", lambda self, world: False)
        fresh_sim, fresh = _run_until_broken()
    assert fresh["kept"] == 0
    assert fresh["broken_at"] == seen["broken_at"]
    assert _digest(fresh_sim) == kept

    def everyone_awake(world):  # every front propagated: a wrongly sleeping one shows
        reading = read_fronts(world)
        reading.awake[:] = True
        return reading

    monkeypatch.setattr(stage, "read_fronts", everyone_awake)
    awake_sim, awake = _run_until_broken()
    assert awake["broken_at"] == seen["broken_at"]
    assert _digest(awake_sim) == kept


def test_the_reading_places_are_found_again_when_a_front_or_the_nodes_change():
    sim = Simulation(_notched_bar())
    w = sim._world
    first = read_fronts(w).places
    assert read_fronts(w).places is first  # nothing moved
    w.fronts[0].nodes = w.fronts[0].nodes + [0.0, -1e-3, 0.0]
    moved = read_fronts(w).places
    assert moved is not first
    assert np.allclose(moved.nodes, first.nodes + [0.0, -1e-3, 0.0])
    w.fronts[0].direction = np.tile([0.0, 0.0, 2.0], (w.fronts[0].count, 1))
    turned = read_fronts(w).places
    assert turned is not moved  # the probes lie ahead along the new direction
    assert np.allclose(turned.probes - turned.nodes,
                       front_stress.AHEAD * turned.spacing[:, None] * [0.0, 0.0, 1.0])
    w.rest_tree = cKDTree(w.nodes.rest_position)  # new nodes come with a new tree
    assert read_fronts(w).places is not turned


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


def _notch_along_itself(history: float):
    """The notched bar's front with history γ and every last direction along the front,
    under a tension across the notch's plane of three times its thresholds."""
    sim = Simulation(_notched_bar())
    w = sim._world
    front = w.fronts[0]
    w.crack_settings[front.crack] = CrackSettings(history=history)
    # the tangent the step is measured against: smoothed as propagate_all documents
    gap = np.linalg.norm(np.diff(front.nodes, axis=0), axis=1).mean()
    smoothing = read_fronts(w).places.smoothing[0]
    passes = min(int(np.ceil(2.0 * (smoothing / gap) ** 2)), 4 * front.count)
    t = smooth_along(tangents(front.nodes, front.closed), front.closed, passes)
    front.direction = t / np.linalg.norm(t, axis=1, keepdims=True)
    w.buffers.stress[:] = 0.0
    w.buffers.stress[:, 0] = 3.0 * read_fronts(w).threshold.max()
    w.nodes.threshold[:] = np.inf  # no new crack starts: only the front may grow
    return sim, w, front


def test_a_front_that_cannot_move_along_its_fixed_directions_sleeps_until_they_turn():
    sim, w, front = _notch_along_itself(history=1.0)
    nodes = front.nodes.copy()
    reading = read_fronts(w)
    assert reading.active.all() and not reading.awake.any()  # above threshold, yet asleep
    for _ in range(2):
        fracture_stage(w, sim.time_step)
        assert w.fronts == [front] and np.array_equal(front.nodes, nodes)
        assert not front.active.any()
    # turned across the front, in the notch's plane, its directions move it
    centre = np.array([0.0, 0.06, 0.0])
    outward = front.nodes - centre
    outward[:, 0] = 0.0
    front.direction = outward / np.linalg.norm(outward, axis=1, keepdims=True)
    assert read_fronts(w).awake.all()
    fracture_stage(w, sim.time_step)
    grown = np.concatenate([f.nodes for f in w.fronts])
    assert np.linalg.norm(grown - centre, axis=1).max() > \
        np.linalg.norm(nodes - centre, axis=1).max() + 1e-4


def test_a_front_whose_directions_follow_the_stress_is_awake_along_itself():
    """With γ < 1 the stress turns a direction that lies along the front: the same front as
    above stays awake, and grows."""
    sim, w, front = _notch_along_itself(history=0.5)
    nodes = front.nodes.copy()
    assert read_fronts(w).awake.all()
    fracture_stage(w, sim.time_step)
    assert not (len(w.fronts) == 1 and np.array_equal(w.fronts[0].nodes, nodes))
