"""Solid shapes in the body frame: inside tests, signed distance, surface samples, sheets.

Every shape is centred at the origin of its body frame (the builder rotates and translates it
into the world). A shape answers the queries the samplers and the fracture code need:

* ``volume`` and ``area``, exact;
* ``bounds``, ``contains`` and ``signed_distance`` (negative inside, exact);
* ``surface_samples``: random, area-uniform points on the boundary with outward normals and
  the surface sheet each point belongs to;
* ``sheets``: the boundary split into smooth surface sheets that meet at sharp creases.
  Sharp creases are never sampled across; they are the intersection of adjacent sheets and are
  resolved at render time (Pauly et al. 2005, §3.1; Wicke et al. 2004).

Primitives are analytic. Triangle meshes live in :mod:`phyxel.geometry.mesh`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

__all__ = [
    "BoxShape",
    "CylinderShape",
    "GeometryError",
    "Shape",
    "SheetInfo",
    "SphereShape",
    "make_shape",
]


class GeometryError(ValueError):
    """A shape cannot be built: bad dimensions, or a mesh that does not bound a solid."""


@dataclass(frozen=True)
class SheetInfo:
    """One smooth sheet of a boundary surface.

    index : position of the sheet in its shape's ``sheets()`` list
    creases : indices of the sheets that meet this one at a sharp crease
    """

    index: int
    creases: tuple[int, ...] = ()


def _as_points(points) -> np.ndarray:
    p = np.ascontiguousarray(points, dtype=np.float64)
    if p.ndim == 1 and p.shape[0] == 3:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (m, 3), got {np.shape(points)}")
    return p


def _sample_count(area: float, spacing: float) -> int:
    if not spacing > 0.0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    return max(1, int(np.ceil(area / spacing**2)))


def _split_count(total: int, weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Split ``total`` samples over parts with the given area weights (multinomial)."""
    weights = np.asarray(weights, dtype=np.float64)
    return rng.multinomial(total, weights / weights.sum())


