"""The stress at the crack fronts, and which fronts it wakes (Pauly et al. 2005, §3.2).

A crack node's stress is read from the nodes visible to it, a little ahead of the node
(AHEAD local node spacings along its last propagation direction): the stress ahead of a
tip governs its growth, while the faces just behind it are relaxed. A node whose λ,
smoothed along its front, stays below its threshold does not move (crack arrest). A front
that would not move is *asleep*: the stage leaves it as it is (its nodes count as
arrested) and steers, propagates and classifies only the fronts that are awake.

A front with γ = 1 keeps each node's last direction whatever the stress, and a node whose
direction lies along its front does not advance (``propagation.propagate_all``): such
nodes cannot move even above their threshold, and a front with no other node above it
sleeps too. Fig. 12's painted crack ends in one: a straight edge through the slab whose 8
nodes point along it, above their threshold for the rest of the run.

Once its cracks have stopped, a breaking body spends most fracture updates finding that
nothing moves. Where the stress is read (``ReadingPlaces``) depends only on the fronts and
on the nodes' rest positions, so it is kept while both stay as they are, and such an
update reads the stress, the thresholds and the smoothed λ in three kernels.

A painted front is steered (``painted_guide.steer``) only when awake: its last direction
is turned onto the painted surface before it is used, not again at every update while it
sleeps. (Steering a direction it steered already changes it only by rounding.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.fracture import _kernels
from phyxel.fracture.control import fracture_stress, front_speeds, front_thresholds, threshold_at
from phyxel.fracture.front import CrackFront, principal_stress
from phyxel.fracture.propagation import STEP_CAP
from phyxel.fracture.stress import sample_stress

__all__ = ["AHEAD", "STILL", "FrontStress", "ReadingPlaces", "crack_body", "crack_spacing",
           "probe_directions", "read_fronts"]

AHEAD = 0.5
"""Where the stress of a crack node is measured: this many local node spacings ahead."""
STILL = 1e-4
"""A node that moves less than this many snapping distances d has not moved: its front
stays as it was and sweeps no triangle there (``stage``)."""


def crack_body(world, front: CrackFront) -> int:
    """The body the crack of ``front`` cuts."""
    return world.sheets[world.crack_sheets[front.crack]].body


def crack_spacing(world, front: CrackFront) -> float:
    """The snapping distance d of ``front`` [m]: the surfel spacing of its crack's body."""
    return float(world.model.crack_spacing[crack_body(world, front)])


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
    """Where the stress of ``fronts`` is read, and what reading it needs.

    nodes, direction : (k, 3) float64 copies of the fronts' crack nodes [m] and last
    directions, concatenated (to tell whether they moved); probes : (k, 3) float64 the
    points [m] where the stress is read, AHEAD spacings ahead; closest : (k,) int64 the node
    nearest each crack node; spacing : (k,) float64 its local node spacing [m]; offsets :
    (f + 1,) int64 each front's rows; closed : (f,) bool; smoothing : (f,) float64 the
    length [m] each front's λ is smoothed over (its mean node spacing); tree : the
    rest-space KD-tree of the nodes they were found among. Every change of the nodes' rest
    positions, spacings or count comes with a new tree (``sampling.rebuild``), so the tree
    tells whether the nodes are the same. ``textured_for``, ``textured`` : the nodes whose
    material and body the textured thresholds at the crack nodes were read for, and those
    thresholds [Pa] (``textured_thresholds``)."""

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
    textured_for: np.ndarray | None = None
    textured: np.ndarray | None = None

    @classmethod
    def of(cls, world) -> ReadingPlaces:
        """The reading places of the world's fronts (at least one) as they are now."""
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

    def textured_thresholds(self, world, nearest: np.ndarray) -> np.ndarray:
        """``control.threshold_at`` the crack nodes, for the material and body of the nodes
        ``nearest`` (k,); kept while those stay the same."""
        if self.textured_for is None or not np.array_equal(self.textured_for, nearest):
            nodes = world.nodes
            self.textured_for = nearest
            self.textured = threshold_at(world.model, self.nodes, nodes.body[nearest],
                                         nodes.material[nearest])
        return self.textured


@dataclass
class FrontStress:
    """The fronts' reading: the stress at every crack node (k, 6) [Pa]; the node each
    reading is anchored to (k,) (the probe's nearest node that covers it, else the crack
    node's nearest); the threshold (k,) [Pa]; whether each node's smoothed λ reaches it
    (k,); per front whether it would move (``awake`` (f,)), its speed factor α and history
    γ (f,); the principal stress λ (k,) and its direction v (k, 3); and ``places``, where it
    was read."""

    stress: np.ndarray
    nearest: np.ndarray
    threshold: np.ndarray
    active: np.ndarray
    awake: np.ndarray
    speeds: np.ndarray
    histories: np.ndarray
    principal: tuple[np.ndarray, np.ndarray]
    places: ReadingPlaces

    def rows(self, fronts: np.ndarray) -> np.ndarray:
        """The crack-node rows of the fronts ``fronts`` (indices), in order."""
        offsets = self.places.offsets
        return np.concatenate([np.arange(offsets[f], offsets[f + 1]) for f in fronts]
                              or [np.zeros(0, np.int64)])


def read_fronts(world) -> FrontStress:
    """The stress at the world's crack fronts (at least one, §3.2), and which of them would
    move; where it is read is found again only if the fronts or the nodes changed since
    the last call."""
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
    speeds, histories = front_speeds(world, places.fronts,
                                     nodes.material[nearest[places.offsets[:-1]]])
    lam, v = principal_stress(stress)
    active = np.zeros(len(nearest), bool)
    awake = np.zeros(len(places.fronts), bool)
    tolerance = np.array([STILL * crack_spacing(world, f) for f in places.fronts])
    _kernels.fronts_awake(places.offsets, places.closed, places.nodes, places.direction, lam,
                          threshold, places.spacing, places.smoothing, histories, STEP_CAP,
                          tolerance, active, awake)
    return FrontStress(stress, nearest, threshold, active, awake, speeds, histories, (lam, v),
                       places)
