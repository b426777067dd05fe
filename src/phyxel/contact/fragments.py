"""Contact between parts that are not connected: fragments, bodies, and (optionally)
far-apart parts of one piece (Pauly et al. 2005, §5, after Keiser et al. 2004).

Only the nodes near their part's surface take part (``Topology.candidates``). A spatial hash
of their world positions (Teschner et al. 2003) finds, for each, the nearest such node of
another part; where the two surfaces interpenetrate, equal and opposite penalty forces with
damping and Coulomb friction push the pair apart (``_kernels.pair_contacts``), so contact
conserves linear momentum to round-off. With a single part and no self contact the stage
costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from phyxel.contact import _kernels
from phyxel.contact.obstacles import CONTACT_DAMPING_RATIO, CONTACT_OMEGA_DT

__all__ = ["PairBuffers", "fragment_forces", "SELF_CONTACT_REST_DISTANCE"]

SEARCH_SPACINGS = 1.5
"""The contact search reaches this many node spacings (the largest) from each node: two
surface nodes interpenetrate only closer than the sum of their depths, each < a spacing."""
BOX_PHASE_PARTS = 64
"""Up to this many parts a box test per part first leaves out the nodes that are not near
another part (more parts: every surface node is searched)."""
SELF_CONTACT_REST_DISTANCE = 2.0
"""With self contact, nodes of one piece collide only if their rest positions are farther
apart than this many (largest) support radii: nearer ones are held by the elasticity."""


@dataclass
class PairBuffers:
    """Scratch arrays of the contact search over m candidate nodes (sized at each change of
    the parts, reused every step)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    normal: np.ndarray = field(default_factory=lambda: np.zeros((0, _kernels.PLANES, 3)))
    depth: np.ndarray = field(default_factory=lambda: np.zeros((0, _kernels.PLANES)))
    cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(2, np.int64))
    entries: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    partner: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    force: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    active: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    energy: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def allocate(cls, m: int) -> PairBuffers:
        table = _kernels.hash_table_size(m)
        planes = _kernels.PLANES
        return cls(np.zeros((m, 3)), np.zeros((m, planes, 3)), np.zeros((m, planes)),
                   np.zeros((m, 3), np.int64),
                   np.zeros(table + 1, np.int64), np.zeros(m, np.int64), np.zeros(m, np.int64),
                   np.zeros((m, 3)), np.zeros(m, bool), np.zeros(m))

    @property
    def table_size(self) -> int:
        return len(self.offsets) - 1


def fragment_forces(world, topology, buffers: PairBuffers, last_gap: np.ndarray, dt: float,
                    out_force: np.ndarray) -> int:
    """Add the contact forces between parts to ``out_force`` (n, 3) [N]; returns the number
    of contact pairs. The nodes of new parts get their birth tolerance here (measured by the
    pair search, 0 where they were not searched); ``last_gap`` (n,) gets each searched
    node's effective gap (NaN for the others, see ``_kernels.pair_contacts``)."""
    buffers.energy[:] = 0.0
    searched = np.zeros(len(last_gap), bool)
    pairs = _pair_forces(world, topology, buffers, last_gap, searched, dt, out_force)
    last_gap[~searched] = np.nan  # a node not searched now has no gap to compare with next
    if topology.unmeasured:  # nodes not searched this step are not born in contact
        np.nan_to_num(topology.tolerance, copy=False, nan=0.0)
        topology.unmeasured = False
    return pairs


def _pair_forces(world, topology, buffers: PairBuffers, last_gap: np.ndarray,
                 searched: np.ndarray, dt: float, out_force: np.ndarray) -> int:
    model = world.model
    if topology.part_count < 2 and not model.self_contact:
        return 0
    cand = topology.candidates
    if len(cand) < 2:
        return 0
    nodes = world.nodes
    G = world.buffers.G
    if len(G) < nodes.count:  # nodes were just added: no gradients yet, normals at rest
        G = np.zeros((nodes.count, 3, 3))
    _kernels.contact_points(cand, nodes.rest_position, nodes.displacement, G,
                            topology.rest_normal, topology.depth, buffers.position,
                            buffers.normal, buffers.depth)
    reach = SEARCH_SPACINGS * float(nodes.spacing[cand].max())
    if model.self_contact or topology.part_count > BOX_PHASE_PARTS:
        active = np.arange(len(cand))
    else:
        if _kernels.near_other_parts(buffers.position, topology.candidate_labels,
                                     topology.part_count, reach, buffers.active) == 0:
            return 0
        active = np.flatnonzero(buffers.active)
    _kernels.build_hash(buffers.position, active, reach, buffers.table_size, buffers.cells,
                        buffers.offsets, buffers.entries)
    searched[cand[active]] = True
    self_distance = (SELF_CONTACT_REST_DISTANCE * float(nodes.support_radius.max())
                     if model.self_contact else 0.0)
    omega = CONTACT_OMEGA_DT / dt
    _kernels.pair_contacts(active, cand, buffers.position, buffers.normal, buffers.depth,
                           topology.candidate_labels, nodes.rest_position, self_distance,
                           nodes.velocity, nodes.mass, nodes.spacing, reach, buffers.cells,
                           buffers.offsets, buffers.entries, buffers.table_size, omega * omega,
                           2.0 * CONTACT_DAMPING_RATIO * omega, model.contact_friction, dt,
                           topology.tolerance, topology.origin, last_gap, buffers.partner,
                           buffers.force, buffers.energy)
    return _kernels.scatter_pairs(active, cand, buffers.partner, buffers.force, out_force)
