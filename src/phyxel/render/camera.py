"""Cameras: perspective views from the scene's ``[render]`` camera or framed automatically,
and the orthographic views of shadow maps. See :mod:`phyxel.render._kernels` for the pixel
and ray conventions."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["View", "look_at_basis", "auto_camera"]

AUTO_ELEVATION = 22.0
"""Elevation of the automatic camera above the horizontal [degrees]."""

AUTO_AZIMUTH = 25.0
"""Azimuth of the automatic camera from +z towards +x [degrees]."""

AUTO_MARGIN = 1.3
"""The framed box is enlarged by this factor about its centre (room to move)."""


def look_at_basis(forward, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(3, 3) rows right, up, forward of a camera looking along ``forward`` (world), with the
    world ``up`` kept vertical in the image (another up when looking straight along it)."""
    f = np.asarray(forward, dtype=np.float64)
    f = f / np.linalg.norm(f)
    u = np.asarray(up, dtype=np.float64)
    if abs(float(f @ u)) > 0.999 * np.linalg.norm(u):
        u = np.array([0.0, 0.0, -1.0]) if abs(f[1]) > 0.5 else np.array([0.0, 1.0, 0.0])
    r = np.cross(f, u)
    r /= np.linalg.norm(r)
    return np.stack([r, np.cross(r, f), f])


@dataclass(frozen=True)
class View:
    """A camera: ``basis`` (3, 3) rows right, up, forward; ``origin`` (3,) [m]; ``pixel``
    the pixel size at unit depth (perspective) or in metres (orthographic); image size."""

    basis: np.ndarray
    origin: np.ndarray
    pixel: float
    width: int
    height: int
    perspective: bool = True

    @classmethod
    def look_at(cls, position, target, fov: float, width: int, height: int) -> View:
        """Perspective camera at ``position`` looking at ``target``, vertical field of view
        ``fov`` [degrees]."""
        position = np.asarray(position, dtype=np.float64)
        basis = look_at_basis(np.asarray(target, dtype=np.float64) - position)
        pixel = 2.0 * math.tan(math.radians(fov) / 2.0) / height
        return cls(basis, position, pixel, int(width), int(height), True)

    @classmethod
    def orthographic(cls, direction, center, radius: float, size: int) -> View:
        """Square orthographic view along ``direction`` covering the sphere (center, radius),
        its origin on the sphere's near side."""
        basis = look_at_basis(direction)
        origin = np.asarray(center, dtype=np.float64) - 1.01 * radius * basis[2]
        return cls(basis, origin, 2.0 * radius / size, int(size), int(size), False)

    @property
    def fov(self) -> float:
        """Vertical field of view [degrees] (perspective)."""
        return math.degrees(2.0 * math.atan(0.5 * self.pixel * self.height))

    def scaled(self, factor: int) -> View:
        """The same view with ``factor`` × the pixels in each direction (supersampling)."""
        return View(self.basis, self.origin, self.pixel / factor, self.width * factor,
                    self.height * factor, self.perspective)

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (m, 2) (column, row; pixel centres at integers) and depths (m,)
        of world points (m, 3)."""
        q = (np.asarray(points, dtype=np.float64) - self.origin) @ self.basis.T
        scale = q[:, 2:3] if self.perspective else np.ones((len(q), 1))
        xy = q[:, :2] / scale / self.pixel
        col = xy[:, 0] + 0.5 * self.width - 0.5
        row = 0.5 * self.height - 0.5 - xy[:, 1]
        return np.stack([col, row], axis=1), q[:, 2]


def auto_camera(lo, hi, width: int, height: int, fov: float = 40.0,
                ground_height: float | None = None) -> View:
    """Perspective view framing the box [lo, hi] (3,) [m] (extended down to the ground, if
    given) from above and in front (+z), ``AUTO_ELEVATION`` up and ``AUTO_AZIMUTH`` round."""
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    if ground_height is not None and ground_height < lo[1]:
        lo[1] = ground_height
    center = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    half_v = math.radians(fov) / 2.0
    half_h = math.atan(math.tan(half_v) * width / height)
    el, az = math.radians(AUTO_ELEVATION), math.radians(AUTO_AZIMUTH)
    direction = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    # the nearest distance at which the box, enlarged by the margin, fills the image
    low, high = 0.0, AUTO_MARGIN * radius / math.sin(min(half_v, half_h))
    for _ in range(40):
        distance = 0.5 * (low + high)
        view = View.look_at(center + distance * direction, center, fov, width, height)
        q = (center + AUTO_MARGIN * (corners - center) - view.origin) @ view.basis.T
        inside = np.all(q[:, 2] > 0.0) and np.all(
            np.abs(q[:, 0]) <= q[:, 2] * math.tan(half_h)) and np.all(
            np.abs(q[:, 1]) <= q[:, 2] * math.tan(half_v))
        low, high = (low, distance) if inside else (distance, high)
    return View.look_at(center + high * direction, center, fov, width, height)
