"""Rigid small fragments (Pauly et al. 2005, §6): pieces with fewer nodes than
``simulation.rigid_fragment_nodes`` stop deforming and move as rigid bodies.

A rigid fragment keeps its shape at the moment it became rigid. Each step is a leap-frog for
a rigid body: its mass M, centre c, linear momentum P = Σ m v and angular momentum
L = Σ m (x − c) × v come from its nodes; the nodes' contact forces and gravity give the
force F and the torque τ about c (elastic forces are left out: within a rigid piece they do
no work); P and L get half kicks, c drifts by Δt P/M and the nodes turn about c with the
angular velocity ω = I⁻¹ L (I the inertia tensor of the current shape), so the nodes move
exactly rigidly and free flight keeps L to round-off. The nodes' velocities are then the
rigid field P/M + ω × (x − c): what the rest of the simulation (contact, surfels, energy,
output) reads. Changes to those velocities between steps (explosions) are absorbed, since
the momenta are taken from the nodes each step.
"""

from __future__ import annotations

import numpy as np

from phyxel.contact import _kernels
from phyxel.contact.topology import force_topology

__all__ = ["rigid_kick_drift", "rigid_kick", "node_motion"]


def node_motion(world) -> np.ndarray:
    """(n,) int32 how the leap-frog treats each node: ``nodes.constraint``, with
    ``integrate._kernels.RIGID`` at nodes of rigid fragments (the parts of the last force
    evaluation)."""
    return force_topology(world).motion


def rigid_kick_drift(world, dt: float) -> None:
    """First half-kick and drift of every rigid fragment, with the contact forces of the
    previous evaluation."""
    top = force_topology(world)
    if top.rigid_count == 0:
        return
    nodes = world.nodes
    _kernels.rigid_kick_drift(top.rigid_offsets, top.rigid_members, nodes.rest_position,
                              nodes.displacement, nodes.velocity, nodes.mass,
                              world.contact_force, world.model.gravity, 0.5 * dt, dt)


def rigid_kick(world, half_dt: float) -> None:
    """Closing half-kick of every rigid fragment, with the forces at the new positions."""
    top = force_topology(world)
    if top.rigid_count == 0:
        return
    nodes = world.nodes
    _kernels.rigid_kick(top.rigid_offsets, top.rigid_members, nodes.rest_position,
                        nodes.displacement, nodes.velocity, nodes.mass, world.contact_force,
                        world.model.gravity, half_dt)
