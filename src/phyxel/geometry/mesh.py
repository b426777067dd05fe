"""Closed triangle meshes as solids: loading, validation and repair, sheets, signed distance.

A mesh is accepted when it bounds a solid: every edge is shared by exactly two faces
(watertight), the winding is consistent and the enclosed volume is positive. Loading merges
vertices by position (OBJ files repeat vertices at UV and normal seams), tries a light repair
(looser vertex merge, filling small holes, making the winding consistent and outward) and
raises :class:`~phyxel.geometry.shapes.GeometryError` naming the file if the surface is still
open.

The boundary is split into smooth sheets at sharp edges (dihedral angle between face normals
above 60°); sheets that share a sharp edge form a crease (Pauly et al. 2005, §3.1).

Signed distance is exact: the closest point on the triangles through an AABB tree, signed by
the angle-weighted pseudo-normal (kernels in :mod:`phyxel.geometry._kernels`).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from pathlib import Path

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from phyxel.geometry import _kernels
from phyxel.geometry.shapes import GeometryError, Shape, SheetInfo, _as_points, _sample_count

__all__ = ["MeshShape", "load_mesh", "segment_sheets"]

log = logging.getLogger(__name__)

SHARP_ANGLE = np.deg2rad(60.0)
"""Faces whose normals differ by more than this meet at a sharp crease [rad]."""

TINY_SHEET_FACES = 4
"""Sheets with fewer faces than this (and tiny area) are merged into a neighbour."""

TINY_SHEET_AREA = 0.01
"""... if their area is also below this fraction of the total surface area."""

FILL_HOLE_EDGES = 8
"""Holes bounded by at most this many edges are filled when repairing a mesh."""

_BVH_LEAF = 4


# ---------------------------------------------------------------------------------------------
# loading


def _read_triangles(path: Path) -> trimesh.Trimesh:
    """Read the triangles of a mesh file, flattening scenes and dropping materials."""
    buffer = io.StringIO()
    try:
        with contextlib.redirect_stdout(buffer):
            loaded = trimesh.load(str(path), process=False, skip_materials=True)
    except Exception as error:  # trimesh raises many kinds of errors for unreadable files
        raise GeometryError(
            f"cannot read mesh {path}: {error}. Supported formats: OBJ, PLY, STL, OFF."
        ) from error
    if buffer.getvalue():
        log.debug("trimesh output while loading %s: %s", path, buffer.getvalue().strip())
    if isinstance(loaded, trimesh.Scene):
        vertices, faces, offset = [], [], 0
        for node in loaded.graph.nodes_geometry:
            transform, name = loaded.graph[node]
            geometry = loaded.geometry[name]
            if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
                continue
            v = trimesh.transform_points(np.asarray(geometry.vertices), transform)
            vertices.append(v)
            faces.append(np.asarray(geometry.faces) + offset)
            offset += len(v)
        if not faces:
            raise GeometryError(f"mesh {path} has no triangles")
        return trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False)
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise GeometryError(f"mesh {path} has no triangles")
    return trimesh.Trimesh(np.asarray(loaded.vertices), np.asarray(loaded.faces), process=False)


def _edge_use(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (e, 2) int64 and how many faces use each (e,) int64."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    return unique, count


def _fill_small_holes(mesh: trimesh.Trimesh, max_edges: int) -> trimesh.Trimesh:
    """Close boundary loops of at most ``max_edges`` edges with a fan around their centroid."""
    faces = np.asarray(mesh.faces)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = np.sort(directed, axis=1)
    _, inverse, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = directed[count[inverse.reshape(-1)] == 1]
    if len(boundary) == 0:
        return mesh
    # each boundary vertex of a simple hole has exactly one outgoing boundary edge
    starts, outgoing = np.unique(boundary[:, 0], return_counts=True)
    if np.any(outgoing != 1):
        return mesh
    successor = dict(zip(boundary[:, 0].tolist(), boundary[:, 1].tolist(), strict=True))
    vertices = [np.asarray(mesh.vertices)]
    new_faces = [faces]
    next_vertex = len(mesh.vertices)
    seen: set[int] = set()
    for start in starts.tolist():
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        while successor[loop[-1]] != start and len(loop) <= max_edges:
            loop.append(successor[loop[-1]])
            seen.add(loop[-1])
        if successor[loop[-1]] != start:
            # too long: walk the rest so its vertices are not revisited, leave it open
            current = successor[loop[-1]]
            while current != start and current not in seen:
                seen.add(current)
                current = successor[current]
            continue
        loop_array = np.array(loop)
        # the boundary runs along the existing faces; the patch must run against it
        if len(loop) == 3:
            new_faces.append(loop_array[::-1][None, :])
            continue
        centre = np.asarray(mesh.vertices)[loop_array].mean(axis=0)
        vertices.append(centre[None, :])
        ring = np.stack([np.roll(loop_array, -1), loop_array], axis=1)
        new_faces.append(np.column_stack([ring, np.full(len(loop), next_vertex)]))
        next_vertex += 1
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(new_faces), process=False)


def _make_winding_consistent(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Flip faces so every shared edge is traversed in opposite directions, then orient each
    connected component outward (positive volume; components are assumed not nested)."""
    faces = np.asarray(mesh.faces).copy()
    adjacency = np.asarray(mesh.face_adjacency)
    shared = np.asarray(mesh.face_adjacency_edges)
    n = len(faces)
    if len(adjacency):
        # does face f traverse the shared edge u->v? (same for g means inconsistent)
        def forward(face_index, u, v):
            f = faces[face_index]
            return np.any((f == u[:, None]) & (np.roll(f, -1, axis=1) == v[:, None]), axis=1)

        u, v = shared[:, 0], shared[:, 1]
        inconsistent = forward(adjacency[:, 0], u, v) == forward(adjacency[:, 1], u, v)
        rows = np.concatenate([adjacency[:, 0], adjacency[:, 1]])
        cols = np.concatenate([adjacency[:, 1], adjacency[:, 0]])
        values = np.tile(inconsistent.astype(np.int8) + 1, 2)
        graph = coo_matrix((values, (rows, cols)), shape=(n, n)).tocsr()
        flip = np.zeros(n, np.bool_)
        label_count, labels = connected_components(graph, directed=False)
        for component in range(label_count):
            root = int(np.flatnonzero(labels == component)[0])
            order, predecessor = breadth_first_order(graph, root, directed=False)
            parity = np.zeros(n, np.bool_)
            children = order[1:]
            parity[children] = np.asarray(graph[predecessor[children], children]).ravel() == 2
            _kernels.propagate_flips(order, predecessor, parity, flip)
        faces[flip] = faces[flip][:, ::-1]
    fixed = trimesh.Trimesh(np.asarray(mesh.vertices), faces, process=False)
    for component in _components(fixed):
        if _signed_volume(fixed.vertices, faces[component]) < 0.0:
            faces[component] = faces[component][:, ::-1]
    return trimesh.Trimesh(np.asarray(mesh.vertices), faces, process=False)


