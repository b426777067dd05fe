"""Stress at arbitrary rest points: weighted averaging of the nodes visible from them
(Pauly et al. 2005, §3.2). Used for crack nodes and for the stochastic initiation samples;
the smoothing stabilises propagation (Belytschko et al. 2003).

A point sees the nodes its nearest node sees (through the transparency weights of the node
pairs), which needs no segment tests and respects every crack that already cut the node
graph.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from phyxel.mls.transparency import visible_from_anchor
from phyxel.mls.weights import weight

__all__ = ["sample_stress"]


def sample_stress(tree, nbr, rest_position: np.ndarray, support_radius: np.ndarray,
                  stress: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, 6) stress [Pa] at rest points: the mean over the nodes whose support covers them
    and that they see, weighted by ω(|p − X_j|/h_j), and the (m,) nearest node (−1 where
    no node covers the point). tree : cKDTree over ``rest_position``; nbr : the node
    neighbourhood (its transparency weights say who sees whom)."""
    points = np.asarray(points, float).reshape(-1, 3)
    m = len(points)
    _, anchor = tree.query(points)
    pairs = cKDTree(points).sparse_distance_matrix(tree, float(support_radius.max()),
                                                   output_type="ndarray")
    pairs = pairs[np.lexsort((pairs["j"], pairs["i"]))]
    local, nodes = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    counts = np.bincount(local, minlength=m).astype(np.int64)
    offsets = np.zeros(m + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    base = weight(pairs["v"] / support_radius[nodes])
    base *= visible_from_anchor(nbr, offsets, nodes, anchor)
    total = np.bincount(local, weights=base, minlength=m)
    out = np.zeros((m, 6))
    for c in range(6):
        out[:, c] = np.bincount(local, weights=base * stress[nodes, c], minlength=m)
    out /= np.where(total > 0, total, 1.0)[:, None]
    return out, np.where(total > 0, anchor, -1)
