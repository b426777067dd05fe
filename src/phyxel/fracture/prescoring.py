"""Pre-scoring (Molino et al. 2004, "A virtual node algorithm for changing mesh topology
during simulation": the stress is modified near an embedded level set so that cracks
follow it; Pauly et al. 2005, §5 "Control").

For a level set φ = 0 with unit normal n = ∇φ, we amplify the normal stress across it in
a band of half-width w:

    S' = S + g(φ) max(nᵀ S n, 0) n nᵀ,   g(φ) = k ω(|φ| / w),

ω the MLS weight kernel (1 at 0, 0 beyond w, smooth) and k the scene's ``strength``. On the
level set the tensile traction across it is (1 + k) times larger: cracks start there first
(λ_max grows), their plane turns towards the level set (v tilts towards n) and fronts that
cross the band are steered along it. Compression is left alone (the max). Only the stress
the fracture stage reads is modified, never the one that makes the forces.

The band weight g and the normal n are per-node state (``Nodes.score_gain``,
``Nodes.score_normal``), computed once at build time from the rest positions.
"""

from __future__ import annotations

import numpy as np

from phyxel.geometry import make_shape
from phyxel.mls.weights import weight

__all__ = ["level_set", "score_nodes", "scored_stress"]


def level_set(spec, base_dir, local: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """φ (m,) [m] and unit ∇φ (m, 3) of a pre-scoring spec at body-coordinate points."""
    if spec.kind == "plane":
        n = np.asarray(spec.normal, float)
        return (local - np.asarray(spec.point)) @ n, np.repeat(n[None], len(local), axis=0)
    if spec.kind == "sphere":
        offset = local - np.asarray(spec.center)
        r = np.linalg.norm(offset, axis=1)
        n = np.divide(offset, r[:, None], out=np.zeros_like(offset), where=r[:, None] > 0)
        return r - spec.radius, n
    shape = make_shape(spec.model_copy(update={"path": str(spec.resolved_path(base_dir))}))
    x = local - np.asarray(spec.position, float)
    phi = shape.signed_distance(x)
    grad = np.empty_like(x)
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = step
        grad[:, axis] = shape.signed_distance(x + e) - shape.signed_distance(x - e)
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    return phi, np.divide(grad, norm, out=np.zeros_like(grad), where=norm > 0)


def score_nodes(specs, base_dir, local: np.ndarray, rotation: np.ndarray,
                step: float) -> tuple[np.ndarray, np.ndarray]:
    """Band weight g (m,) and rest-space unit normal n (m, 3) at body-coordinate points
    (m, 3) for a body's level sets; where several bands overlap the strongest wins."""
    gain = np.zeros(len(local))
    normal = np.zeros((len(local), 3))
    for spec in specs:
        phi, n = level_set(spec, base_dir, local, step)
        g = spec.strength * weight(np.abs(phi) / spec.width)
        better = g > gain
        gain[better] = g[better]
        normal[better] = n[better] @ rotation.T
    return gain, normal


def scored_stress(stress: np.ndarray, gain: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """S' = S + g max(nᵀSn, 0) n nᵀ for stresses (n, 6) in Voigt order xx yy zz yz xz xy;
    a new array (rows with g = 0 are copied unchanged)."""
    out = np.array(stress, float)
    rows = np.flatnonzero(gain > 0)
    if len(rows) == 0:
        return out
    s, n = out[rows], normal[rows]
    nn = np.stack([n[:, 0] ** 2, n[:, 1] ** 2, n[:, 2] ** 2, n[:, 1] * n[:, 2],
                   n[:, 0] * n[:, 2], n[:, 0] * n[:, 1]], axis=1)
    sigma_nn = (s[:, :3] * nn[:, :3]).sum(1) + 2 * (s[:, 3:] * nn[:, 3:]).sum(1)
    out[rows] = s + (gain[rows] * np.maximum(sigma_nn, 0.0))[:, None] * nn
    return out