class Shape(abc.ABC):
    """A solid in its body frame (centred at the origin).

    Subclasses define the exact geometry; the samplers only use this interface.
    """

    @property
    @abc.abstractmethod
    def volume(self) -> float:
        """Enclosed volume [m³], exact."""

    @property
    @abc.abstractmethod
    def area(self) -> float:
        """Boundary surface area [m²], exact."""

    @property
    @abc.abstractmethod
    def bounds(self) -> np.ndarray:
        """(2, 3) float64, axis-aligned bounding box [min, max] [m]."""

    @abc.abstractmethod
    def signed_distance(self, points) -> np.ndarray:
        """(m,) float64, exact signed distance to the boundary, negative inside [m].

        points : (m, 3) float64 [m]
        """

    def contains(self, points) -> np.ndarray:
        """(m,) bool, True where a point is strictly inside the solid.

        points : (m, 3) float64 [m]. Consistent with :meth:`signed_distance` < 0.
        """
        return self.signed_distance(points) < 0.0

    @abc.abstractmethod
    def surface_samples(
        self, spacing: float, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Random, area-uniform points on the boundary, about ``spacing`` apart.

        About ``area / spacing²`` points are returned as ``(points, normals, sheet)``:
        points (k, 3) float64 [m]; normals (k, 3) float64, unit, outward; sheet (k,) int32.
        """

    @abc.abstractmethod
    def sheets(self) -> list[SheetInfo]:
        """The smooth sheets of the boundary and the creases between them."""

    def geometric_normal(self, points, normals) -> np.ndarray:
        """(m, 3) float64, unit normals of the true surface at ``points`` (m, 3) on it [m].

        ``normals`` are the (possibly smoothed) normals ``surface_samples`` returned for them.
        Exact primitives return them unchanged; piecewise-flat meshes return the normal of the
        face each point lies on.
        """
        return np.asarray(normals, dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# primitives


class BoxShape(Shape):
    """Axis-aligned box of edge lengths ``size`` [m], centred at the origin.

    Six sheets, one per face, in the order +x, -x, +y, -y, +z, -z; each face creases with the
    four faces it shares an edge with.
    """

    def __init__(self, size):
        size = np.asarray(size, dtype=np.float64).reshape(-1)
        if size.shape != (3,) or not np.all(size > 0.0) or not np.all(np.isfinite(size)):
            raise GeometryError(f"box size must be three positive lengths, got {size.tolist()}")
        self.size = size
        self._half = 0.5 * size

    def __repr__(self) -> str:
        return f"BoxShape(size={self.size.tolist()})"

    @property
    def volume(self) -> float:
        return float(np.prod(self.size))

    @property
    def area(self) -> float:
        x, y, z = self.size
        return float(2.0 * (x * y + y * z + z * x))

    @property
    def bounds(self) -> np.ndarray:
        return np.stack([-self._half, self._half])

    def signed_distance(self, points) -> np.ndarray:
        q = np.abs(_as_points(points)) - self._half
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside

    def contains(self, points) -> np.ndarray:
        return np.all(np.abs(_as_points(points)) < self._half, axis=1)

    def face_area(self) -> np.ndarray:
        """(6,) float64, face areas in sheet order [m²]."""
        x, y, z = self.size
        return np.repeat([y * z, x * z, x * y], 2)

    def surface_samples(self, spacing, rng):
        counts = _split_count(_sample_count(self.area, spacing), self.face_area(), rng)
        points, normals, sheet = [], [], []
        for face, count in enumerate(counts):
            axis, sign = divmod(face, 2)
            sign = 1.0 - 2.0 * sign
            p = (rng.random((count, 3)) - 0.5) * self.size
            p[:, axis] = sign * self._half[axis]
            n = np.zeros((count, 3))
            n[:, axis] = sign
            points.append(p)
            normals.append(n)
            sheet.append(np.full(count, face, np.int32))
        return np.concatenate(points), np.concatenate(normals), np.concatenate(sheet)

    def sheets(self) -> list[SheetInfo]:
        return [
            SheetInfo(face, tuple(f for f in range(6) if f // 2 != face // 2))
            for face in range(6)
        ]


class SphereShape(Shape):
    """Ball of ``radius`` [m] centred at the origin. One sheet, no creases."""

    def __init__(self, radius):
        radius = float(radius)
        if not (radius > 0.0 and np.isfinite(radius)):
            raise GeometryError(f"sphere radius must be positive, got {radius}")
        self.radius = radius

    def __repr__(self) -> str:
        return f"SphereShape(radius={self.radius})"

    @property
    def volume(self) -> float:
        return 4.0 / 3.0 * np.pi * self.radius**3

    @property
    def area(self) -> float:
        return 4.0 * np.pi * self.radius**2

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[-self.radius] * 3, [self.radius] * 3])

    def signed_distance(self, points) -> np.ndarray:
        return np.linalg.norm(_as_points(points), axis=1) - self.radius

    def surface_samples(self, spacing, rng):
        count = _sample_count(self.area, spacing)
        n = rng.standard_normal((count, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return self.radius * n, n, np.zeros(count, np.int32)

    def sheets(self) -> list[SheetInfo]:
        return [SheetInfo(0, ())]


class CylinderShape(Shape):
    """Solid cylinder of ``radius`` and ``height`` [m], axis along y, centred at the origin.

    Three sheets: 0 the side, 1 the top cap (+y), 2 the bottom cap (-y); the caps crease with
    the side.
    """

    def __init__(self, radius, height):
        radius, height = float(radius), float(height)
        if not (radius > 0.0 and height > 0.0 and np.isfinite(radius) and np.isfinite(height)):
            raise GeometryError(
                f"cylinder radius and height must be positive, got {radius}, {height}"
            )
        self.radius = radius
        self.height = height

    def __repr__(self) -> str:
        return f"CylinderShape(radius={self.radius}, height={self.height})"

    @property
    def volume(self) -> float:
        return np.pi * self.radius**2 * self.height

    @property
    def area(self) -> float:
        return float(np.sum(self.sheet_area()))

    def sheet_area(self) -> np.ndarray:
        """(3,) float64, areas of side, top and bottom [m²]."""
        cap = np.pi * self.radius**2
        return np.array([2.0 * np.pi * self.radius * self.height, cap, cap])

    @property
    def bounds(self) -> np.ndarray:
        r, h = self.radius, 0.5 * self.height
        return np.array([[-r, -h, -r], [r, h, r]])

    def signed_distance(self, points) -> np.ndarray:
        p = _as_points(points)
        d_radial = np.hypot(p[:, 0], p[:, 2]) - self.radius
        d_axial = np.abs(p[:, 1]) - 0.5 * self.height
        outside = np.hypot(np.maximum(d_radial, 0.0), np.maximum(d_axial, 0.0))
        inside = np.minimum(np.maximum(d_radial, d_axial), 0.0)
        return outside + inside

    def surface_samples(self, spacing, rng):
        counts = _split_count(_sample_count(self.area, spacing), self.sheet_area(), rng)
        r, h = self.radius, 0.5 * self.height
        # side
        theta = rng.random(counts[0]) * 2.0 * np.pi
        side_n = np.stack([np.cos(theta), np.zeros_like(theta), np.sin(theta)], axis=1)
        side_p = r * side_n
        side_p[:, 1] = (rng.random(counts[0]) * 2.0 - 1.0) * h
        points, normals, sheet = [side_p], [side_n], [np.zeros(counts[0], np.int32)]
        # caps: uniform on the disc
        for index, sign in ((1, 1.0), (2, -1.0)):
            count = counts[index]
            rho = r * np.sqrt(rng.random(count))
            phi = rng.random(count) * 2.0 * np.pi
            p = np.stack([rho * np.cos(phi), np.full(count, sign * h), rho * np.sin(phi)], 1)
            n = np.zeros((count, 3))
            n[:, 1] = sign
            points.append(p)
            normals.append(n)
            sheet.append(np.full(count, index, np.int32))
        return np.concatenate(points), np.concatenate(normals), np.concatenate(sheet)

    def sheets(self) -> list[SheetInfo]:
        return [SheetInfo(0, (1, 2)), SheetInfo(1, (0,)), SheetInfo(2, (0,))]


# ---------------------------------------------------------------------------------------------
# factory


def make_shape(spec) -> Shape:
    """Build the shape a scene describes.

    ``spec`` is duck-typed: ``spec.kind`` is "box" (``size``), "sphere" (``radius``),
    "cylinder" (``radius``, ``height``), "pierced_cube" (``size``, ``cavity``, ``tunnel``) or
    "mesh" (``path``, ``scale``; ``path`` absolute).
    """
    kind = getattr(spec, "kind", None)
    if kind == "box":
        return BoxShape(spec.size)
    if kind == "sphere":
        return SphereShape(spec.radius)
    if kind == "cylinder":
        return CylinderShape(spec.radius, spec.height)
    if kind == "pierced_cube":
        from phyxel.geometry.procedural import pierced_cube

        return pierced_cube(spec.size, spec.cavity, spec.tunnel)
    if kind == "mesh":
        from phyxel.geometry.mesh import MeshShape

        scale = getattr(spec, "scale", 1.0)
        return MeshShape.from_file(spec.path, scale=1.0 if scale is None else scale)
    raise GeometryError(
        f"unknown shape kind {kind!r}; allowed: 'box', 'sphere', 'cylinder', 'pierced_cube', "
        "'mesh'"
    )
