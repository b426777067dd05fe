"""numba kernels of the leap-frog integrator (Pauly et al. 2005, §5 and Fig. 8)."""

from __future__ import annotations

from phyxel._jit import njit_parallel, prange

FREE = -1
"""``constraint`` of a node the leap-frog moves (>= 0: a constraint index, prescribed)."""
RIGID = -2
"""``constraint`` (as passed to the kernels) of a node of a rigid fragment: moved by the rigid
body integrator (``phyxel.contact.rigid``), neither kicked nor drifted here."""


@njit_parallel
def kick(velocity, force, extra_force, mass, gravity, half_dt, constraint):
    """v += ½Δt ((f + f_extra)/m + g) for the free nodes (constraint = FREE)."""
    n = velocity.shape[0]
    for i in prange(n):
        if constraint[i] != FREE:
            continue
        inv = half_dt / mass[i]
        for a in range(3):
            velocity[i, a] += inv * (force[i, a] + extra_force[i, a]) + half_dt * gravity[a]


@njit_parallel
def drift(displacement, velocity, dt):
    """u += Δt v."""
    n = displacement.shape[0]
    for i in prange(n):
        for a in range(3):
            displacement[i, a] += dt * velocity[i, a]


@njit_parallel
def kick_drift(displacement, velocity, force, extra_force, mass, gravity, half_dt, dt,
               constraint):
    """v += ½Δt ((f + f_extra)/m + g) for free nodes, then u += Δt v for all but rigid ones
    (one pass)."""
    n = velocity.shape[0]
    for i in prange(n):
        if constraint[i] == RIGID:
            continue
        if constraint[i] == FREE:
            inv = half_dt / mass[i]
            for a in range(3):
                velocity[i, a] += inv * (force[i, a] + extra_force[i, a]) + half_dt * gravity[a]
        for a in range(3):
            displacement[i, a] += dt * velocity[i, a]
