"""Volume sampling (octree nodes, Pauly et al. 2005 §4) and surface sampling (surfels, §3.1)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from phyxel.geometry import BoxShape, CylinderShape, MeshShape, SphereShape
from phyxel.geometry.mesh import load_mesh
from phyxel.sampling import (
    moment_condition,
    neighbor_count,
    sample_surface,
    sample_volume,
)
from phyxel.sampling.octree import MAX_CONDITION, MIN_NEIGHBORS, build_octree
from tests.meshes import mesh_path


def unit_mesh(name: str) -> MeshShape:
    """A test mesh scaled to a bounding-box diagonal of 1 (README: normalize before sampling)."""
    path = mesh_path(name)
    diagonal = np.linalg.norm(np.ptp(load_mesh(path).vertices, axis=0))
    return MeshShape.from_file(path, scale=1.0 / diagonal)


def assert_valid_nodes(shape, samples):
    n = samples.count
    assert samples.position.shape == (n, 3) and samples.position.dtype == np.float64
    for array in (samples.volume, samples.support_radius, samples.cell_size):
        assert array.shape == (n,) and array.dtype == np.float64
        assert np.all(array > 0.0)
    assert np.sum(samples.volume) == pytest.approx(shape.volume, rel=1e-12)
    assert np.all(shape.contains(samples.position))
    assert np.all(shape.signed_distance(samples.position) < 0.0)
    assert np.all(moment_condition(samples.position, samples.support_radius) < MAX_CONDITION)
    assert np.all(neighbor_count(samples.position, samples.support_radius) >= MIN_NEIGHBORS)


# ---------------------------------------------------------------------------------------------
# octree


@pytest.mark.parametrize(
    "shape", [SphereShape(0.5), BoxShape([1.0, 0.3, 0.2]), CylinderShape(0.2, 1.0)],
    ids=["sphere", "bar", "cylinder"],
)
def test_primitive_nodes_are_inside_conserve_volume_and_are_well_conditioned(shape):
    samples = sample_volume(shape, 5, np.random.default_rng(0))
    assert_valid_nodes(shape, samples)


def test_octree_is_balanced_and_partitions_the_cube():
    shape = SphereShape(0.5)
    leaves = build_octree(shape, 6)
    assert np.sum(leaves.size**3) == pytest.approx(leaves.side**3, rel=1e-12)
    assert leaves.level.max() == 6 and leaves.level.min() < 4  # adaptive: coarse inside
    # 2:1 balance: the leaf across each face of a leaf is at most one level coarser
    finest = leaves.level.max()
    scale = 2 ** (finest - leaves.level)
    lo = leaves.ijk * scale[:, None]  # leaf extents on the finest grid
    owner = -np.ones((2**finest,) * 3, np.int64)
    for index in range(len(lo)):
        i, j, k = lo[index]
        s = scale[index]
        owner[i:i + s, j:j + s, k:k + s] = index
    assert np.all(owner >= 0)
    for axis in range(3):
        a = np.take(owner, range(0, 2**finest - 1), axis=axis).ravel()
        b = np.take(owner, range(1, 2**finest), axis=axis).ravel()
        assert np.max(np.abs(leaves.level[a] - leaves.level[b])) <= 1


def test_raw_cell_volumes_approximate_the_sphere_volume():
    shape = SphereShape(0.5)
    samples = sample_volume(shape, 5, np.random.default_rng(0))
    raw = np.sum(samples.cell_size**3)
    assert raw == pytest.approx(shape.volume, rel=0.10)
    assert samples.cell_size.max() >= 4 * samples.cell_size.min()  # larger cells inside


def test_uniform_block_has_about_thirty_neighbours():
    # a plate 4 finest cells thick: every leaf is at level 4 (uniformly refined)
    shape = BoxShape([1.0, 1.0, 0.2])
    samples = sample_volume(shape, 4, np.random.default_rng(0))
    assert np.unique(samples.cell_size).size == 1
    count = neighbor_count(samples.position, samples.support_radius)
    interior = shape.signed_distance(samples.position) < -samples.cell_size
    assert interior.sum() > 100
    median = np.median(count[interior])
    assert 15 <= median <= 60, f"median neighbour count of interior nodes {median}"
    support = np.median(samples.support_radius[interior] / samples.cell_size[interior])
    assert 1.9 <= support <= 2.6  # h ≈ 2 × spacing (face-adjacent reading of §4)


def test_moment_condition_detects_coplanar_neighbours():
    grid = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0), [0.0]), -1).reshape(-1, 3)
    condition = moment_condition(grid, np.full(len(grid), 3.0))
    assert np.all(np.isinf(condition) | (condition > 1e12))
    cube = np.stack(np.meshgrid(*[np.arange(4.0)] * 3), -1).reshape(-1, 3)
    assert np.all(moment_condition(cube, np.full(len(cube), 2.5)) < 10.0)


@pytest.mark.parametrize("name", ["torus.obj", "holey_sculpture.obj"])
def test_genus_meshes_have_no_nodes_in_their_holes(name):
    shape = unit_mesh(name)
    samples = sample_volume(shape, 5, np.random.default_rng(1))
    assert_valid_nodes(shape, samples)
    if name == "torus.obj":
        # the torus axis is y; the hole is a disc of radius R - r around it
        radial = np.hypot(samples.position[:, 0], samples.position[:, 2])
        hole = np.hypot(shape.vertices[:, 0], shape.vertices[:, 2]).min()
        assert np.all(radial > hole)
    else:
        # random points in the holes (outside the solid, inside its bounding box) are never
        # closer to a node than the solid is
        rng = np.random.default_rng(2)
        probe = rng.uniform(shape.bounds[0], shape.bounds[1], (20000, 3))
        depth = shape.signed_distance(probe)
        free = probe[depth > 0.0]
        gap, _ = cKDTree(samples.position).query(free)
        assert np.all(gap >= depth[depth > 0.0] - 1e-12)


def test_thin_shell_teapot_body_has_no_nodes_in_its_hollow():
    path = mesh_path("teapot.obj")
    parts = load_mesh(path).split(only_watertight=True)
    body = max(parts, key=lambda part: part.volume)  # README: body 20681, lid 7235
    diagonal = np.linalg.norm(np.ptp(body.vertices, axis=0))
    shape = MeshShape(body.vertices / diagonal, body.faces, name="teapot body")
    samples = sample_volume(shape, 5, np.random.default_rng(0))
    assert_valid_nodes(shape, samples)
    centre = 0.5 * (shape.bounds[0] + shape.bounds[1])
    hollow = shape.signed_distance(centre[None])[0]  # README: the bbox centre is outside
    assert hollow > 0.0
    assert np.all(np.linalg.norm(samples.position - centre, axis=1) > hollow)
    assert samples.count > 50  # the thin wall is sampled


def test_volume_sampling_is_deterministic():
    shape = unit_mesh("torus.obj")
    first = sample_volume(shape, 4, np.random.default_rng(7))
    second = sample_volume(shape, 4, np.random.default_rng(7))
    for name in ("position", "volume", "support_radius", "cell_size"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))


# ---------------------------------------------------------------------------------------------
# surfels


def coverage_ratio(shape, surfels, count=20000, seed=99):
    """Distance of random surface points to their nearest surfel, over that surfel's radius."""
    points = shape.surface_samples(np.sqrt(shape.area / count), np.random.default_rng(seed))[0]
    distance, nearest = cKDTree(surfels.position).query(points)
    return distance / surfels.radius[nearest]


