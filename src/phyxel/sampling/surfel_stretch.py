"""Surfels carried to a new rest shape, sized by the stretch of the map that moves them
(Pauly et al. 2005, §5: re-referencing highly plastic bodies).

At a re-reference (``mechanics.rereference``) each surfel's rest disc, centre P, unit normal
n, radius r, becomes a disc of the new rest shape. The map that moves it,
x(P) = P + Σ_j w_j (u_j + G_j (P − X_j)), takes the disc to (to first order) the ellipse
x(P) + r J (α t₁ + β t₂), α² + β² ≤ 1, with J = ∂x/∂P the whole derivative of the map
(``mls.embedding.point_jacobian``) and (t₁, t₂, n) orthonormal. Its semi-axes are r σ₁ ≥ r σ₂,
the singular values of J [t₁ t₂]. The surfel becomes the disc of radius r max(σ₁, 1) about
x(P), normal ∝ J t₁ × J t₂: it covers the ellipse, so, since the old discs covered the old
surface, the new discs cover the new surface.

Why J and not F = I + Σ_j w_j G_j (what the splats use between re-references): where the
nodes' first-order expansions disagree, at the kink where a drawn rod leaves a rigid grip,
neighbouring surfels spread further apart than F says (by up to 8% at the 99th percentile per
re-reference in ``scenes/bubble_gum.toml``). Sized by F, the discs fell a little short there
at every re-reference, and the shortfalls compounded into holes by the seventh frame.

Two bounds (measured on the gum; see BENCHMARKS.md):

* σ is taken as at most CAP times F's stretch. At the fringe of the supports (a surfel
  that only a few far nodes reach) and next to a grip's prescribed nodes, the weight
  gradients make J's stretch 20 to 170 times F's in a few surfels of a rod drawn at 0.8 m/s.
* A radius grows to at most CLAMP times the 90th percentile of its body's initial radii
  (never shrinks below what it was). A disc that covers its ellipse over-covers it across the
  stretch (by σ₁/σ₂), and that compounds over the tens of re-references of a drawn rod: a
  few discs grew to 6.7 times the mean radius, one standing out from the surface where the
  rod leaves a grip. The clamp keeps the surface closed on the gum through frame 13 at 4
  (at 3 one of 32k witness points is open at frame 13, at 2 thirteen at frame 12).

Not done: new surfels where the surface stretches (the paper's 134k → 144k). Splitting a
disc that grew past a bound into a grid of smaller discs covering its ellipse was tried:
the over-coverage of circles covering ellipses compounds at every split, and the gum went
from 8k to 81k surfels by its 12th frame (split at 1.5 times the 90th percentile). Doing it
without that needs each surfel's anisotropic rest ellipse as state.
"""

from __future__ import annotations

import numpy as np

from phyxel.mls.embedding import deform, point_gradient, point_jacobian

__all__ = ["carry_surfels", "CAP", "CLAMP"]

CAP = 1.25
"""A carried surfel's stretch is taken as at most this many times F's (module docstring)."""

CLAMP = 4.0
"""A carried surfel's radius grows to at most this many times the 90th percentile of its
body's initial surfel radii (module docstring)."""


def _tangents(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normal, t1)


def _largest_stretch(tangent: np.ndarray) -> np.ndarray:
    """(k,) the largest singular value of each 3 × 2 matrix [a b]: the root of the larger
    eigenvalue of its 2 × 2 Gram matrix, in closed form (numpy's batched SVD was most of a
    re-reference's surfel cost)."""
    a, b = tangent[:, :, 0], tangent[:, :, 1]
    aa = np.einsum("ka,ka->k", a, a)
    bb = np.einsum("ka,ka->k", b, b)
    ab = np.einsum("ka,ka->k", a, b)
    half = 0.5 * (aa + bb)
    return np.sqrt(half + np.sqrt(np.maximum(0.25 * (aa - bb) ** 2 + ab * ab, 0.0)))


def _largest_radius(world) -> np.ndarray:
    """(bodies,) the largest radius a carried surfel of each body grows to: CLAMP times the
    90th percentile of its surfels' radii when it was first carried (its initial sampling;
    kept in ``world.surfel_limit``)."""
    surfels = world.surfels
    limits = getattr(world, "surfel_limit", None)
    if limits is None:
        limits = world.surfel_limit = np.full(len(world.model.bodies), np.inf)
    for b in np.unique(surfels.body):
        if not np.isfinite(limits[b]):
            limits[b] = CLAMP * float(np.percentile(surfels.radius[surfels.body == b], 90))
    return limits


def carry_surfels(world, rows: np.ndarray,
                  gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surfels ``rows`` carried by the current field (node displacements and gradients
    ``gradient`` (n, 3, 3), before the nodes move) to the current shape: their new rest
    positions (k, 3), unit normals (k, 3) and radii (k,) (see the module docstring)."""
    nodes, surfels = world.nodes, world.surfels
    X, h, u = nodes.rest_position, nodes.support_radius, nodes.displacement
    normal = surfels.rest_normal[rows]
    radius = surfels.radius[rows]
    x, _ = deform(world.embedding, surfels.rest_position, surfels.rest_normal, X, u, gradient)
    J = point_jacobian(world.embedding, surfels.rest_position, X, h, u, gradient)[rows]
    F = point_gradient(world.embedding, gradient)[rows]
    t1, t2 = _tangents(normal)
    frame = np.stack([t1, t2], axis=2)
    tangent = np.einsum("kab,kbc->kac", J, frame)
    stretch = _largest_stretch(tangent)
    bound = CAP * _largest_stretch(np.einsum("kab,kbc->kac", F, frame))
    stretch = np.minimum(stretch, bound)
    largest = _largest_radius(world)[surfels.body[rows]]
    new_radius = np.minimum(radius * np.maximum(stretch, 1.0), np.maximum(radius, largest))
    n = np.cross(tangent[:, :, 0], tangent[:, :, 1])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    new_normal = np.where(length > 0, n / np.where(length > 0, length, 1.0), normal)
    return x[rows], new_normal, new_radius
