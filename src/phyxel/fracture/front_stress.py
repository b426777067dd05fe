"""The stress at the crack fronts, and which fronts it wakes (Pauly et al. 2005, §3.2).

A crack node's stress is read from the nodes visible to it, a little ahead of the node
(AHEAD local node spacings along its last propagation direction): the stress ahead of a
tip governs its growth, while the faces just behind it are relaxed. A node whose λ,
smoothed along its front, stays below its threshold does not move (crack arrest). A front
none of whose nodes reaches its threshold is *asleep*: the stage leaves it as it is, and
propagates, steers and classifies only the fronts that are awake.

Once its cracks have stopped, a breaking body spends most fracture updates finding that
nothing moves. Where the stress is read (``ReadingPlaces``: the probes, the nodes nearest
the crack nodes, the smoothing lengths) depends only on the fronts and the nodes' rest
positions, so it is kept while both stay as they are, and such an update reads the
stress, the thresholds and the smoothed λ in three kernels.

A front sleeps too when its only nodes above their threshold cannot move whatever their
stress (``CrackFront.blocked``): with γ = 1 a node keeps its last direction for good, and
one whose direction lies along its front does not advance (``propagation.propagate_all``).
Fig. 12's painted crack ends in such a front: a straight edge through the slab whose nodes
point along it, above their threshold for the rest of the run. That lasts as long as the
front and its directions stay as they were (``remember_still``).

A painted front is steered (``painted_guide.steer``) only when it is awake: its last
direction is turned onto the painted surface before it is used, not again at every update
while it sleeps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.fracture import _kernels
from phyxel.fracture.control import fracture_stress, front_thresholds, threshold_at
from phyxel.fracture.front import CrackFront, principal_stress
from phyxel.fracture.stress import sample_stress

__all__ = ["AHEAD", "FrontStress", "ReadingPlaces", "probe_directions", "read_fronts",
           "remember_still"]

AHEAD = 0.5
"""Where the stress of a crack node is measured: this many local node spacings ahead."""


def probe_directions(world) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every crack node (k, 3), the unit direction ahead of it in which its stress is read
    (its last propagation direction; a new loop's nodes, away from its centre), and the
    node nearest it (k,)."""
    points = np.concatenate([f.nodes for f in world.fronts])
    direction = np.concatenate([f.direction for f in world.fronts])
    sizes = np.array([f.count for f in world.fronts], np.int64)
    centre = np.empty_like(points)
    _kernels.front_centres(points, sizes, centre)
    has = np.linalg.norm(direction, axis=1) > 0
    away = np.where(has[:, None], direction, points - centre)  # a new loop grows outwards
    length = np.linalg.norm(away, axis=1, keepdims=True)
    away = np.divide(away, length, out=np.zeros_like(away), where=length > 0)
    return points, away, world.crack_node_nearest.query(world.rest_tree, points)


@dataclass
class ReadingPlaces:
    """Where the stress of ``fronts`` is read: the probes (k, 3) ahead of their crack nodes,
    the node nearest each crack node (k,), its local node spacing (k,), and per front its
    rows (``offsets`` (f + 1,)), whether it is closed and the length its λ is smoothed over
    (its mean node spacing) [m]. Kept with copies of the fronts' nodes and directions and
    the rest-space KD-tree they were found in, to tell whether they still hold."""

    fronts: list[CrackFront]
    nodes: np.ndarray
    direction: np.ndarray
    probes: np.ndarray
    closest: np.ndarray
    spacing: np.ndarray
    offsets: np.ndarray
    closed: np.ndarray
    smoothing: np.ndarray
    tree: object
    textured: tuple | None = None
    """(nearest (k,), threshold_at there (k,)): the textured material thresholds at the crack
    nodes, with the nodes whose material they were read for."""

    def textured_thresholds(self, world, nearest: np.ndarray) -> np.ndarray:
        """``control.threshold_at`` the crack nodes, for the material and body of the nodes
        ``nearest`` (k,); kept while those stay the same."""
        if self.textured is None or not np.array_equal(self.textured[0], nearest):
            nodes = world.nodes
            self.textured = (nearest, threshold_at(world.model, self.nodes, nodes.body[nearest],
                                                   nodes.material[nearest]))
        return self.textured[1]

    @classmethod
    def of(cls, world) -> ReadingPlaces:
        fronts, nodes = list(world.fronts), world.nodes
        points, away, closest = probe_directions(world)
        spacing = nodes.spacing[closest]
        sizes = np.array([f.count for f in fronts], np.int64)
        offsets = np.zeros(len(fronts) + 1, np.int64)
        np.cumsum(sizes, out=offsets[1:])
        return cls(fronts, points, np.concatenate([f.direction for f in fronts]),
                   points + AHEAD * spacing[:, None] * away, closest, spacing, offsets,
                   np.array([f.closed for f in fronts], bool),
                   np.add.reduceat(spacing, offsets[:-1]) / sizes, world.rest_tree)

    def hold(self, world) -> bool:
        """Whether these are still the world's fronts, where they were, among the same
        nodes."""
        fronts = world.fronts
        if world.rest_tree is not self.tree or len(fronts) != len(self.fronts) \
                or any(a is not b for a, b in zip(fronts, self.fronts, strict=True)):
            return False
        return np.array_equal(np.concatenate([f.nodes for f in fronts]), self.nodes) and \
            np.array_equal(np.concatenate([f.direction for f in fronts]), self.direction)


