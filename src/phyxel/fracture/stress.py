"""Stress at arbitrary rest points: weighted averaging of the nodes visible from them
(Pauly et al. 2005, §3.2). Used for crack nodes and for the stochastic initiation samples;
the smoothing stabilises propagation (Belytschko et al. 2003).

A point sees the nodes its nearest node sees (through the transparency weights of the node
pairs), which needs no segment tests and respects every crack that already cut the node
graph.
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture import _kernels

__all__ = ["sample_stress"]


def sample_stress(tree, nbr, rest_position: np.ndarray, support_radius: np.ndarray,
                  stress: np.ndarray, points: np.ndarray,
                  nearest: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(m, 6) stress [Pa] at rest points: the mean over the nodes whose support covers them
    and that they see, weighted by ω(|p − X_j|/h_j), and the (m,) nearest node (−1 where
    no node covers the point). tree : cKDTree over ``rest_position``; nbr : the node
    neighbourhood (its transparency weights say who sees whom); ``nearest`` : the node
    nearest each point where the caller knows it (points that are nodes are their own
    nearest: where two nodes share a position, the tree might give the other), else found
    in the tree.

    A point sees its nearest node (its anchor) and the nodes the anchor still couples to,
    so the candidates are the anchor's row of the neighbourhood: one kernel, no search."""
    points = np.ascontiguousarray(points, float).reshape(-1, 3)
    m = len(points)
    out = np.zeros((m, 6))
    anchor = np.full(m, -1, np.int64)
    if m == 0 or len(rest_position) == 0:
        return out, anchor
    if nearest is None:
        _, nearest = tree.query(points)
    nearest = np.asarray(nearest, np.int64)
    _kernels.sample_stress(points, nearest, nbr.offsets, nbr.indices, nbr.transparency_weight,
                           rest_position, support_radius, np.ascontiguousarray(stress, float),
                           out, anchor)
    return out, anchor