@pytest.mark.parametrize(
    "shape",
    [BoxShape([1.0, 0.5, 0.3]), SphereShape(0.5), "bunny.obj", "holey_sculpture.obj"],
    ids=["box", "sphere", "bunny", "holey"],
)
def test_surfels_cover_the_surface_without_holes(shape):
    if isinstance(shape, str):
        shape = unit_mesh(shape)
    surfels = sample_surface(shape, 20000, np.random.default_rng(0))
    assert abs(surfels.count - 20000) <= 2000
    assert np.all(coverage_ratio(shape, surfels) <= 1.0)
    disc_area = np.sum(np.pi * surfels.radius**2)
    assert shape.area <= disc_area <= 4.0 * shape.area
    np.testing.assert_allclose(shape.signed_distance(surfels.position), 0.0, atol=1e-9)


def test_box_surfels_have_six_sheets_and_outward_normals():
    shape = BoxShape([1.0, 0.5, 0.3])
    surfels = sample_surface(shape, 5000, np.random.default_rng(1))
    assert surfels.sheet.dtype == np.int32
    assert len(surfels.sheets) == 6
    assert set(np.unique(surfels.sheet)) == set(range(6))
    axis, sign = np.divmod(surfels.sheet, 2)
    analytic = np.zeros((surfels.count, 3))
    analytic[np.arange(surfels.count), axis] = 1.0 - 2.0 * sign
    assert np.all(np.einsum("ij,ij->i", surfels.normal, analytic) > 0.99)
    # each surfel lies on the face of its own sheet
    on_face = np.abs(surfels.position[np.arange(surfels.count), axis]) == 0.5 * shape.size[axis]
    assert np.all(on_face)
    # surfels per face follow the face areas
    share = np.bincount(surfels.sheet) / surfels.count
    np.testing.assert_allclose(share, shape.face_area() / shape.area, atol=0.02)


