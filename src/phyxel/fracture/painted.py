"""Painted cracks (Pauly et al. 2005, §5 "Control": "The user can paint arbitrary networks of
cracks on the surface and explicitly specify stress thresholds for these cracks").

A painted crack is sampled once, at build time, as points on the body surface (rest space)
about half a node spacing apart, each with the curve's unit tangent t, the inward surface
normal ν and the normal m = t × ν / |t × ν| of the plane that contains both: the plane a
crack started there lies in. Three ways to give the curve (body coordinates):

- ``points``: a polyline, each point projected onto the surface (closest point);
- ``path``: from a start to an end point, the chord projected onto the surface;
- ``plane``: the curve where a plane cuts the surface (found from the boundary surfels
  near the plane, moved onto the plane and the surface); its tangent is n × ν.

Sample points need no order: initiation only asks where the stress across the curve,
σ_mm = mᵀ S m, exceeds the painted threshold (``phyxel.fracture.initiation``). Networks of
curves are just more samples; the cracks started on them end on each other's surfaces.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from phyxel.fracture.queries import boundary_gradient, project_to_boundary

__all__ = ["PaintedSamples", "sample_painted"]


@dataclass(frozen=True)
class PaintedSamples:
    """All painted curves of a scene as sample points.

    point : (m, 3) rest positions on the surface [m]; normal : (m, 3) unit normals m of
    the crack planes; tangent : (m, 3) the curve's unit tangent in the surface, ν × m
    (so the inward normal is m × tangent); curve : (m,) int index into the per-curve
    arrays; body : (c,) int; threshold : (c,) [Pa]; history : (c,) γ, NaN = the
    material's; speed : (c,) α [m/(Pa·s)] of the cracks started there; ordered : (c,)
    bool, the curve's samples follow it in order (a polyline or a path; not a plane's
    curve); blocked : (m,) bool,
    near a constrained node (never initiates); neighbours : CSR (offsets (m+1,), indices)
    of the nodes within the largest support radius (for the cheap stress bound)."""

    point: np.ndarray
    normal: np.ndarray
    curve: np.ndarray
    body: np.ndarray
    threshold: np.ndarray
    history: np.ndarray
    speed: np.ndarray
    blocked: np.ndarray
    offsets: np.ndarray
    indices: np.ndarray
    tangent: np.ndarray
    ordered: np.ndarray

    @property
    def count(self) -> int:
        return len(self.point)

    @cached_property
    def curve_trees(self) -> dict[int, tuple[cKDTree, np.ndarray]]:
        """Per curve a k-d tree of its samples and their rows (for ``nearest``)."""
        out = {}
        for c in np.unique(self.curve):
            rows = np.flatnonzero(self.curve == c)
            out[int(c)] = (cKDTree(self.point[rows]), rows)
        return out

    def nearest(self, curve: int, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The sample of curve ``curve`` nearest to each rest point (k, 3): its row (k,),
        and its place among the curve's samples (k,)."""
        tree, rows = self.curve_trees[int(curve)]
        _, index = tree.query(points)
        return rows[index], index

    def curve_rows(self, curve: int) -> np.ndarray:
        """The rows of curve ``curve``'s samples, in order along it if ``ordered``."""
        return self.curve_trees[int(curve)][1]


