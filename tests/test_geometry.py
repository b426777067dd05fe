"""Shapes: exact inside tests and signed distance, volumes, sheets, mesh loading and repair."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from phyxel.geometry import (
    BoxShape,
    CylinderShape,
    GeometryError,
    MeshShape,
    SheetInfo,
    SphereShape,
    load_mesh,
    make_shape,
)
from tests.meshes import mesh_path

# enclosed volumes in mesh units, as printed in the README of the mesh folder
README_VOLUME = {"sphere.obj": 4.1527, "torus.obj": 1.2188, "holey_sculpture.obj": 1.71397}


def box_mesh(size=(1.0, 1.0, 1.0)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=size)


# ---------------------------------------------------------------------------------------------
# primitives


def test_box_signed_distance_matches_hand_values():
    box = BoxShape([2.0, 4.0, 6.0])
    points = np.array(
        [[0, 0, 0], [0.5, 0, 0], [2, 0, 0], [2, 3, 0], [2, 3, 4], [0, 0, -3.5], [0.9, 1.9, 2.9]],
        dtype=float,
    )
    expected = [-1.0, -0.5, 1.0, np.sqrt(2.0), np.sqrt(3.0), 0.5, -0.1]
    np.testing.assert_allclose(box.signed_distance(points), expected, atol=1e-12)
    np.testing.assert_array_equal(box.contains(points), [True, True, False, False, False, False,
                                                         True])
    assert box.volume == pytest.approx(48.0)
    assert box.area == pytest.approx(2 * (8 + 24 + 12))
    np.testing.assert_array_equal(box.bounds, [[-1, -2, -3], [1, 2, 3]])


def test_sphere_signed_distance_is_radius_offset():
    sphere = SphereShape(0.7)
    rng = np.random.default_rng(1)
    points = rng.normal(size=(1000, 3))
    np.testing.assert_allclose(sphere.signed_distance(points),
                               np.linalg.norm(points, axis=1) - 0.7, atol=1e-15)
    np.testing.assert_array_equal(sphere.contains(points), np.linalg.norm(points, axis=1) < 0.7)
    assert sphere.volume == pytest.approx(4.0 / 3.0 * np.pi * 0.343)


def test_cylinder_signed_distance_matches_hand_values():
    cylinder = CylinderShape(radius=1.0, height=4.0)  # axis along y, caps at y = ±2
    points = np.array(
        [[0, 0, 0], [0.5, 0, 0], [2, 0, 0], [2, 3, 0], [0, 2.5, 0], [0, -1.8, 0.0], [0, 0, 1.0]],
        dtype=float,
    )
    expected = [-1.0, -0.5, 1.0, np.sqrt(2.0), 0.5, -0.2, 0.0]
    np.testing.assert_allclose(cylinder.signed_distance(points), expected, atol=1e-12)
    assert cylinder.volume == pytest.approx(np.pi * 4.0)
    assert cylinder.area == pytest.approx(2 * np.pi * 4.0 + 2 * np.pi)


@settings(max_examples=30, deadline=None)
@given(
    size=st.tuples(*[st.floats(0.1, 3.0)] * 3),
    seed=st.integers(0, 2**31 - 1),
)
def test_box_mesh_signed_distance_equals_box_primitive(size, seed):
    """The mesh kernel is exact: on a box mesh it must agree with the analytic box."""
    primitive = BoxShape(size)
    mesh = MeshShape(box_mesh(size).vertices, box_mesh(size).faces)
    points = np.random.default_rng(seed).uniform(-2.0, 2.0, size=(300, 3)) * np.max(size)
    np.testing.assert_allclose(mesh.signed_distance(points), primitive.signed_distance(points),
                               atol=1e-12 * np.max(size))
    assert mesh.volume == pytest.approx(primitive.volume, rel=1e-12)


@pytest.mark.parametrize(
    "shape", [BoxShape([1.0, 0.5, 0.3]), SphereShape(0.4), CylinderShape(0.3, 1.2)]
)
def test_primitive_surface_samples_lie_on_the_surface_with_outward_normals(shape):
    rng = np.random.default_rng(3)
    points, normals, sheet = shape.surface_samples(0.02, rng)
    assert len(points) == pytest.approx(shape.area / 0.02**2, rel=0.01)
    assert points.dtype == np.float64 and sheet.dtype == np.int32
    np.testing.assert_allclose(shape.signed_distance(points), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    # outward: stepping along the normal leaves the solid
    assert np.all(shape.signed_distance(points + 1e-3 * normals) > 0.0)
    assert np.all(shape.signed_distance(points - 1e-3 * normals) < 0.0)
    assert set(np.unique(sheet)) == {s.index for s in shape.sheets()}


def test_box_has_six_sheets_creasing_with_their_four_neighbours():
    sheets = BoxShape([1, 2, 3]).sheets()
    assert [s.index for s in sheets] == list(range(6))
    for s in sheets:
        opposite = s.index ^ 1
        assert set(s.creases) == set(range(6)) - {s.index, opposite}
    _, normals, sheet = BoxShape([1, 2, 3]).surface_samples(0.1, np.random.default_rng(0))
    axis, sign = np.divmod(sheet, 2)
    np.testing.assert_array_equal(normals[np.arange(len(sheet)), axis], 1.0 - 2.0 * sign)


def test_sphere_and_cylinder_sheets():
    assert SphereShape(1.0).sheets() == [SheetInfo(0, ())]
    assert CylinderShape(1.0, 2.0).sheets() == [
        SheetInfo(0, (1, 2)), SheetInfo(1, (0,)), SheetInfo(2, (0,))
    ]


def test_bad_primitive_dimensions_raise():
    with pytest.raises(GeometryError):
        BoxShape([1.0, -1.0, 1.0])
    with pytest.raises(GeometryError):
        SphereShape(0.0)
    with pytest.raises(GeometryError):
        CylinderShape(1.0, float("nan"))


def test_make_shape_from_duck_typed_specs(tmp_path):
    assert isinstance(make_shape(SimpleNamespace(kind="box", size=[1, 2, 3])), BoxShape)
    assert make_shape(SimpleNamespace(kind="sphere", radius=0.5)).volume == pytest.approx(
        np.pi / 6.0)
    cylinder = make_shape(SimpleNamespace(kind="cylinder", radius=0.5, height=2.0))
    assert cylinder.volume == pytest.approx(np.pi * 0.5)
    path = tmp_path / "cube.stl"
    box_mesh((1.0, 2.0, 3.0)).export(path)
    mesh = make_shape(SimpleNamespace(kind="mesh", path=str(path), scale=2.0))
    assert isinstance(mesh, MeshShape)
    assert mesh.volume == pytest.approx(48.0, rel=1e-12)
    with pytest.raises(GeometryError, match="unknown shape kind 'torus'"):
        make_shape(SimpleNamespace(kind="torus"))


# ---------------------------------------------------------------------------------------------
# meshes: loading, volume, repair


@pytest.mark.parametrize("name", sorted(README_VOLUME))
def test_mesh_volume_matches_readme_and_scales_exactly(name):
    path = mesh_path(name)
    unit = MeshShape.from_file(path)
    # the README prints 5-6 significant digits
    assert unit.volume == pytest.approx(README_VOLUME[name], abs=0.6 * 10.0 ** -(
        len(str(README_VOLUME[name]).split(".")[1])))
    reference = trimesh.load(path, force="mesh").volume
    assert unit.volume == pytest.approx(reference, rel=1e-9)
    scaled = MeshShape.from_file(path, scale=0.37)
    assert scaled.volume == pytest.approx(0.37**3 * unit.volume, rel=1e-6)
    assert scaled.volume == pytest.approx(0.37**3 * README_VOLUME[name], rel=5e-5)
    # body frame: bounding-box centre at the origin
    np.testing.assert_allclose(scaled.bounds[0], -scaled.bounds[1], atol=1e-12)


def test_mesh_signed_distance_agrees_with_trimesh():
    shape = MeshShape.from_file(mesh_path("torus.obj"))
    rng = np.random.default_rng(5)
    points = rng.uniform(shape.bounds[0] - 0.2, shape.bounds[1] + 0.2, size=(2000, 3))
    distance = shape.signed_distance(points)
    _, reference, _ = trimesh.proximity.closest_point(shape.mesh, points[:400])
    np.testing.assert_allclose(np.abs(distance[:400]), reference, atol=1e-10)
    np.testing.assert_array_equal(distance < 0.0, shape.mesh.contains(points))
    np.testing.assert_array_equal(shape.contains(points), distance < 0.0)


@pytest.mark.parametrize("suffix", ["obj", "ply", "stl", "off"])
def test_mesh_formats_load_recentred_and_scaled(tmp_path, suffix):
    mesh = box_mesh((1.0, 2.0, 3.0))
    mesh.apply_translation([5.0, -1.0, 2.0])
    path = tmp_path / f"box.{suffix}"
    mesh.export(path)
    shape = MeshShape.from_file(path, scale=0.5)
    np.testing.assert_allclose(shape.bounds, [[-0.25, -0.5, -0.75], [0.25, 0.5, 0.75]],
                               atol=1e-12)
    assert shape.volume == pytest.approx(0.75, rel=1e-12)
    assert len(shape.sheets()) == 6


def test_obj_with_missing_material_library_loads_quietly(tmp_path, capsys):
    mesh = box_mesh()
    lines = ["mtllib not_here.mtl", "usemtl stone"]
    lines += [f"v {x} {y} {z}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path = tmp_path / "box.obj"
    path.write_text("\n".join(lines) + "\n")
    shape = MeshShape.from_file(path)
    assert shape.volume == pytest.approx(1.0)
    assert capsys.readouterr().out == ""


def test_mesh_with_a_small_hole_is_repaired(tmp_path):
    mesh = box_mesh()
    path = tmp_path / "box_missing_triangle.stl"
    trimesh.Trimesh(mesh.vertices, mesh.faces[1:]).export(path)
    shape = MeshShape.from_file(path)  # repaired: the triangle hole is closed
    assert shape.volume == pytest.approx(1.0, rel=1e-12)
    path = tmp_path / "box_missing_face.obj"
    top = np.flatnonzero(mesh.face_normals[:, 2] > 0.5)  # the two triangles of one face
    assert len(top) == 2
    trimesh.Trimesh(mesh.vertices, np.delete(mesh.faces, top, axis=0)).export(path)
    shape = MeshShape.from_file(path)  # repaired: a quad hole gets a fan
    assert shape.volume == pytest.approx(1.0, rel=1e-12)


def test_open_mesh_raises_naming_the_file(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    open_cap = sphere.triangles_center[:, 2] < 0.6  # a hole of dozens of edges
    path = tmp_path / "open_sphere.ply"
    trimesh.Trimesh(sphere.vertices, sphere.faces[open_cap]).export(path)
    with pytest.raises(GeometryError) as error:
        MeshShape.from_file(path)
    message = str(error.value)
    assert str(path) in message
    assert "not closed" in message and "open edges" in message
    assert "watertight" in message  # says what to do


def test_missing_file_raises():
    with pytest.raises(GeometryError, match="does not exist"):
        load_mesh("/nonexistent/mesh.obj")


def test_inverted_and_inconsistent_winding_is_fixed(tmp_path):
    mesh = box_mesh((1.0, 2.0, 3.0))
    inverted = MeshShape(mesh.vertices, mesh.faces[:, ::-1])
    assert inverted.volume == pytest.approx(6.0, rel=1e-12)
    mixed = mesh.faces.copy()
    mixed[::3] = mixed[::3, ::-1]
    shape = MeshShape(mesh.vertices, mixed)
    assert shape.volume == pytest.approx(6.0, rel=1e-12)
    assert shape.mesh.is_winding_consistent
    inside = np.array([[0.0, 0.0, 0.0], [0.4, 0.9, 1.4]])
    assert np.all(shape.contains(inside))


# ---------------------------------------------------------------------------------------------
# meshes: sheets


def test_box_mesh_sheets_are_its_faces_with_creases():
    shape = MeshShape(box_mesh().vertices, box_mesh().faces)
    sheets = shape.sheets()
    assert len(sheets) == 6
    normal_of_sheet = [shape.face_normal[shape.face_sheet == s.index][0] for s in sheets]
    for s in sheets:
        # creases with the 4 faces at right angles, not with the opposite face
        expected = {t.index for t in sheets
                    if abs(np.dot(normal_of_sheet[s.index], normal_of_sheet[t.index])) < 0.5}
        assert set(s.creases) == expected and len(expected) == 4


@pytest.mark.parametrize("name", ["sphere.obj", "bunny.obj", "torus.obj"])
def test_smooth_meshes_are_one_sheet(name):
    shape = MeshShape.from_file(mesh_path(name))
    assert len(shape.sheets()) == 1
    assert shape.sheets()[0].creases == ()


def test_cylinder_bar_has_side_and_two_caps():
    shape = MeshShape.from_file(mesh_path("cylinder_bar.stl"))
    sheets = shape.sheets()
    assert len(sheets) == 3
    side = sheets[0]  # the largest sheet comes first
    assert set(side.creases) == {1, 2}
    assert sheets[1].creases == (0,) and sheets[2].creases == (0,)


def test_mesh_surface_samples_lie_on_the_mesh():
    shape = MeshShape.from_file(mesh_path("bunny.obj"), scale=0.5)
    points, normals, sheet = shape.surface_samples(0.01, np.random.default_rng(2))
    assert len(points) == pytest.approx(shape.area / 0.01**2, rel=0.01)
    np.testing.assert_allclose(shape.signed_distance(points), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    facet = shape.geometric_normal(points, normals)
    assert np.mean(np.einsum("ij,ij->i", normals, facet) > 0.5) > 0.999
    np.testing.assert_array_equal(sheet, 0)


def test_pierced_cube_is_the_cube_minus_its_cavity_and_tunnels():
    """The CSG mesh agrees with the set it stands for (cube ∖ (sphere ∪ three cylinders)) at
    random points away from the surfaces, and is one closed surface of genus > 0."""
    from phyxel.geometry.procedural import pierced_cube

    size, cavity, tunnel = 0.3, 0.42, 0.25
    shape = pierced_cube(size, cavity, tunnel)
    points = np.random.default_rng(3).uniform(-0.5 * size, 0.5 * size, (20000, 3))
    r_cavity, r_tunnel = cavity * size, tunnel * size
    radial = [np.hypot(points[:, (k + 1) % 3], points[:, (k + 2) % 3]) for k in range(3)]
    distance_to_holes = np.minimum.reduce(
        [np.linalg.norm(points, axis=1) - r_cavity, *(r - r_tunnel for r in radial)])
    exact = distance_to_holes > 0.0
    clear = np.abs(distance_to_holes) > 0.01 * size  # facets lie within ~0.2% of the edge
    inside = shape.signed_distance(points) < 0.0
    np.testing.assert_array_equal(inside[clear], exact[clear])
    assert shape.mesh.is_watertight and shape.mesh.euler_number < 2
    assert len(shape.sheets()) > 1  # the tunnels meet the faces at creases


def test_pierced_cube_rejects_tunnels_wider_than_its_cavity():
    from phyxel.geometry.procedural import pierced_cube

    with pytest.raises(GeometryError, match="tunnel < cavity"):
        pierced_cube(0.3, 0.2, 0.3)


def test_mesh_boundary_queries_are_exact_and_agree_with_central_differences():
    """On a mesh body the fracture stage's boundary normal and projection come from one exact
    closest-point query: the normal equals the central-difference gradient of φ away from
    edges, and projected points lie on the surface."""
    from scipy.spatial.transform import Rotation

    from phyxel.fracture.queries import boundary_gradient, project_to_boundary
    from phyxel.geometry.mesh import MeshShape
    from phyxel.model import BodyGeometry

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.1)
    R = Rotation.from_euler("xyz", [30.0, -20.0, 10.0], degrees=True).as_matrix()
    body = BodyGeometry(MeshShape(sphere.vertices, sphere.faces), R, np.array([0.3, 0.1, 0.0]))
    rng = np.random.default_rng(5)
    direction = rng.normal(size=(200, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    points = body.offset + direction * rng.uniform(0.05, 0.15, (200, 1))
    exact = boundary_gradient(body, points, 1e-5)
    differences = boundary_gradient(SimpleNamespace(signed_distance=body.signed_distance),
                                    points, 1e-5)
    agree = np.einsum("ij,ij->i", exact, differences)
    assert np.median(agree) > 1.0 - 1e-9 and agree.min() > 0.9
    surface = project_to_boundary(body, points, 1e-5)
    np.testing.assert_allclose(body.signed_distance(surface), 0.0, atol=1e-12)


def test_nearest_rotation_is_the_kabsch_fit():
    """``linalg3.nearest_rotation`` (the passive nodes' tether) against scipy's Kabsch fit
    (``Rotation.align_vectors``), for full, planar (rank 2) and reflecting (det h < 0)
    offset sets: a proper rotation, equal to round-off. For offsets on a line (rank 1) it
    takes the line onto its image by the smallest turn: I at rest."""
    from scipy.spatial.transform import Rotation

    from phyxel._jit import njit
    from phyxel.geometry.linalg3 import nearest_rotation

    fit = njit(lambda h: nearest_rotation(h))
    rng = np.random.default_rng(0)
    reflecting = 0
    for trial in range(600):
        X = rng.normal(size=(7, 3))
        if trial % 3 == 1:
            X[:, 2] = 0.0  # a plane of offsets
        F = np.eye(3) + rng.normal(size=(3, 3)) * (0.3 if trial % 3 else 1.5)
        x = X @ (Rotation.random(random_state=trial).as_matrix() @ F).T
        w = rng.uniform(0.1, 1.0, len(X))
        h = np.einsum("k,ka,kb->ab", w, x, X)
        reflecting += np.linalg.det(h) < 0
        R = fit(h)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        want = Rotation.align_vectors(x, X, weights=w)[0].as_matrix()
        np.testing.assert_allclose(R, want, atol=1e-10)
    assert reflecting > 20
    np.testing.assert_array_equal(fit(np.zeros((3, 3))), np.eye(3))
    for _ in range(300):  # offsets on a line (rank 1), rounded as a lattice's are
        X = np.round(rng.normal(size=3), 1)
        x = np.round(rng.normal(size=3), 1)
        if not (X.any() and x.any()):
            continue
        R = fit(np.outer(x, X))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(R @ X / np.linalg.norm(X), x / np.linalg.norm(x),
                                   atol=1e-12)  # the best tr(Rᵀ h)
        np.testing.assert_allclose(fit(np.outer(X, X)), np.eye(3), atol=1e-12)  # at rest