def test_sphere_and_cylinder_surfel_normals_are_analytic():
    sphere = sample_surface(SphereShape(0.5), 3000, np.random.default_rng(2))
    analytic = sphere.position / np.linalg.norm(sphere.position, axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", sphere.normal, analytic) > 0.99)
    assert len(sphere.sheets) == 1 and np.all(sphere.sheet == 0)
    shape = CylinderShape(0.3, 1.0)
    cylinder = sample_surface(shape, 3000, np.random.default_rng(2))
    assert len(cylinder.sheets) == 3 and set(np.unique(cylinder.sheet)) == {0, 1, 2}
    side = cylinder.sheet == 0
    radial = cylinder.position * [1.0, 0.0, 1.0]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", cylinder.normal[side], radial[side]) > 0.99)
    caps = ~side
    assert np.all(cylinder.normal[caps, 1] * np.sign(cylinder.position[caps, 1]) > 0.99)
    assert np.all(coverage_ratio(shape, cylinder) <= 1.0)


def test_mesh_surfels_follow_the_sheet_segmentation():
    shape = MeshShape.from_file(mesh_path("cylinder_bar.stl"), scale=0.125)
    surfels = sample_surface(shape, 4000, np.random.default_rng(3))
    assert len(surfels.sheets) == 3
    assert set(np.unique(surfels.sheet)) == {0, 1, 2}
    # caps (sheets 1, 2) are flat: their surfels share the face normal
    for index in (1, 2):
        normals = surfels.normal[surfels.sheet == index]
        assert np.all(normals @ normals[0] > 0.999)


def test_surfels_are_spread_evenly():
    shape = SphereShape(0.5)
    surfels = sample_surface(shape, 5000, np.random.default_rng(4))
    gap, _ = cKDTree(surfels.position).query(surfels.position, k=2)
    spacing = np.sqrt(shape.area / surfels.count)
    # blue noise: no two surfels much closer than the mean spacing (random points would be)
    assert gap[:, 1].min() > 0.4 * spacing


def test_surface_sampling_is_deterministic():
    shape = CylinderShape(0.3, 1.0)
    first = sample_surface(shape, 2000, np.random.default_rng(11))
    second = sample_surface(shape, 2000, np.random.default_rng(11))
    for name in ("position", "normal", "radius", "sheet"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
    assert first.sheets == second.sheets


def test_fractional_octree_level_lies_between_the_integer_levels():
    """A fractional level refines ⌈L⌉ levels in an enlarged cube: the finest cell is
    cube / 2^L, the node count lies between those of the neighbouring whole levels, and a
    whole level is sampled exactly as before."""
    shape = SphereShape(0.1)
    counts = {level: len(sample_volume(shape, level, np.random.default_rng(0)).position)
              for level in (3, 3.5, 4)}
    assert counts[3] < counts[3.5] < counts[4]
    leaves = build_octree(shape, 3.5)
    fine = leaves.size.min()
    assert fine == pytest.approx(0.2 * (1 + 2 ** -4.5) / 2 ** 3.5)
    whole = build_octree(shape, 4)
    assert whole.size.min() == pytest.approx(0.2 * (1 + 2 ** -5) / 2 ** 4)