@dataclass
class FrontStress:
    """The stress read at every crack node (k, 6) [Pa], the node its reading is anchored
    to (k,) (the probe's nearest node that covers it, else the crack node's nearest), the
    threshold (k,) [Pa], whether its smoothed λ reaches it (k,), and per front whether any
    of its nodes does (``awake`` (f,)); ``places`` says where it was read."""

    stress: np.ndarray
    nearest: np.ndarray
    threshold: np.ndarray
    active: np.ndarray
    awake: np.ndarray
    places: ReadingPlaces
    principal: tuple[np.ndarray, np.ndarray]
    """λ (k,) and v (k, 3), the largest principal stress and its direction."""

    def rows(self, fronts: np.ndarray) -> np.ndarray:
        """The crack-node rows of the fronts ``fronts`` (indices), in order."""
        offsets = self.places.offsets
        return np.concatenate([np.arange(offsets[f], offsets[f + 1]) for f in fronts]
                              or [np.zeros(0, np.int64)])


def read_fronts(world) -> FrontStress:
    """The stress at the world's crack fronts (§3.2), and which of them it wakes; where it
    is read is found again only if the fronts or the nodes changed since the last call."""
    places = world.reading_places
    if places is None or not places.hold(world):
        places = world.reading_places = ReadingPlaces.of(world)
    nodes = world.nodes
    stress, anchor = sample_stress(world.rest_tree, world.neighborhood, nodes.rest_position,
                                   nodes.support_radius, fracture_stress(world), places.probes,
                                   world.probe_nearest.query(world.rest_tree, places.probes))
    nearest = np.where(anchor >= 0, anchor, places.closest)
    threshold = front_thresholds(world, places.fronts, nearest,
                                 places.textured_thresholds(world, nearest))
    lam, v = principal_stress(stress)
    active = np.zeros(len(nearest), bool)
    awake = np.zeros(len(places.fronts), bool)
    _kernels.fronts_awake(places.offsets, places.closed, places.nodes, lam, threshold,
                          places.smoothing, active, awake)
    alive = {id(f) for f in places.fronts}
    still = world.still_fronts = {k: v for k, v in world.still_fronts.items() if k in alive}
    for index in np.flatnonzero(awake):
        kept = still.get(id(places.fronts[index]))
        if kept is not None and kept.holds(places.fronts[index]):
            rows = slice(places.offsets[index], places.offsets[index + 1])
            awake[index] = bool((active[rows] & ~kept.blocked).any())
    return FrontStress(stress, nearest, threshold, active, awake, places, (lam, v))


@dataclass
class _Still:
    """A front that stayed where it was although awake, as it was then, and its nodes that
    could not move (``CrackFront.blocked``)."""

    front: CrackFront
    nodes: np.ndarray
    direction: np.ndarray
    blocked: np.ndarray

    def holds(self, front: CrackFront) -> bool:
        return front is self.front and np.array_equal(front.nodes, self.nodes) and \
            np.array_equal(front.direction, self.direction)


def remember_still(world, fronts: list[CrackFront]) -> None:
    """After an update: ``fronts`` were awake but did not move. Those with nodes that cannot
    move are remembered: while they stay as they are and no other node of theirs reaches
    its threshold, they sleep."""
    for f in fronts:
        if f.blocked is not None and f.blocked.any():
            world.still_fronts[id(f)] = _Still(f, f.nodes.copy(), f.direction.copy(),
                                               f.blocked.copy())
        else:
            world.still_fronts.pop(id(f), None)
