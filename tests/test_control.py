"""Fracture control (Pauly et al. 2005, §5 "Control"): propagation history, painted cracks,
threshold textures, pre-scoring."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel import Simulation
from phyxel.fracture import _texture_kernels as tk
from phyxel.fracture.front import principal_stress
from phyxel.fracture.prescoring import scored_stress
from phyxel.fracture.propagation import blend_directions
from phyxel.fracture.textures import make_texture
from phyxel.scene import NoiseTexture, Scene, SceneError, VeinTexture, VoxelTexture

# --- kernels and formulas ------------------------------------------------------------------


def test_history_blend_is_the_papers_weighted_average_of_directions():
    rng = np.random.default_rng(1)
    unit = rng.normal(size=(5, 3))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    previous = 3.0 * rng.normal(size=(5, 3))
    previous[0] = 0.0  # no history yet: the stress decides
    prev_unit = previous / np.maximum(np.linalg.norm(previous, axis=1, keepdims=True), 1e-300)
    np.testing.assert_allclose(blend_directions(unit, previous, 0.0), unit, atol=1e-15)
    expected = np.vstack([unit[:1], prev_unit[1:]])
    np.testing.assert_allclose(blend_directions(unit, previous, 1.0), expected, atol=1e-15)
    half = 0.5 * prev_unit[1:] + 0.5 * unit[1:]
    half /= np.linalg.norm(half, axis=1, keepdims=True)
    np.testing.assert_allclose(blend_directions(unit, previous, 0.5)[1:], half, atol=1e-15)


def test_noise_is_bounded_deterministic_per_seed_and_varies():
    points = np.random.default_rng(0).uniform(-1, 1, (2000, 3))
    field = NoiseTexture(scale=0.2, octaves=4, amplitude=0.4, seed=7)
    a = make_texture(field).factor(points)
    b = make_texture(field).factor(points)
    c = make_texture(field.model_copy(update={"seed": 8})).factor(points)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.05
    assert a.min() >= 1 - 0.4 and a.max() <= 1 + 0.4
    assert a.std() > 0.02  # it is not constant
    # gradient noise vanishes at the lattice points (one octave, integer coordinates)
    out = np.empty(4)
    tk.fbm_field(tk.permutation(3), np.array([[0.0, 0, 0], [1, 2, 3], [-4, 5, 7], [9, 9, 9]]),
                 1.0, 1, out)
    np.testing.assert_allclose(out, 0.0, atol=1e-15)


def test_veins_are_weak_at_their_centre_and_full_strength_between():
    spec = VeinTexture(direction=(1.0, 0.0, 0.0), spacing=0.1, width=0.01, depth=0.6,
                       offset=0.03)
    field = make_texture(spec)
    x = np.array([0.03, 0.13, -0.07, 0.08, 0.03 + 0.01])
    f = field.factor(np.column_stack([x, np.zeros(5), np.zeros(5)]))
    np.testing.assert_allclose(f[:3], 0.4, atol=1e-12)
    np.testing.assert_allclose(f[3], 1 - 0.6 * np.exp(-25.0), atol=1e-12)
    np.testing.assert_allclose(f[4], 1 - 0.6 * np.exp(-1.0), atol=1e-12)


def test_voxel_grid_is_trilinear_and_clamped(tmp_path):
    n = (4, 3, 5)
    lo, hi = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 1.0, 4.0])
    axes = [np.linspace(lo[a], hi[a], n[a]) for a in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    np.save(tmp_path / "grid.npy", 3.0 + X + 0.5 * Y - 0.25 * Z)  # affine: reproduced exactly
    spec = VoxelTexture(path="grid.npy", min=tuple(lo), max=tuple(hi))
    field = make_texture(spec, tmp_path)
    p = np.random.default_rng(2).uniform(lo, hi, (100, 3))
    np.testing.assert_allclose(field.factor(p), 3.0 + p[:, 0] + 0.5 * p[:, 1] - 0.25 * p[:, 2],
                               atol=1e-12)
    outside = np.array([[5.0, 0.5, 3.0]])  # clamped to x = 1
    np.testing.assert_allclose(field.factor(outside), 3.0 + 1 + 0.25 - 0.75, atol=1e-12)


def test_prescoring_amplifies_tension_across_the_level_set_and_turns_the_crack_plane():
    sigma = 1000.0
    n = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    stress = np.array([[sigma, 0, 0, 0, 0, 0], [sigma, 0, 0, 0, 0, 0], [-sigma, 0, 0, 0, 0, 0]])
    gain = np.array([0.0, 3.0, 3.0])
    out = scored_stress(stress, gain, np.repeat(n[None], 3, axis=0))
    np.testing.assert_array_equal(out[0], stress[0])   # outside the band
    np.testing.assert_array_equal(out[2], stress[2])   # compression is left alone
    # S' = S + g (nᵀSn) n nᵀ with nᵀSn = σ/2: the traction across the level set is (1+g) σ/2
    tensor = np.array([[out[1, 0], out[1, 5], out[1, 4]], [out[1, 5], out[1, 1], out[1, 3]],
                       [out[1, 4], out[1, 3], out[1, 2]]])
    np.testing.assert_allclose(n @ tensor @ n, (1 + 3.0) * sigma / 2)
    lam, v = principal_stress(out[1:2])
    assert lam[0] > sigma
    assert abs(v[0] @ n) > abs(v[0] @ [1.0, 0, 0])  # the crack plane turns towards the level set


def test_bad_control_keys_are_named(tmp_path):
    base = {"name": "x", "materials": {"m": {"density": 1.0, "young": 1.0, "poisson": 0.3}},
            "bodies": [{"name": "b", "material": "m", "shape": {"kind": "box", "size": [1, 1, 1]}}]}

    def error(**body):
        data = {**base, "bodies": [{**base["bodies"][0], **body}]}
        with pytest.raises(SceneError) as caught:
            Scene.from_dict(data, base_dir=tmp_path)
        return str(caught.value)

    assert "painted_cracks[0]: give exactly one of points, plane, path; got none" in \
        error(painted_cracks=[{"threshold": 1.0}])
    assert "painted_cracks[0].points: a painted polyline needs at least 2 points" in \
        error(painted_cracks=[{"points": [[0, 0, 0]], "threshold": 1.0}])
    assert "threshold_texture.path: voxel file not found" in \
        error(threshold_texture={"kind": "voxels", "path": "no.npy", "min": [0, 0, 0],
                                 "max": [1, 1, 1]})
    assert "threshold_texture: unknown kind \"nois\"" in \
        error(threshold_texture={"kind": "nois", "scale": 1.0})
    assert "threshold_texture.amplitude: must be in [0, 1)" in \
        error(threshold_texture={"kind": "noise", "scale": 1.0, "amplitude": 1.0})
    assert "prescoring[0]: unknown key 'widht'" in \
        error(prescoring=[{"kind": "plane", "point": [0, 0, 0], "normal": [1, 0, 0],
                           "widht": 0.1}])


# --- whole simulations -----------------------------------------------------------------------

pytestmark_slow = pytest.mark.slow
PAINTED_NORMAL = np.array([1.0, 0.0, -1.0]) / np.sqrt(2)


def _bent_bar(history: float) -> Scene:
    """A bar bent by rotating its ends (top in tension) with a painted crack across its top
    at 45° to the bending stress: σ_xx opens cracks in planes x = const."""
    return Scene.from_dict({
        "name": "bent_bar",
        "simulation": {"frames": 10, "fps": 100, "gravity": [0, 0, 0], "crack_samples": 0},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "damping": 0.002, "crack_speed": 40.0}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": [0.36, 0.12, 0.12]},
                    "resolution": 5, "surfels": 4000,
                    "painted_cracks": [{"path": {"start": [-0.06, 0.06, -0.06],
                                                 "end": [0.06, 0.06, 0.06]},
                                        "threshold": 1000.0, "history": history}]}],
        "constraints": [
            {"kind": "moving", "body": "bar", "angular_velocity": [0, 0, 4.0],
             "center": [-0.155, 0, 0], "region": {"min": [-0.3, -0.2, -0.2],
                                                  "max": [-0.13, 0.2, 0.2]}},
            {"kind": "moving", "body": "bar", "angular_velocity": [0, 0, -4.0],
             "center": [0.155, 0, 0], "region": {"min": [0.13, -0.2, -0.2],
                                                 "max": [0.3, 0.2, 0.2]}},
        ],
    })


def _grow(sim, depth: float, max_steps: int = 2000) -> np.ndarray:
    """Step until the crack surfaces reach down to y = ``depth``; their vertices (m, 3)."""
    w = sim._world
    for _ in range(max_steps):
        sim.step()
        tris = [s.triangles.reshape(-1, 3) for s in w.crack_surfaces if len(s.triangles)]
        if tris and np.concatenate(tris)[:, 1].min() < depth:
            return np.concatenate(tris)
    raise AssertionError("the crack did not grow")


@pytest.mark.slow
def test_geometric_painted_crack_stays_on_its_plane_and_stress_driven_one_leaves_it():
    distance, along_stress = {}, {}
    for history in (1.0, 0.0):
        sim = Simulation(_bent_bar(history))
        vertices = _grow(sim, depth=0.0)  # half-way through the bar
        spacing = float(sim.nodes.spacing.mean())
        w = sim._world
        assert all(s.history == history for s in w.crack_settings.values())
        distance[history] = np.abs(vertices @ PAINTED_NORMAL).max() / spacing
        tri = vertices.reshape(-1, 3, 3)
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # |.| = 2 × area
        along_stress[history] = np.abs(normal[:, 0]).sum() / np.abs(normal @ PAINTED_NORMAL).sum()
    assert distance[1.0] < 1.0
    assert distance[0.0] > 2.0
    # area-weighted, the γ = 1 surface faces the painted normal (|n·x| = cos 45° of it),
    # while the γ = 0 surface has turned to face the stress direction x
    np.testing.assert_allclose(along_stress[1.0], np.sqrt(0.5), rtol=0.1), along_stress
    assert along_stress[0.0] > 1.0, along_stress


def _pulled_bar(texture, crack_samples: int = 16) -> Scene:
    return Scene.from_dict({
        "name": "pulled_bar",
        "simulation": {"frames": 10, "fps": 100, "gravity": [0, 0, 0],
                       "crack_samples": crack_samples, "seed": 3},
        "materials": {"glass": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3,
                                "damping": 0.002, "fracture_threshold": 6000.0,
                                "crack_speed": 10.0}},
        "bodies": [{"name": "bar", "material": "glass",
                    "shape": {"kind": "box", "size": [0.36, 0.12, 0.12]},
                    "resolution": 5, "surfels": 4000, "threshold_texture": texture}],
        "constraints": [
            {"kind": "moving", "body": "bar", "velocity": [-0.3, 0, 0],
             "region": {"min": [-0.3, -0.2, -0.2], "max": [-0.13, 0.2, 0.2]}},
            {"kind": "moving", "body": "bar", "velocity": [0.3, 0, 0],
             "region": {"min": [0.13, -0.2, -0.2], "max": [0.3, 0.2, 0.2]}},
        ],
    })


WEAK_PLANE = {"kind": "veins", "direction": [1.0, 0.0, 0.0], "spacing": 1.0, "width": 0.01,
              "depth": 0.4, "offset": 0.06}


@pytest.mark.slow
def test_a_weak_plane_in_the_texture_attracts_the_crack_and_the_seed_fixes_the_cracks():
    runs = []
    for _ in range(2):
        sim = Simulation(_pulled_bar(WEAK_PLANE))
        spacing = float(sim.nodes.spacing.mean())
        # the thresholds are the texture's: 0.6 × 6000 Pa on the plane, 6000 Pa far from it
        X = sim.nodes.rest_position
        free = np.isfinite(sim.nodes.threshold)
        expected = 6000.0 * (1 - 0.4 * np.exp(-((X[free, 0] - 0.06) / 0.01) ** 2))
        np.testing.assert_allclose(sim.nodes.threshold[free], expected, rtol=1e-12)
        assert expected.min() < 0.7 * 6000.0
        vertices = _grow(sim, depth=0.02)
        runs.append((sim.nodes.threshold.copy(), vertices, [f.nodes.copy() for f in
                                                            sim.crack_fronts]))
        # every crack started on the weak plane (the bar is pulled uniformly in between)
        assert np.abs(vertices[:, 0] - 0.06).max() < spacing
    (t0, v0, f0), (t1, v1, f1) = runs
    np.testing.assert_array_equal(t0, t1)
    np.testing.assert_array_equal(v0, v1)
    assert len(f0) == len(f1) and all(np.array_equal(a, b) for a, b in zip(f0, f1, strict=True))


def _small_body(**body) -> Scene:
    return Scene.from_dict({
        "name": "small", "simulation": {"frames": 1, "gravity": [0, 0, 0]},
        "materials": {"m": {"density": 1000.0, "young": 1.0e5, "poisson": 0.3}},
        "bodies": [{"name": "b", "material": "m", "shape": {"kind": "box",
                                                             "size": [0.2, 0.1, 0.1]},
                    "position": [0.3, 0.0, 0.0], "rotation": [0.0, 90.0, 0.0],
                    "resolution": 4, "surfels": 3000, **body}]})


def test_prescoring_gains_follow_the_level_set_in_body_coordinates():
    from phyxel.mls.weights import weight
    sim = Simulation(_small_body(prescoring=[{"kind": "plane", "point": [0.03, 0, 0],
                                              "normal": [1, 0, 0], "width": 0.02,
                                              "strength": 4.0}]))
    geometry = sim.model.bodies[0]
    local = (sim.nodes.rest_position - geometry.offset) @ geometry.rotation
    expected = 4.0 * weight(np.abs(local[:, 0] - 0.03) / 0.02)
    np.testing.assert_allclose(sim.nodes.score_gain, expected, atol=1e-12)
    inside = expected > 0
    assert inside.any() and not inside.all()
    # body x is rest −z after the 90° turn about y
    np.testing.assert_allclose(sim.nodes.score_normal[inside], [[0, 0, -1]] * inside.sum(),
                               atol=1e-12)


def test_a_painted_plane_is_sampled_on_the_surface_and_the_plane():
    sim = Simulation(_small_body(painted_cracks=[{"plane": {"point": [0.02, 0, 0],
                                                            "normal": [1, 0, 0]},
                                                  "threshold": 1.0}]))
    painted = sim.model.control.painted
    geometry = sim.model.bodies[0]
    local = (painted.point - geometry.offset) @ geometry.rotation
    np.testing.assert_allclose(local[:, 0], 0.02, atol=1e-9)
    np.testing.assert_allclose(geometry.signed_distance(painted.point), 0.0, atol=1e-9)
    # the loop goes round the section 0.1 × 0.1, at half a node spacing
    spacing = float(sim.nodes.spacing.mean())
    assert painted.count > 0.5 * 0.4 / (0.5 * spacing)
    # the crack plane is the painted plane (perpendicular to every face it crosses)
    np.testing.assert_allclose(np.abs(painted.normal @ geometry.rotation[:, 0]), 1.0,
                               atol=1e-6)


@pytest.mark.slow
def test_a_prescored_plane_makes_the_pulled_bar_break_on_it():
    """Molino et al.'s pre-scoring in a whole simulation: a uniformly pulled bar breaks
    where its own stress field decides (measured 5.5 node spacings from x = 0.06) without
    it, and on the pre-scored plane x = 0.06 with it."""
    def bar(prescoring):
        scene = _pulled_bar(None)
        body = scene.bodies[0].model_dump(exclude_unset=True)
        body.pop("threshold_texture", None)
        data = scene.model_dump(exclude_unset=True)
        data["bodies"] = [{**body, **({"prescoring": prescoring} if prescoring else {})}]
        return Simulation(Scene.from_dict(data))

    plane = [{"kind": "plane", "point": [0.06, 0, 0], "normal": [1, 0, 0], "width": 0.02,
              "strength": 1.0}]
    for prescoring, on_plane in ((None, False), (plane, True)):
        sim = bar(prescoring)
        spacing = float(sim.nodes.spacing.mean())
        vertices = _grow(sim, depth=0.02)
        off = np.abs(vertices[:, 0] - 0.06).max()
        assert (off < spacing) == on_plane, (prescoring is not None, off / spacing)
