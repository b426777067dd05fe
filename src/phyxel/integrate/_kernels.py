"""numba kernels of the leap-frog integrator (Pauly et al. 2005, §5 and Fig. 8)."""

from __future__ import annotations

from phyxel._jit import njit_parallel, prange


@njit_parallel
def kick(velocity, force, extra_force, mass, gravity, half_dt, constraint):
    """v += ½Δt ((f + f_extra)/m + g) for nodes that are not constrained (constraint < 0)."""
    n = velocity.shape[0]
    for i in prange(n):
        if constraint[i] >= 0:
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
    """v += ½Δt ((f + f_extra)/m + g) for free nodes, then u += Δt v for all (one pass)."""
    n = velocity.shape[0]
    for i in prange(n):
        if constraint[i] < 0:
            inv = half_dt / mass[i]
            for a in range(3):
                velocity[i, a] += inv * (force[i, a] + extra_force[i, a]) + half_dt * gravity[a]
        for a in range(3):
            displacement[i, a] += dt * velocity[i, a]
