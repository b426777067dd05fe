"""The stress a crack front reads at its tip's scale (Pauly et al. 2005, §3.2).

The front's stress is the weighted mean of the node stresses visible from a point a little
ahead of each crack node (``stage._front_stress``), over the nodes' whole supports (two node
spacings). Where the discretisation resolves a tip's stress concentration, the nodes right
at the tip carry it, and the wide mean dilutes it with the relaxed material beside and
behind the tip: fronts of a twisted bar (Fig. 11) sat on nodes 2–7× over the threshold and
arrested at 0.8× of it. ``tip_reading`` is the same mean over the visible nodes within
``TIP_RADIUS`` node spacings of a point ``TIP_AHEAD`` spacings ahead; the front takes the
larger of the two readings (``larger``).
"""

from __future__ import annotations

import numpy as np

from phyxel.fracture.control import fracture_stress
from phyxel.fracture.front import principal_stress
from phyxel.fracture.stress import sample_stress

__all__ = ["TIP_AHEAD", "TIP_RADIUS", "tip_reading", "larger", "with_tip_reading"]

TIP_AHEAD = 0.25
"""Where the tip-scale reading is taken: this many local node spacings ahead."""
TIP_RADIUS = 1.0
"""Its averaging radius, in local node spacings of the averaged nodes."""


def tip_reading(world, points: np.ndarray, away: np.ndarray, closest: np.ndarray,
                node_stress: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, 6) stress [Pa] and (k,) anchor node (−1: none) at TIP_AHEAD spacings ahead of the
    crack nodes ``points`` along the unit ``away``, averaged over the visible nodes within
    TIP_RADIUS of their own spacing. closest : the node nearest each crack node."""
    nodes = world.nodes
    probes = points + TIP_AHEAD * nodes.spacing[closest, None] * away
    return sample_stress(world.rest_tree, world.neighborhood, nodes.rest_position,
                         TIP_RADIUS * nodes.spacing, node_stress, probes)


def larger(wide: np.ndarray, wide_anchor: np.ndarray, tip: np.ndarray,
           tip_anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per crack node the reading (stress, anchor) with the larger principal stress."""
    take = (principal_stress(tip)[0] > principal_stress(wide)[0]) & (tip_anchor >= 0)
    return np.where(take[:, None], tip, wide), np.where(take, tip_anchor, wide_anchor)


def with_tip_reading(world, points: np.ndarray, away: np.ndarray, closest: np.ndarray,
                     stress: np.ndarray, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The front's (support-wide) reading ``stress``, ``anchor`` at the crack nodes
    ``points``, replaced by the tip-scale one where that has the larger λ₁."""
    tip, tip_anchor = tip_reading(world, points, away, closest, fracture_stress(world))
    return larger(stress, anchor, tip, tip_anchor)
