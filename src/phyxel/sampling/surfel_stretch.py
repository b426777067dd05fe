"""Surfels carried to a new rest shape: sized by the stretch of the map that moves them,
split where they would grow too large (Pauly et al. 2005, §5; Fig. 10: 134k → 144k surfels).

At a re-reference (``mechanics.rereference``) each surfel's rest disc, centre P, unit normal
n, radius r, becomes a disc of the new rest shape. The map that moves it,
x(P) = P + Σ_j w_j (u_j + G_j (P − X_j)), takes the disc to (to first order) the ellipse
x(P) + r J (α t₁ + β t₂), α² + β² ≤ 1, with J = ∂x/∂P the whole derivative of the map
(``mls.embedding.point_jacobian``) and (t₁, t₂, n) orthonormal. Its semi-axes are r σ₁ ≥ r σ₂,
the singular values of J [t₁ t₂], along the images of the rest directions v₁, v₂.

* If r σ₁ ≤ SPLIT · r_b (r_b the body's largest surfel radius when it was first carried,
  that is, of its initial sampling, which varies its radii by about 5 times), the surfel
  becomes one disc of radius r max(σ₁, 1) about x(P), normal ∝ J t₁ × J t₂: it covers the
  ellipse.
* Otherwise it is split into the cells of a k₁ × k₂ grid over the ellipse's bounding
  rectangle, k_i = ⌈√2 r σ_i / r_b⌉, keeping the cells that meet the ellipse. Each cell
  gets a disc of radius √((r σ₁/k₁)² + (r σ₂/k₂)²) ≤ r_b, half its diagonal, so the discs
  cover the rectangle and so the ellipse. A cell's centre is the image x(Q) of its rest point
  Q = P + r (α v₁ + β v₂), found with Q's own embedding, and its normal the mapped tangents'
  cross product there. The first cell keeps the surfel's row; the others are appended.

Since the old discs covered the old surface and each new disc set covers the image of its old
disc, the new discs cover the new surface, and no disc grows past SPLIT · r_b.

A disc that covers its ellipse over-covers it across the stretch (by σ₁/σ₂), and that
compounds over the re-references of a drawn rod, so the limit is on the largest initial
radius, not the typical one: split at 1.5 times the mean initial radius, the bubble gum went
from 8k to 30k surfels by its 12th frame (about twice its area); at 1.5 times the largest,
only the few discs that would grow past it split. Without any split, single discs grew to
6.7 times the mean radius (a splat standing out from the surface where the rod leaves a
grip).

Why J and not F = I + Σ_j w_j G_j (what the splats use between re-references): where the
nodes' first-order expansions disagree, at the kink where a drawn rod leaves a rigid grip,
neighbouring surfels spread further apart than F says (by up to 8% at the 99th percentile per
re-reference in ``scenes/bubble_gum.toml``). Sized by F, the discs fell a little short there
at every re-reference, and the shortfalls compounded into holes by the seventh frame.
"""

from __future__ import annotations

import numpy as np

from phyxel.mls.embedding import build_embedding, deform, point_jacobian

__all__ = ["carry_surfels", "SPLIT"]

SPLIT = 1.5
"""A carried surfel whose mapped semi-axis exceeds this many times its body's largest initial
surfel radius is split (see the module docstring)."""


def _tangents(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normal, t1)


def _mapped_normal(J: np.ndarray, t1: np.ndarray, t2: np.ndarray,
                   fallback: np.ndarray) -> np.ndarray:
    """Unit normals of the mapped surface, J t₁ × J t₂ (= det J · J⁻ᵀ n, n = t₁ × t₂)."""
    n = np.cross(np.einsum("kab,kb->ka", J, t1), np.einsum("kab,kb->ka", J, t2))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), fallback)


def _limits(world) -> np.ndarray:
    """(bodies,) the radius past which a carried surfel of each body is split: SPLIT times
    the largest radius of its surfels when it was first carried (the initial sampling's,
    ``world.surfel_limit``; bodies never carried have inf)."""
    surfels = world.surfels
    limits = getattr(world, "surfel_limit", None)
    if limits is None:
        limits = world.surfel_limit = np.full(len(world.model.bodies), np.inf)
    for b in np.unique(surfels.body):
        if not np.isfinite(limits[b]):
            limits[b] = SPLIT * float(surfels.radius[surfels.body == b].max())
    return limits


