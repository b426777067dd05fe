"""The built-in splat renderer: elliptical, crease-clipped surfels to a shaded image.

Per frame (all in :mod:`phyxel.render._kernels`):

1. **setup**: every splat to camera space, with its dual axes and pixel bounding box; splats
   facing away are culled;
2. **binning** into 32 × 32 pixel tiles (splat order kept, so the result is deterministic);
3. **visibility splatting**, two passes per tile: the nearest ray–splat hit per pixel, then the
   weighted sum of every splat of its sheet hit within a depth tolerance of it (sheets meet at
   sharp creases and do not blend; Pfister et al. 2000,
   Zwicker et al. 2001, "Surface splatting"; exact ray–ellipse hits as in Botsch et al. 2005);
4. **bump mapping** of fracture pixels by the gradient of 3D noise at their rest-space point;
5. **deferred shading**: Blinn–Phong, hemispherical ambient light, ground plane, shadows from
   orthographic shadow maps of the splats (only splats facing away from the light are drawn
   into them, which keeps lit faces free of shadow acne), supersampling.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numba
import numpy as np

from phyxel.render import _kernels
from phyxel.render.camera import View
from phyxel.render.splat_frame import SplatFrame

__all__ = ["Light", "Ground", "Look", "RenderBuffers", "SplatBuffers", "ground_fade",
           "splat_buffers", "render_splats", "to_srgb8"]

TILE = 32
"""Tile edge [pixels] of the parallel splatting pass."""

NOISE_OCTAVES = 3

_PERMUTATION = np.random.default_rng(2005).permutation(256).astype(np.int64)
PERMUTATION = np.concatenate([_PERMUTATION, _PERMUTATION])
"""Fixed permutation of Perlin's noise (the look does not depend on the scene's seed)."""


@dataclass(frozen=True)
class Light:
    """A directional light: ``direction`` (3,) unit, pointing towards the light; linear RGB
    ``color`` (3,) (intensity included); ``shadows`` casts shadows from a shadow map."""

    direction: np.ndarray
    color: np.ndarray
    shadows: bool = True


@dataclass(frozen=True)
class Ground:
    """An infinite ground plane through ``point`` (3,) with unit ``normal`` (3,), linear RGB
    ``color`` (3,); ``fade`` (6,): the centre (3) of its fade into the background, the radii
    where the fade starts and ends, and the checker size [m] (None: from each frame's bounds;
    an animation fixes it, see :func:`ground_fade`, or the ground swims as the bodies move)."""

    point: np.ndarray
    normal: np.ndarray
    color: np.ndarray = field(default_factory=lambda: np.array([0.62, 0.62, 0.6]))
    fade: np.ndarray | None = None


@dataclass(frozen=True)
class Look:
    """Image and surface options of the renderer (linear RGB colours)."""

    background: tuple[float, float, float] = (1.0, 1.0, 1.0)
    supersampling: int = 2
    bump_amplitude: float = 0.5
    bump_scale: float = 0.01
    depth_tolerance: float = 1.0
    shadow_map_size: int = 2048
    ambient_sky: tuple[float, float, float] = (0.26, 0.27, 0.30)
    ambient_ground: tuple[float, float, float] = (0.12, 0.11, 0.10)
    boundary_specular: float = 0.25
    boundary_shininess: float = 40.0
    fracture_specular: float = 0.03
    fracture_shininess: float = 6.0
    fracture_lighten: float = 0.35
    checker: float = 0.03


RECORDS = 1 << 15
"""Hits a splatting worker records per tile for the second pass to replay (1.3 MB each); a
tile with more is intersected again."""


class SplatBuffers:
    """The arrays of one splatting target (a camera, a shadow map), kept from frame to frame.

    Fresh memory costs more than it seems: the OS maps it one page fault at a time on first
    touch, and for a 1280 × 720 × 11 accumulation buffer that was more than splatting 100k
    surfels. Kept buffers are reused when the sizes match (the per-splat ones grow). A pass
    writes the tiles its splats touch; of the others, only those the last pass wrote are
    reset (depth to inf, the accumulation buffer to zero). The arrays :func:`splat_buffers`
    returns with ``buffers`` are overwritten by its next call with them.
    """

    def __init__(self):
        self._table = np.empty((0, _kernels.S_COLS))
        self._box = np.empty((0, 4), np.int64)
        self._items = np.empty(0, np.int64)
        self._depth = np.empty((0, 0))
        self._accum = np.zeros((0, 0, 11))
        self._records = (np.empty((0, 0, 2), np.int64), np.empty((0, 0, 3)))
        # per tile: did the last pass into _depth / _accum write it (None: not known)
        self._depth_tiles: np.ndarray | None = None
        self._accum_tiles: np.ndarray | None = None

    def per_splat(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Setup table (k, S_COLS) and boxes (k, 4) (contents undefined)."""
        if len(self._table) < k:
            self._table = np.empty((k + k // 4, _kernels.S_COLS))
            self._box = np.empty((k + k // 4, 4), np.int64)
        return self._table[:k], self._box[:k]

    def tile_items(self, n: int) -> np.ndarray:
        if len(self._items) < n:
            self._items = np.empty(n + n // 4, np.int64)
        return self._items[:n]

    def records(self, workers: int, size: int) -> tuple[np.ndarray, np.ndarray]:
        """Hit records (workers, size, 2) int64 and (workers, size, 3) float64."""
        if self._records[0].shape != (workers, size, 2):
            self._records = (np.empty((workers, size, 2), np.int64),
                             np.empty((workers, size, 3)))
        return self._records

    def depth(self, height: int, width: int, drawn: np.ndarray) -> np.ndarray:
        """(H, W), inf outside the tiles with ``drawn`` (which the pass will write)."""
        if self._depth.shape != (height, width):
            self._depth = np.empty((height, width))
            self._depth_tiles = None
        stale = ~drawn if self._depth_tiles is None else self._depth_tiles & ~drawn
        _kernels.fill_depth(stale, TILE, -(-width // TILE), width, height, self._depth)
        self._depth_tiles = drawn
        return self._depth

    def accum(self, height: int, width: int, drawn: np.ndarray) -> np.ndarray:
        """(H, W, 11), zero outside the tiles with ``drawn`` (which the pass will write)."""
        if self._accum.shape != (height, width, 11):
            self._accum = np.zeros((height, width, 11))
            self._accum_tiles = None
        elif self._accum_tiles is not None:
            _kernels.clear_tiles(self._accum_tiles & ~drawn, TILE, -(-width // TILE), width,
                                 height, self._accum)
        self._accum_tiles = drawn
        return self._accum


def splat_buffers(frame: SplatFrame, albedo: np.ndarray, view: View, depth_only: bool = False,
                  cull: int = 1, depth_tolerance: float = 1.0,
                  buffers: SplatBuffers | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Visibility splatting of ``frame`` into ``view``: depth (H, W) float64 (inf where
    empty) and the accumulation buffer (H, W, 11) (see :func:`_kernels.splat_tiles`).

    albedo : (k, 3) float64 linear RGB per splat; cull : 1 front faces, −1 back faces, 0 all
    buffers : arrays kept from an earlier call (see :class:`SplatBuffers`); None: new ones
    """
    k = frame.count
    width, height = view.width, view.height
    if buffers is None:
        table = np.empty((k, _kernels.S_COLS))
        box = np.empty((k, 4), np.int64)
    else:
        table, box = buffers.per_splat(k)
    extent = _kernels.max_norm(frame.axis_u)
    near = 1e-6 * max(extent, 1e-9)
    _kernels.setup_splats(frame.position, frame.normal, frame.axis_u, frame.axis_v,
                          np.ascontiguousarray(frame.clip, np.float64), view.basis,
                          view.origin, view.pixel, int(view.perspective), width, height, near,
                          depth_tolerance, cull, table, box)
    tiles_x = -(-width // TILE)
    tiles_y = -(-height // TILE)
    count = np.empty(tiles_x * tiles_y, np.int64)
    cost = np.empty(tiles_x * tiles_y, np.int64)
    _kernels.count_tiles(box, TILE, tiles_x, count, cost)
    offsets = np.zeros(len(count) + 1, np.int64)
    np.cumsum(count, out=offsets[1:])
    items = np.empty(offsets[-1], np.int64) if buffers is None else buffers.tile_items(
        int(offsets[-1]))
    _kernels.fill_tiles(box, TILE, tiles_x, offsets, items)
    drawn = count > 0
    order = np.argsort(-cost, kind="stable")[:int(drawn.sum())]
    workers = max(1, min(numba.get_num_threads(), len(order)))
    # the kernel writes the tiles it splats only: of the others, a new buffer needs depth
    # inf (a new zeroed accumulation buffer is zero), a kept one what the last pass wrote
    if buffers is None:
        depth = np.empty((height, width))
        _kernels.fill_depth(~drawn, TILE, tiles_x, width, height, depth)
        accum = np.empty((0, 0, 11)) if depth_only else np.zeros((height, width, 11))
        records = (np.empty((workers, 0 if depth_only else RECORDS, 2), np.int64),
                   np.empty((workers, 0 if depth_only else RECORDS, 3)))
    else:
        depth = buffers.depth(height, width, drawn)
        accum = np.empty((0, 0, 11)) if depth_only else buffers.accum(height, width, drawn)
        records = buffers.records(workers, 0 if depth_only else RECORDS)
    _kernels.splat_tiles(table, box, offsets, items, order, TILE, tiles_x, width, height,
                         view.pixel, int(view.perspective), depth_only, frame.normal, albedo,
                         frame.kind, frame.rest_position, frame.rest_axis_u,
                         frame.rest_axis_v, np.ascontiguousarray(frame.sheet, np.int32), depth,
                         accum, records[0], records[1])
    return depth, accum


def _bump(accum: np.ndarray, depth: np.ndarray, look: Look) -> None:
    """Perturb the normals of fracture pixels by noise slopes (in place): the height field
    h = A s · fbm(R / s) at the rest point R (A = bump_amplitude, s = bump_scale) tilts the
    normal by −∇h projected on the tangent plane, so A is the typical slope. Only the pixels
    a splat covers (finite ``depth``) are read."""
    if look.bump_amplitude <= 0.0:
        return
    flat = accum.reshape(-1, accum.shape[-1])
    covered = np.flatnonzero(depth.ravel() < np.inf)
    cells = flat[covered]
    rough = (cells[:, 7] > 0.0) & (cells[:, 0] > 0.0)
    if not rough.any():
        return
    rows = covered[rough]
    cells = cells[rough]
    w = cells[:, 0:1]
    frac = cells[:, 7:8] / w
    rest = np.ascontiguousarray(cells[:, 8:11] / w / look.bump_scale)
    gradient = np.empty_like(rest)
    _kernels.fbm_gradient(PERMUTATION, rest, NOISE_OCTAVES, 0.05, gradient)
    n = cells[:, 1:4]
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    tangential = gradient - np.sum(gradient * n, axis=1, keepdims=True) * n
    bumped = n - look.bump_amplitude * frac * tangential
    bumped /= np.maximum(np.linalg.norm(bumped, axis=1, keepdims=True), 1e-300)
    cells[:, 1:4] = bumped * w
    flat[rows] = cells


def _bounding_sphere(frame: SplatFrame) -> tuple[np.ndarray, float]:
    lo, hi = frame.position.min(axis=0), frame.position.max(axis=0)
    center = 0.5 * (lo + hi)
    extent = float(np.sqrt(np.einsum("ka,ka->k", frame.axis_u, frame.axis_u).max()
                           + np.einsum("ka,ka->k", frame.axis_v, frame.axis_v).max()))
    return center, 0.5 * float(np.linalg.norm(hi - lo)) + extent


def _nice(length: float) -> float:
    """A round length (1, 2 or 5 × 10^n) near ``length``."""
    power = 10.0 ** math.floor(math.log10(length))
    for step in (1.0, 2.0, 5.0, 10.0):
        if step * power >= length:
            return step * power
    return 10.0 * power


def ground_fade(frame: SplatFrame, ground: Ground) -> np.ndarray:
    """(6,) the ground's fade for ``frame``: centred under its bounding sphere, fading from 2
    to 6 radii, checkers of a round length near half a radius."""
    center, radius = _bounding_sphere(frame) if frame.count else (np.zeros(3), 1.0)
    n = np.asarray(ground.normal, np.float64)
    foot = center - float((center - ground.point) @ n) * n
    return np.concatenate([foot, [2.0 * radius, 6.0 * radius, _nice(0.5 * radius)]])


class RenderBuffers:
    """What :func:`render_splats` keeps from frame to frame: the splatting buffers of the
    camera and of each shadow map, and the supersampled image (see :class:`SplatBuffers`)."""

    def __init__(self):
        self.camera = SplatBuffers()
        self.shadows: list[SplatBuffers] = []
        self._image = np.empty((0, 0, 3))

    def shadow(self, index: int) -> SplatBuffers:
        while len(self.shadows) <= index:
            self.shadows.append(SplatBuffers())
        return self.shadows[index]

    def image(self, height: int, width: int) -> np.ndarray:
        if self._image.shape != (height, width, 3):
            self._image = np.empty((height, width, 3))
        return self._image


_PER_THREAD = threading.local()


def _thread_buffers() -> RenderBuffers:
    if not hasattr(_PER_THREAD, "buffers"):
        _PER_THREAD.buffers = RenderBuffers()
    return _PER_THREAD.buffers


def render_splats(frame: SplatFrame, albedo: np.ndarray, view: View, lights: list[Light],
                  ground: Ground | None, look: Look = Look(),
                  buffers: RenderBuffers | None = None) -> np.ndarray:
    """A shaded image (H, W, 3) float64 linear RGB of the splats, seen by ``view`` (a new
    array). ``buffers``: kept from frame to frame; None: this thread's own."""
    buffers = buffers or _thread_buffers()
    ss = max(1, int(look.supersampling))
    big = view.scaled(ss) if ss > 1 else view
    albedo = np.ascontiguousarray(albedo, np.float64)
    if frame.count:
        depth, accum = splat_buffers(frame, albedo, big, depth_tolerance=look.depth_tolerance,
                                     buffers=buffers.camera)
        _bump(accum, depth, look)
        center, radius = _bounding_sphere(frame)
    else:
        depth = np.full((big.height, big.width), np.inf)
        accum = np.zeros((big.height, big.width, 11))
        center, radius = np.zeros(3), 1.0
    maps, map_basis, map_origin, map_pixel, map_bias, light_map = [], [], [], [], [], []
    for light in lights:
        index = -1
        if light.shadows and frame.count:
            shadow_view = View.orthographic(-np.asarray(light.direction), center, radius,
                                            look.shadow_map_size)
            shadow_depth, _ = splat_buffers(frame, albedo, shadow_view, depth_only=True, cull=-1,
                                            buffers=buffers.shadow(len(maps)))
            index = len(maps)
            maps.append(shadow_depth)
            map_basis.append(shadow_view.basis)
            map_origin.append(shadow_view.origin)
            map_pixel.append(shadow_view.pixel)
            map_bias.append(1.5 * shadow_view.pixel)
        light_map.append(index)
    if not maps:
        maps, map_basis = [np.zeros((1, 1))], [np.eye(3)]
        map_origin, map_pixel, map_bias = [np.zeros(3)], [1.0], [0.0]
    if ground is not None:
        ground_row = np.concatenate([ground.point, ground.normal, [1.0]])
        ground_color = np.asarray(ground.color, np.float64)
        fade = ground.fade if ground.fade is not None else ground_fade(frame, ground)
    else:
        ground_row = np.zeros(7)
        ground_color = np.zeros(3)
        fade = np.array([0.0, 0.0, 0.0, 1.0, 2.0, 1.0])
    image = buffers.image(big.height, big.width) if ss > 1 else np.empty(
        (big.height, big.width, 3))
    surface = np.array([look.boundary_specular, look.boundary_shininess, look.fracture_specular,
                        look.fracture_shininess, look.fracture_lighten, look.checker])
    _kernels.shade(
        depth, accum, big.basis, big.origin, big.pixel, big.width, big.height,
        np.asarray(look.background, np.float64), ground_row, ground_color, fade,
        np.array([light.direction for light in lights], np.float64).reshape(-1, 3),
        np.array([light.color for light in lights], np.float64).reshape(-1, 3),
        np.array(light_map, np.int64), maps[0][None] if len(maps) == 1 else np.stack(maps),
        np.stack(map_basis),
        np.stack(map_origin), np.array(map_pixel), np.array(map_bias),
        np.concatenate([look.ambient_sky, look.ambient_ground]).astype(np.float64), surface,
        image)
    if ss == 1:
        return image
    small = np.empty((view.height, view.width, 3))
    _kernels.downsample(image, ss, small)
    return small


def to_srgb8(image: np.ndarray) -> np.ndarray:
    """Linear RGB (H, W, 3) float to 8-bit sRGB (IEC 61966-2-1 transfer curve)."""
    c = np.clip(image, 0.0, 1.0)
    encoded = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return np.round(encoded * 255.0).astype(np.uint8)