def _components(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    adjacency = np.asarray(mesh.face_adjacency)
    n = len(mesh.faces)
    graph = coo_matrix((np.ones(len(adjacency)), (adjacency[:, 0], adjacency[:, 1])), (n, n))
    count, labels = connected_components(graph, directed=False)
    return [np.flatnonzero(labels == c) for c in range(count)]


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume by the divergence theorem [m³]; negative if the winding is inward."""
    a, b, c = (np.asarray(vertices)[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


def _close_and_orient(mesh: trimesh.Trimesh, name: str) -> trimesh.Trimesh:
    """Validate that ``mesh`` bounds a solid; repair it if it can, raise GeometryError if not."""
    _, use = _edge_use(np.asarray(mesh.faces))
    if np.any(use != 2):
        open_before = int(np.sum(use == 1))
        extent = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
        digits = max(0, int(-np.floor(np.log10(1e-7 * extent)))) if extent > 0 else 8
        mesh.merge_vertices(merge_tex=True, merge_norm=True, digits_vertex=digits)
        mesh = _fill_small_holes(mesh, FILL_HOLE_EDGES)
        _, use = _edge_use(np.asarray(mesh.faces))
        open_edges = int(np.sum(use == 1))
        shared_more = int(np.sum(use > 2))
        if open_edges or shared_more:
            problems = []
            if open_edges:
                problems.append(f"{open_edges} open edges (edges used by only one face)")
            if shared_more:
                problems.append(f"{shared_more} edges shared by more than two faces")
            raise GeometryError(
                f"mesh {name} is not closed: {' and '.join(problems)} remain after trying to "
                f"repair it (merging vertices, filling holes of up to {FILL_HOLE_EDGES} edges). "
                "A simulated body needs a watertight surface that bounds a solid: close the "
                "holes in a mesh editor (Blender: Select Non-Manifold, then Fill; MeshLab: "
                "Close Holes) and export the mesh again."
            )
        log.warning("mesh %s had %d open edges; repaired by merging vertices and filling holes",
                    name, open_before)
    if not mesh.is_winding_consistent or _signed_volume(mesh.vertices, mesh.faces) <= 0.0:
        mesh = _make_winding_consistent(mesh)
        log.info("mesh %s: winding made consistent and outward", name)
    if _signed_volume(mesh.vertices, mesh.faces) <= 0.0:
        raise GeometryError(f"mesh {name} encloses no volume; is it flat or degenerate?")
    return mesh


def load_mesh(path, scale=1.0) -> trimesh.Trimesh:
    """Load a closed mesh in its body frame: bounding-box centre at the origin, times ``scale``.

    path : OBJ, PLY, STL or OFF file. Missing material files are ignored.
    scale : float or (3,) float, multiplies the recentred vertices.
    Raises GeometryError if the file cannot be read or the mesh does not bound a solid.
    """
    path = Path(os.fspath(path))
    if not path.is_file():
        raise GeometryError(f"mesh file {path} does not exist")
    scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
    if not np.all(scale > 0.0) or not np.all(np.isfinite(scale)):
        raise GeometryError(f"mesh scale must be positive, got {scale.tolist()} for {path}")
    mesh = _read_triangles(path)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh = _close_and_orient(mesh, str(path))
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    return trimesh.Trimesh((vertices - centre) * scale, np.asarray(mesh.faces), process=False)


# ---------------------------------------------------------------------------------------------
# sheets


def segment_sheets(
    face_count: int,
    adjacency: np.ndarray,
    angle: np.ndarray,
    face_area: np.ndarray,
    sharp_angle: float = SHARP_ANGLE,
) -> tuple[np.ndarray, list[SheetInfo]]:
    """Split a surface into smooth sheets at sharp edges.

    face_count : number of faces t
    adjacency : (e, 2) int64, pairs of faces sharing an edge
    angle : (e,) float64, angle between the two face normals [rad]
    face_area : (t,) float64 [m²]
    Returns face_sheet (t,) int32 and the sheets, ordered by decreasing area. Sheets are
    connected components over non-sharp edges; components with fewer than
    ``TINY_SHEET_FACES`` faces and less than ``TINY_SHEET_AREA`` of the area are merged into
    the neighbour they share most edges with. Two sheets sharing a sharp edge crease.
    """
    adjacency = np.asarray(adjacency, dtype=np.int64).reshape(-1, 2)
    sharp = np.asarray(angle) > sharp_angle
    smooth = adjacency[~sharp]
    graph = coo_matrix((np.ones(len(smooth)), (smooth[:, 0], smooth[:, 1])),
                       shape=(face_count, face_count))
    _, label = connected_components(graph, directed=False)
    total_area = float(np.sum(face_area))
    # merge tiny components into their best-connected neighbour, a few rounds
    for _ in range(8):
        size = np.bincount(label)
        area = np.bincount(label, weights=face_area)
        tiny = (size < TINY_SHEET_FACES) & (area < TINY_SHEET_AREA * total_area)
        a, b = label[adjacency[:, 0]], label[adjacency[:, 1]]
        across = a != b
        a, b = np.concatenate([a[across], b[across]]), np.concatenate([b[across], a[across]])
        from_tiny = tiny[a]
        if not np.any(from_tiny):
            break
        a, b = a[from_tiny], b[from_tiny]
        # prefer non-tiny neighbours, then the one sharing most edges, then the lowest label
        pair, shared = np.unique(np.stack([a, b], axis=1), axis=0, return_counts=True)
        order = np.lexsort((pair[:, 1], -shared, tiny[pair[:, 1]], pair[:, 0]))
        pair = pair[order]
        first = np.ones(len(pair), np.bool_)
        first[1:] = pair[1:, 0] != pair[:-1, 0]
        target = np.arange(len(size))
        target[pair[first, 0]] = pair[first, 1]
        # avoid two tiny components swapping into each other: only merge into larger labels
        # or into non-tiny ones
        swap = tiny[target] & (target < np.arange(len(size)))
        target[swap] = np.arange(len(size))[swap]
        label = target[label]
        _, label = np.unique(label, return_inverse=True)
    # order sheets by decreasing area (ties by first face) for stable numbering
    area = np.bincount(label, weights=face_area)
    first_face = np.full(len(area), face_count)
    np.minimum.at(first_face, label, np.arange(face_count))
    order = np.lexsort((first_face, -area))
    rank = np.empty(len(area), np.int64)
    rank[order] = np.arange(len(area))
    face_sheet = rank[label].astype(np.int32)
    # creases: distinct sheets across sharp edges
    a, b = face_sheet[adjacency[:, 0]], face_sheet[adjacency[:, 1]]
    cross = a != b
    pairs = np.unique(np.sort(np.stack([a[cross], b[cross]], axis=1), axis=1), axis=0)
    creases: list[list[int]] = [[] for _ in range(len(area))]
    for s, t in pairs.tolist():
        creases[s].append(t)
        creases[t].append(s)
    sheets = [SheetInfo(i, tuple(sorted(c))) for i, c in enumerate(creases)]
    return face_sheet, sheets


# ---------------------------------------------------------------------------------------------
# the shape


class MeshShape(Shape):
    """A solid bounded by a closed triangle mesh, in its body frame.

    vertices : (v, 3) float64 [m], used as given (use :meth:`from_file` to recentre and scale)
    faces : (t, 3) int64
    name : shown in error messages (the file name for loaded meshes)

    The mesh is validated (and repaired if possible) on construction; see :func:`load_mesh`.
    """

    def __init__(self, vertices, faces, name: str = "mesh"):
        mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64),
                               np.asarray(faces, dtype=np.int64), process=False)
        mesh = _close_and_orient(mesh, name)
        self.name = name
        self.mesh = mesh
        self.vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self._volume = _signed_volume(self.vertices, self.faces)
        self.face_area = np.asarray(mesh.area_faces, dtype=np.float64)
        self.face_normal = np.ascontiguousarray(mesh.face_normals, dtype=np.float64)
        self.face_sheet, self._sheets = segment_sheets(
            len(self.faces), mesh.face_adjacency, mesh.face_adjacency_angles, self.face_area
        )
        self._bvh = None
        self._corner_normal = None

    @classmethod
    def from_file(cls, path, scale=1.0) -> MeshShape:
        """Load OBJ/PLY/STL/OFF, recentre on the bounding-box centre, multiply by ``scale``."""
        mesh = load_mesh(path, scale)
        return cls(mesh.vertices, mesh.faces, name=str(path))

    def __repr__(self) -> str:
        return f"MeshShape({self.name!r}, faces={len(self.faces)})"

    # -- measures ------------------------------------------------------------------------------

    @property
    def volume(self) -> float:
        return self._volume

    @property
    def area(self) -> float:
        return float(self.face_area.sum())

    @property
    def bounds(self) -> np.ndarray:
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    # -- distance ------------------------------------------------------------------------------

    def _tree(self):
        if self._bvh is None:
            self._bvh = _build_tree(self.vertices, self.faces, self.face_normal)
        return self._bvh

    def closest_point(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest boundary points.

        points : (m, 3) float64 [m]
        Returns signed distance (m,) float64 [m] (negative inside), closest points (m, 3)
        float64 [m] and the face index (m,) int64 that holds each.
        """
        p = _as_points(points)
        tree = self._tree()
        distance = np.empty(len(p))
        closest = np.empty((len(p), 3))
        face = np.empty(len(p), np.int64)
        if len(p):
            _kernels.mesh_signed_distance(
                p, self.vertices, self.faces, self.face_normal, tree["vertex_normal"],
                tree["edge_normal"], tree["node_lo"], tree["node_hi"], tree["node_left"],
                tree["node_start"], tree["node_count"], tree["order"], distance, closest, face,
            )
        return distance, closest, face

    def signed_distance(self, points) -> np.ndarray:
        return self.closest_point(points)[0]

    # -- surface -------------------------------------------------------------------------------

    def corner_normals(self) -> np.ndarray:
        """(t, 3, 3) float64, unit normals at each face corner, averaged (angle-weighted) over
        the faces of the same sheet around the vertex, so normals are smooth within a sheet and
        sharp across creases."""
        if self._corner_normal is None:
            t = len(self.faces)
            angles = np.asarray(self.mesh.face_angles)
            key = self.face_sheet[:, None].astype(np.int64) * len(self.vertices) + self.faces
            _, inverse = np.unique(key.reshape(-1), return_inverse=True)
            weighted = angles.reshape(-1, 1) * np.repeat(self.face_normal, 3, axis=0)
            summed = np.zeros((inverse.max() + 1, 3))
            np.add.at(summed, inverse, weighted)
            normal = summed[inverse].reshape(t, 3, 3)
            length = np.linalg.norm(normal, axis=2, keepdims=True)
            fallback = np.broadcast_to(self.face_normal[:, None, :], normal.shape)
            self._corner_normal = np.where(length > 1e-12, normal / np.maximum(length, 1e-300),
                                           fallback)
        return self._corner_normal

    def surface_samples(self, spacing, rng):
        count = _sample_count(self.area, spacing)
        cumulative = np.cumsum(self.face_area)
        face = np.searchsorted(cumulative, rng.random(count) * cumulative[-1], side="right")
        face = np.minimum(face, len(self.faces) - 1)
        # uniform barycentric coordinates
        r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
        bary = np.stack([1.0 - r1, r1 * (1.0 - r2), r1 * r2], axis=1)
        corners = self.vertices[self.faces[face]]
        points = np.einsum("ik,ikj->ij", bary, corners)
        normals = np.einsum("ik,ikj->ij", bary, self.corner_normals()[face])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return points, normals, self.face_sheet[face]

    def sheets(self) -> list[SheetInfo]:
        return list(self._sheets)

    def geometric_normal(self, points, normals) -> np.ndarray:
        return self.face_normal[self.closest_point(points)[2]]


def _build_tree(vertices: np.ndarray, faces: np.ndarray, face_normal: np.ndarray) -> dict:
    """AABB tree and pseudo-normals for :func:`_kernels.mesh_signed_distance`."""
    t = len(faces)
    corners = vertices[faces]
    tri_lo = np.ascontiguousarray(corners.min(axis=1))
    tri_hi = np.ascontiguousarray(corners.max(axis=1))
    centroid = np.ascontiguousarray(corners.mean(axis=1))
    capacity = 2 * t + 1
    order = np.empty(t, np.int64)
    node_lo = np.empty((capacity, 3))
    node_hi = np.empty((capacity, 3))
    node_left = np.full(capacity, -1, np.int64)
    node_start = np.zeros(capacity, np.int64)
    node_count = np.zeros(capacity, np.int64)
    used = _kernels.build_bvh(tri_lo, tri_hi, centroid, _BVH_LEAF, order, node_lo, node_hi,
                              node_left, node_start, node_count)
    # pseudo-normals: angle-weighted at vertices, sum of the two faces at edges
    edge_a = corners[:, [1, 2, 0]] - corners
    edge_b = corners[:, [2, 0, 1]] - corners
    cosine = np.einsum("tkj,tkj->tk", edge_a, edge_b) / np.maximum(
        np.linalg.norm(edge_a, axis=2) * np.linalg.norm(edge_b, axis=2), 1e-300)
    angle = np.arccos(np.clip(cosine, -1.0, 1.0))
    vertex_normal = np.zeros_like(vertices)
    np.add.at(vertex_normal, faces.reshape(-1),
              (angle[:, :, None] * face_normal[:, None, :]).reshape(-1, 3))
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, inverse = np.unique(edges, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    edge_sum = np.zeros((inverse.max() + 1, 3))
    np.add.at(edge_sum, inverse, np.repeat(face_normal, 3, axis=0))
    edge_normal = np.ascontiguousarray(edge_sum[inverse].reshape(t, 3, 3))
    return {
        "order": order,
        "node_lo": node_lo[:used].copy(),
        "node_hi": node_hi[:used].copy(),
        "node_left": node_left[:used].copy(),
        "node_start": node_start[:used].copy(),
        "node_count": node_count[:used].copy(),
        "vertex_normal": vertex_normal,
        "edge_normal": edge_normal,
    }