def _polyline(points: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` along a polyline (m, 3) and the segment directions there."""
    out, tangent = [], []
    last = len(points) - 2
    for s, (a, b) in enumerate(zip(points[:-1], points[1:], strict=True)):
        length = float(np.linalg.norm(b - a))
        if length == 0.0:
            continue
        pieces = max(1, int(np.ceil(length / step)))
        u = np.arange(pieces + int(s == last)) / pieces
        out.append(a + u[:, None] * (b - a))
        tangent.append(np.repeat(((b - a) / length)[None], len(u), axis=0))
    if not out:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(out), np.concatenate(tangent)


def _plane_curve(geometry, surfels_rest, surfels_radius, point, normal, step):
    """Samples of plane ∩ surface, in rest space, and their tangents n × ν."""
    near = np.abs((surfels_rest - point) @ normal) < np.maximum(surfels_radius, 0.5 * step)
    p = surfels_rest[near]
    p = p - ((p - point) @ normal)[:, None] * normal
    for _ in range(3):  # onto the surface, then back onto the plane
        p = project_to_boundary(geometry, p, 1e-3 * step)
        p = p - ((p - point) @ normal)[:, None] * normal
    _, unique = np.unique(np.round(p / (0.5 * step)), axis=0, return_index=True)
    p = p[np.sort(unique)]
    outward = boundary_gradient(geometry, p, 1e-3 * step)
    return p, np.cross(normal, outward)


def sample_painted(specs_per_body, geometries, node_spacing: np.ndarray, surfels, nodes,
                   max_support: float, tree, speed_of) -> PaintedSamples | None:
    """Sample every body's painted cracks (scene ``bodies[i].painted_cracks``).

    geometries : per body ``BodyGeometry`` (X = R x + offset); node_spacing : (b,) mean node
    spacing per body [m]; surfels, nodes : the initial state; tree : cKDTree of the node
    rest positions; speed_of(body, threshold) : α of a crack painted on the body."""
    points, normals, tangents, curves, ordered = [], [], [], [], []
    bodies, thresholds, histories, speeds = [], [], [], []
    for body, specs in enumerate(specs_per_body):
        geometry = geometries[body]
        R, offset = geometry.rotation, geometry.offset
        step = 0.5 * float(node_spacing[body])
        mine = surfels.body == body
        for spec in specs:
            if spec.plane is not None:
                q = R @ np.asarray(spec.plane.point, float) + offset
                n = R @ np.asarray(spec.plane.normal, float)
                p, t = _plane_curve(geometry, surfels.rest_position[mine], surfels.radius[mine],
                                    q, n, step)
            else:
                corners = np.asarray(spec.points if spec.points is not None
                                     else [spec.path.start, spec.path.end], float)
                p, t = _polyline(corners @ R.T + offset, step)
                p = project_to_boundary(geometry, p, 1e-3 * step)
            if len(p) == 0:
                continue
            inward = -boundary_gradient(geometry, p, 1e-3 * step)
            m = np.cross(t, inward)
            length = np.linalg.norm(m, axis=1)
            ok = length > 1e-6  # a tangent along the normal (a plane touching the surface)
            points.append(p[ok])
            normals.append(m[ok] / length[ok, None])
            along = np.cross(inward[ok], normals[-1])
            tangents.append(along / np.linalg.norm(along, axis=1, keepdims=True))
            curves.append(np.full(int(ok.sum()), len(thresholds)))
            bodies.append(body)
            thresholds.append(spec.threshold)
            histories.append(np.nan if spec.history is None else spec.history)
            speeds.append(speed_of(body, spec.threshold))
            ordered.append(spec.plane is None)
    if not points or sum(len(p) for p in points) == 0:
        return None
    point = np.concatenate(points)
    found = tree.query_ball_point(point, r=max_support)
    counts = np.array([len(f) for f in found], np.int64)
    offsets = np.zeros(len(point) + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    indices = np.concatenate([np.asarray(f, np.int64) for f in found])
    held = (nodes.constraint[indices] >= 0).astype(float)
    blocked = np.bincount(np.repeat(np.arange(len(point)), counts), weights=held,
                          minlength=len(point)) > 0
    return PaintedSamples(point, np.concatenate(normals), np.concatenate(curves),
                          np.asarray(bodies, np.int64), np.asarray(thresholds, float),
                          np.asarray(histories, float), np.asarray(speeds, float),
                          blocked | (counts == 0), offsets, indices, np.concatenate(tangents),
                          np.asarray(ordered, bool))
