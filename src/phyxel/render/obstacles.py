"""Moving and static obstacles where their prescribed motion puts them at a frame: as splats
for the built-in renderer (spheres, boxes; the ground plane is drawn by the shader itself),
and as shapes (planes too) for the POV-Ray export, so renders show a projectile or a press."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.render.splat_frame import SplatFrame

__all__ = ["OBSTACLE_COLOR", "ObstacleShape", "obstacle_shapes", "obstacle_splats",
           "with_obstacles"]

OBSTACLE_COLOR = (0.35, 0.37, 0.42)
"""Linear RGB of obstacles in renders."""


def _sphere(center, radius: float, spacing: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Fibonacci-lattice surfels on a sphere, about ``spacing`` apart."""
    count = max(50, int(np.ceil(4.0 * np.pi * radius**2 / spacing**2)))
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = np.pi * (1.0 + np.sqrt(5.0)) * k
    ring = np.sqrt(1.0 - z * z)
    normal = np.stack([ring * np.cos(phi), z, ring * np.sin(phi)], axis=1)
    splat = radius * np.sqrt(4.0 / count) * 1.1
    return np.asarray(center) + radius * normal, normal, splat


def _box(center, half, spacing: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Grid surfels on the six faces of an axis-aligned box, about ``spacing`` apart."""
    points, normals = [], []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        nu = max(2, int(np.ceil(2 * half[u] / spacing)))
        nv = max(2, int(np.ceil(2 * half[v] / spacing)))
        gu = (np.arange(nu) + 0.5) / nu * 2 * half[u] - half[u]
        gv = (np.arange(nv) + 0.5) / nv * 2 * half[v] - half[v]
        U, V = np.meshgrid(gu, gv, indexing="ij")
        for sign in (-1.0, 1.0):
            p = np.zeros((U.size, 3))
            p[:, u], p[:, v], p[:, axis] = U.ravel(), V.ravel(), sign * half[axis]
            n = np.zeros_like(p)
            n[:, axis] = sign
            points.append(p)
            normals.append(n)
    return np.asarray(center) + np.concatenate(points), np.concatenate(normals), 0.75 * spacing


@dataclass(frozen=True)
class ObstacleShape:
    """One obstacle at a given time: ``kind`` "plane" (``point`` on it, unit ``normal`` into
    free space), "sphere" (``point`` the centre, ``radius``) or "box" (``point`` the centre,
    ``half`` the half edge lengths)."""

    kind: str
    point: np.ndarray
    normal: np.ndarray | None = None
    radius: float = 0.0
    half: np.ndarray | None = None


def obstacle_shapes(scene, time: float, ground: bool = True) -> list[ObstacleShape]:
    """The scene's obstacles where their prescribed motion puts them at ``time`` [s];
    without the first plane (the one the renderers draw as the ground, or not at all with
    ``render.ground = false``) if ``ground`` is False."""
    from phyxel.contact.obstacles import ObstacleSet

    geometry, _ = ObstacleSet.from_scene(scene.obstacles).at(time)
    planes = [o for o, obstacle in enumerate(scene.obstacles) if obstacle.kind == "plane"]
    shapes = []
    for o, obstacle in enumerate(scene.obstacles):
        row = geometry[o]
        if not ground and planes and o == planes[0]:
            continue
        if obstacle.kind == "plane":
            shapes.append(ObstacleShape("plane", row[:3].copy(), normal=row[3:6].copy()))
        elif obstacle.kind == "sphere":
            shapes.append(ObstacleShape("sphere", row[:3].copy(), radius=float(row[6])))
        else:
            shapes.append(ObstacleShape("box", row[:3].copy(), half=row[3:6].copy()))
    return shapes


def obstacle_splats(scene, time: float, spacing: float) -> SplatFrame | None:
    """The scene's sphere and box obstacles at ``time`` [s] as splats about ``spacing`` [m]
    apart (None if there are none)."""
    parts = []
    for shape in obstacle_shapes(scene, time):
        if shape.kind == "sphere":
            parts.append(_sphere(shape.point, shape.radius, spacing))
        elif shape.kind == "box":
            parts.append(_box(shape.point, shape.half, spacing))
    if not parts:
        return None
    position = np.concatenate([p for p, _, _ in parts])
    normal = np.concatenate([n for _, n, _ in parts])
    radius = np.concatenate([np.full(len(p), r) for p, _, r in parts])
    return SplatFrame.undeformed(position, normal, radius, sheet=np.full(len(radius), -1))


def with_obstacles(frame: SplatFrame, albedo: np.ndarray, scene, time: float
                   ) -> tuple[SplatFrame, np.ndarray]:
    """``frame`` and its ``albedo`` (k, 3) with the obstacles at ``time`` appended."""
    spacing = 2.0 * float(np.median(frame.radius)) if frame.count else 0.01
    extra = obstacle_splats(scene, time, spacing)
    if extra is None:
        return frame, albedo
    merged = SplatFrame(**{name: np.concatenate([getattr(frame, name), getattr(extra, name)])
                           for name in frame.__dataclass_fields__})
    color = np.tile(np.asarray(OBSTACLE_COLOR, float), (extra.count, 1))
    return merged, np.ascontiguousarray(np.concatenate([albedo, color]))
