"""Transparency weights: how crack surfaces cut the coupling of nodes (and of surfels).

Pauly et al. 2005, §2.1 and §3.2, after Organ et al. 1996: a pair whose rest segment crosses
a crack surface at x_s gets ω'_ij = ω(|X_ij|/h_i + (2 d_s/(κ h_i))²), d_s the distance from x_s
to the crack front, κ = 1. Far behind the front a pair is cut (ω' = 0); near it the coupling
fades continuously, so shape functions stay continuous ahead of the tip. Only pairs near the
given surfaces are tested, and only the nodes whose weights changed get new shape functions.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.fracture.surface import CrackSurface
from phyxel.mls import _kernels
from phyxel.mls.embedding import Embedding
from phyxel.mls.neighborhood import Neighborhood
from phyxel.mls.weights import weight

__all__ = ["KAPPA", "cut_neighborhood", "cut_embedding", "nodes_near"]

KAPPA = 1.0
"""Opacity of crack surfaces (Pauly et al. use κ = 1 in all their computations)."""


class _Cracks:
    """The crack surfaces flattened for the kernels, with a triangle search tree."""

    def __init__(self, surfaces: list[CrackSurface]):
        self.triangles = np.concatenate([s.triangles for s in surfaces]).reshape(-1, 3, 3)
        self.crack = np.repeat(np.arange(len(surfaces)),
                               [len(s.triangles) for s in surfaces]).astype(np.int32)
        segments = [s.front_segments() for s in surfaces]
        self.front_segments = np.concatenate(segments).reshape(-1, 2, 3)
        self.front_offsets = np.zeros(len(surfaces) + 1, np.int64)
        np.cumsum([len(s) for s in segments], out=self.front_offsets[1:])
        centroid = self.triangles.mean(axis=1)
        self.reach = float(np.linalg.norm(self.triangles - centroid[:, None], axis=2).max())
        self.tree = cKDTree(centroid)

    def candidates(self, points: np.ndarray, radius: np.ndarray):
        """CSR (offsets, indices) of the triangles that may cut a segment of length ≤ radius
        starting at each point."""
        found = self.tree.query_ball_point(points, r=radius + self.reach)
        counts = np.array([len(f) for f in found], np.int64)
        offsets = np.zeros(len(points) + 1, np.int64)
        np.cumsum(counts, out=offsets[1:])
        flat = np.concatenate([np.asarray(f, np.int64) for f in found]) if len(found) else \
            np.zeros(0, np.int64)
        return offsets, flat.astype(np.int64), counts > 0

    def weights(self, offsets, indices, P, X, h_pair, reach, base, sources=None):
        cand_offsets, cand, near = self.candidates(P, reach)
        if sources is not None:
            near &= sources
        out = base.copy()
        _kernels.transparency_weights(offsets, indices, P, X, h_pair, cand_offsets, cand,
                                      self.triangles, self.crack, self.front_segments,
                                      self.front_offsets, KAPPA, near, base, out)
        return out


def cut_neighborhood(nbr: Neighborhood, rest_position: np.ndarray, support_radius: np.ndarray,
                     surfaces: list[CrackSurface], near: np.ndarray | None = None) -> np.ndarray:
    """Lower the transparency weights of the pairs the surfaces cut and refresh the shape
    functions of the nodes that changed; only the nodes in ``near`` (n,) bool are revisited
    when it is given. Returns the (n,) bool mask of the nodes that changed."""
    n = len(rest_position)
    if not surfaces or n == 0:
        return np.zeros(n, bool)
    cracks = _Cracks(surfaces)
    h_pair = support_radius[nbr.sources()]
    new = cracks.weights(nbr.offsets, nbr.indices, rest_position, rest_position, h_pair,
                         support_radius, nbr.transparency_weight, near)
    changed_pairs = new != nbr.transparency_weight
    changed = np.zeros(n, bool)
    changed[nbr.sources()[changed_pairs]] = True
    nbr.transparency_weight[:] = new
    nbr.refresh(rest_position, changed)
    return changed


def nodes_near(triangles: np.ndarray, rest_position: np.ndarray,
               support_radius: np.ndarray) -> np.ndarray:
    """(n,) bool: nodes whose support may reach any of the triangles (m, 3, 3)."""
    if len(triangles) == 0:
        return np.zeros(len(rest_position), bool)
    centroid = triangles.mean(axis=1)
    reach = float(np.linalg.norm(triangles - centroid[:, None], axis=2).max())
    distance, _ = cKDTree(centroid).query(
        rest_position, distance_upper_bound=float(support_radius.max()) + reach)
    return np.isfinite(distance)


def cut_embedding(embedding: Embedding, points: np.ndarray, rest_position: np.ndarray,
                  support_radius: np.ndarray, surfaces: list[CrackSurface]) -> None:
    """Re-weight the surfel → node embedding so a surfel follows only the nodes it sees
    (Pauly et al. 2005, Fig. 4), renormalised; a surfel that sees none keeps its nearest."""
    if not surfaces or len(points) == 0:
        return
    cracks = _Cracks(surfaces)
    h_pair = support_radius[embedding.indices]
    sources = np.repeat(np.arange(len(points)), np.diff(embedding.offsets))
    dist = np.linalg.norm(points[sources] - rest_position[embedding.indices], axis=1)
    base = weight(dist / h_pair) * (embedding.weight > 0)  # earlier cuts stay cut
    new = cracks.weights(embedding.offsets, embedding.indices, points, rest_position, h_pair,
                         np.full(len(points), float(support_radius.max())), base)
    total = np.bincount(sources, weights=new, minlength=len(points))
    keep = total > 0
    embedding.weight[:] = np.where(keep[sources], new / np.where(keep, total, 1.0)[sources],
                                   embedding.weight)