def carry_surfels(world, rows: np.ndarray, gradient: np.ndarray) -> dict[str, np.ndarray]:
    """The surfels ``rows`` of the world, carried by the current field (node displacements and
    gradients ``gradient`` (n, 3, 3), before the nodes move) to the current shape, as the
    surfel columns of the new rest shape (see the module docstring): ``row`` (the surfel each
    new disc replaces, -1 for an appended one), ``rest_position``, ``rest_normal``,
    ``radius``, ``sheet``, ``kind``, ``body``."""
    nodes, surfels = world.nodes, world.surfels
    X, h, u = nodes.rest_position, nodes.support_radius, nodes.displacement
    P = surfels.rest_position[rows]
    normal = surfels.rest_normal[rows]
    radius = surfels.radius[rows]
    x, _ = deform(world.embedding, surfels.rest_position, surfels.rest_normal, X, u, gradient)
    J = point_jacobian(world.embedding, surfels.rest_position, X, h, u, gradient)[rows]
    x = x[rows]
    t1, t2 = _tangents(normal)
    tangent = np.einsum("kab,kbc->kac", J, np.stack([t1, t2], axis=2))
    _, sigma, vt = np.linalg.svd(tangent, full_matrices=False)
    limit = _limits(world)[surfels.body[rows]]
    whole = radius * sigma[:, 0] <= limit
    # cells of half-sides r σ_i / k_i ≤ R / √2 have discs of radius ≤ R = limit / SPLIT
    cell = limit / (SPLIT * np.sqrt(2.0))
    k1 = np.where(whole, 1, np.ceil(radius * sigma[:, 0] / cell)).astype(np.int64)
    k2 = np.where(whole, 1, np.ceil(radius * sigma[:, 1] / cell)).astype(np.int64)
    out = {
        "row": rows.astype(np.int64),
        "rest_position": x,
        "rest_normal": _mapped_normal(J, t1, t2, normal),
        "radius": radius * np.maximum(sigma[:, 0], 1.0),
        "sheet": surfels.sheet[rows].copy(),
        "kind": surfels.kind[rows].copy(),
        "body": surfels.body[rows].copy(),
    }
    split = np.flatnonzero(~whole)
    if len(split) == 0:
        return out
    # the grid cells of each split surfel that meet its ellipse, in the ellipse's unit disc
    owner, alpha, beta = [], [], []
    for s in split:
        a = (2.0 * np.arange(k1[s]) - k1[s] + 1.0) / k1[s]
        b = (2.0 * np.arange(k2[s]) - k2[s] + 1.0) / k2[s]
        A, B = np.meshgrid(a, b, indexing="ij")
        gap_a = np.maximum(np.abs(A) - 1.0 / k1[s], 0.0)
        gap_b = np.maximum(np.abs(B) - 1.0 / k2[s], 0.0)
        keep = gap_a ** 2 + gap_b ** 2 < 1.0
        owner.append(np.full(int(keep.sum()), s))
        alpha.append(A[keep])
        beta.append(B[keep])
    owner = np.concatenate(owner)
    alpha, beta = np.concatenate(alpha), np.concatenate(beta)
    # rest directions of the ellipse's axes: [t1 t2] v_i
    v1 = t1[owner] * vt[owner, 0, 0, None] + t2[owner] * vt[owner, 0, 1, None]
    v2 = t1[owner] * vt[owner, 1, 0, None] + t2[owner] * vt[owner, 1, 1, None]
    Q = P[owner] + radius[owner, None] * (alpha[:, None] * v1 + beta[:, None] * v2)
    body = surfels.body[rows][owner]
    embedding = build_embedding(Q, body, X, h, nodes.body, tree=world.rest_tree)
    q, _ = deform(embedding, Q, normal[owner], X, u, gradient)
    Jq = point_jacobian(embedding, Q, X, h, u, gradient)
    child_normal = _mapped_normal(Jq, t1[owner], t2[owner], out["rest_normal"][owner])
    child_radius = radius[owner] * np.hypot(sigma[owner, 0] / k1[owner],
                                            sigma[owner, 1] / k2[owner])
    first = np.ones(len(owner), bool)
    first[1:] = owner[1:] != owner[:-1]
    # the first cell of each split surfel takes its row, the others are appended
    out["rest_position"][owner[first]] = q[first]
    out["rest_normal"][owner[first]] = child_normal[first]
    out["radius"][owner[first]] = child_radius[first]
    more = ~first
    out["row"] = np.concatenate([out["row"], np.full(int(more.sum()), -1)])
    out["rest_position"] = np.concatenate([out["rest_position"], q[more]])
    out["rest_normal"] = np.concatenate([out["rest_normal"], child_normal[more]])
    out["radius"] = np.concatenate([out["radius"], child_radius[more]])
    for key in ("sheet", "kind", "body"):
        out[key] = np.concatenate([out[key], out[key][owner[more]]])
    return out
