"""Surfels as elliptical splats: tangent axes in rest and world space, crease clip lines.

A surfel with rest centre P, unit rest normal n and radius r is the disc
``{P + a T_u + b T_v : a² + b² ≤ 1}`` with rest axes ``T_u = r e_1``, ``T_v = r e_2``
(``e_1, e_2, n`` orthonormal, :func:`tangent_axes`). The deformation field maps it, to first
order, to the ellipse ``{x + a U + b V}`` with ``U = F T_u`` and ``V = F T_v`` (F the
deformation gradient at the surfel, Müller et al. 2004, §5), so splats stretch and shear with
the material. Because the map is affine, the crease clip lines ``α a + β b ≤ γ``
(:mod:`phyxel.render.creases`) are the same in rest and world space: they are computed once
from the rest surfels and stored with every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.render.creases import crease_clip_lines

__all__ = ["SplatFrame", "tangent_axes", "splat_frame", "CreaseCache"]


def tangent_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents e_1, e_2 (k, 3) with (e_1, e_2, n) a right-handed orthonormal frame, for
    unit normals (k, 3); branch-free and continuous except across n_z = 0 (Duff et al. 2017,
    "Building an Orthonormal Basis, Revisited", JCGT 6(1))."""
    n = np.asarray(normal, dtype=np.float64)
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    sign = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    e1 = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=1)
    e2 = np.stack([b, sign + y * y * a, -y], axis=1)
    return e1, e2


@dataclass
class SplatFrame:
    """One frame of surfels as splats (k of them).

    position : (k, 3) float64, world centres [m]; normal : (k, 3) float64, world unit normals
    axis_u, axis_v : (k, 3) float64, world elliptical axes U, V [m] (the disc is a² + b² ≤ 1)
    rest_position : (k, 3) float64 [m]; rest_axis_u, rest_axis_v : (k, 3) float64 [m]
    clip : (k, 2, 3) float64, crease lines (α, β, γ): keep α a + β b ≤ γ; unused (0, 0, 1)
    radius : (k,) float64, sampling radius [m]; sheet : (k,) int32; kind : (k,) int8
    """

    position: np.ndarray
    normal: np.ndarray
    axis_u: np.ndarray
    axis_v: np.ndarray
    rest_position: np.ndarray
    rest_axis_u: np.ndarray
    rest_axis_v: np.ndarray
    clip: np.ndarray
    radius: np.ndarray
    sheet: np.ndarray
    kind: np.ndarray

    @property
    def count(self) -> int:
        return int(self.position.shape[0])

    @classmethod
    def undeformed(cls, position, normal, radius, sheet=None, kind=None,
                   creases: dict[int, tuple[int, ...]] | None = None) -> SplatFrame:
        """Splats of surfels at rest (world = rest), e.g. synthetic clouds in tests; with
        ``creases`` (sheet -> sheets it creases with) the crease lines are computed."""
        position = np.ascontiguousarray(position, dtype=np.float64)
        normal = np.ascontiguousarray(normal, dtype=np.float64)
        k = len(position)
        radius = np.broadcast_to(np.asarray(radius, np.float64), (k,)).copy()
        sheet = np.zeros(k, np.int32) if sheet is None else np.asarray(sheet, np.int32)
        kind = np.zeros(k, np.int8) if kind is None else np.asarray(kind, np.int8)
        scale, clip = crease_clip_lines(position, normal, radius, sheet, creases or {}, kind)
        e1, e2 = tangent_axes(normal)
        u = e1 * (radius * scale)[:, None]
        v = e2 * (radius * scale)[:, None]
        return cls(position, normal, u, v, position, u, v, clip, radius, sheet, kind)


class CreaseCache:
    """Crease lines and radius scales of a simulation's rest surfels, recomputed only when the
    surfels or sheets change (they live in rest space: Pauly et al. 2005, §5)."""

    def __init__(self):
        self._key = None
        self._value = None

    def get(self, rest_position, rest_normal, radius, sheet, sheets, kind=None):
        creases = {s.index: tuple(s.creases) for s in sheets}
        key = (len(radius), hash(tuple(sorted(creases.items()))),
               float(np.sum(rest_position)) if len(radius) else 0.0)
        if key != self._key:
            self._value = crease_clip_lines(rest_position, rest_normal, radius, sheet, creases,
                                            kind)
            self._key = key
        return self._value


def splat_frame(sim, cache: CreaseCache | None = None) -> SplatFrame:
    """The current surfels of a :class:`~phyxel.Simulation` as splats."""
    surfels = sim.surfels
    position, normal = surfels.deformed()
    F = surfels.deformation_gradient()
    rest_position, rest_normal = surfels.rest_position, surfels.rest_normal
    radius, sheet = surfels.radius, surfels.sheet
    cache = cache or CreaseCache()
    scale, clip = cache.get(rest_position, rest_normal, radius, sheet, sim.sheets, surfels.kind)
    e1, e2 = tangent_axes(rest_normal)
    rest_u = e1 * (radius * scale)[:, None]
    rest_v = e2 * (radius * scale)[:, None]
    return SplatFrame(
        position=position, normal=normal,
        axis_u=np.einsum("kab,kb->ka", F, rest_u), axis_v=np.einsum("kab,kb->ka", F, rest_v),
        rest_position=np.array(rest_position), rest_axis_u=rest_u, rest_axis_v=rest_v,
        clip=clip, radius=np.array(radius), sheet=np.array(sheet), kind=np.array(surfels.kind),
    )

