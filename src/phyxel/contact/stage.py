"""The contact stage of a time step (Pauly et al. 2005, Fig. 8, first stage): penalty forces
against the obstacles (where they are now) and between parts that touch."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from phyxel.contact.fragments import PairBuffers, fragment_forces
from phyxel.contact.obstacles import obstacle_forces
from phyxel.contact.topology import Topology, current_topology

__all__ = ["ContactState", "contact_energy", "contact_stage"]


@dataclass
class ContactState:
    """Derived data the contact stage keeps between steps: the parts (``Topology``), the
    search buffers, the number of contact pairs of the last step."""

    topology: Topology | None = None
    buffers: PairBuffers = field(default_factory=PairBuffers)
    pair_count: int = 0
    last_gap: np.ndarray | None = None
    """(n,) effective gap of each node at the last contact search [m] (NaN: not searched;
    −inf before the first search: the bodies as placed get the full force); kept across
    changes of the parts, whose rebuilt surfaces are what it guards against."""

    def gaps(self, count: int) -> np.ndarray:
        """``last_gap`` grown to ``count`` nodes (added nodes: NaN)."""
        if self.last_gap is None:
            self.last_gap = np.full(count, -np.inf)
        if len(self.last_gap) != count:
            grown = np.full(count, np.nan)
            m = min(count, len(self.last_gap))
            grown[:m] = self.last_gap[:m]
            self.last_gap = grown
        return self.last_gap

    def allocate(self, candidates: int) -> None:
        if len(self.buffers.depth) != candidates:
            self.buffers = PairBuffers.allocate(candidates)


def contact_stage(world) -> None:
    """Set ``world.contact_force`` (n, 3) [N] to the contact forces of this state."""
    if world.contact_force.shape[0] != world.nodes.count:  # nodes were added
        world.contact_force = np.zeros((world.nodes.count, 3))
    out_force = world.contact_force
    out_force[:] = 0.0
    model = world.model
    obstacle_forces(world.nodes, model.obstacles, model.time_step, out_force, world.time)
    topology = current_topology(world)
    state = world.contact
    state.pair_count = fragment_forces(world, topology, state.buffers,
                                       state.gaps(world.nodes.count), model.time_step,
                                       out_force)


def contact_energy(world) -> float:
    """Energy [J] stored in the penalty springs between parts at the last contact stage,
    Σ ½ μ k (g − tolerance)² over the contact pairs (``_kernels.pair_contacts``). The
    obstacles' springs are not counted."""
    if world.contact is None:
        return 0.0
    return float(world.contact.buffers.energy.sum())
