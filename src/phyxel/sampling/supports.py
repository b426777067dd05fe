"""Support radii of refined nodes (Pauly et al. 2005, §4: "their support radius is adapted").

The paper scales a split node's radius by (k+1)^(-1/3) "to keep the overall material density
constant", with masses m = 4/3 π h³ ρ. Our masses come from the sampling's cell volumes
(DESIGN.md), so the density holds whatever the radius, and the radius is free to serve the
approximation: the initial sampling sets it from the nodes around (§4: twice the distance to
the samples of the adjacent cells). The density rule fits a region that is refined as a whole;
a node refined alone (a split where a crack or a stretch thinned the nodes, a node that gave
mass to the gap fillers of a drawn-out rod) then reaches few of the old nodes, and a node
whose support holds a handful of nodes on one side is stiff: measured in the paper's Fig. 10
at full resolution, resampled nodes at the minimum radius saw 4 to 9 nodes, were split again
and again (down to 1/500 of a sample) and cut the stable step 70-fold.

So a refined node's radius shrinks only as far as the nodes now around it allow: REACH times
the distance to its ⌈Ω_floor⌉-th nearest node, kept between the density rule's radius and the
radius it had.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["adapted_supports", "REACH"]

REACH = 1.25
"""A refined node's support reaches this far past its ⌈Ω_floor⌉-th nearest node (which then
lies at r = 0.8, ω(0.8) ≈ 0.03, so the nearer nodes carry the moment matrix)."""


def adapted_supports(rest_position: np.ndarray, rows: np.ndarray, floor: np.ndarray,
                     low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(len(rows),) support radii [m] of the nodes ``rows``: REACH × the distance from each to
    its ⌈floor⌉-th nearest other node among ``rest_position`` (all nodes, after the
    refinement), clipped to [low, high] (the density rule's radius, the radius before; a
    refined node's support never grows past ``high``)."""
    rows = np.asarray(rows, np.int64)
    if len(rows) == 0:
        return np.zeros(0)
    need = np.ceil(np.asarray(floor, float) - 1e-9).astype(np.int64) + 1  # itself is nearest
    need = np.clip(need, 2, len(rest_position))
    dist, _ = cKDTree(rest_position).query(rest_position[rows], k=int(need.max()))
    dist = dist.reshape(len(rows), -1)
    reach = REACH * dist[np.arange(len(rows)), need - 1]
    return np.clip(reach, np.minimum(low, high), high)
