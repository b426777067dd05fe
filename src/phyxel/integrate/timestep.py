"""The automatic time step: users never pick Δt.

The leap-frog scheme is stable for Δt < 2/ω_max, where ω_max² is the largest eigenvalue of
M⁻¹K, the linearised internal force operator of the discretisation at rest. We estimate it by
power iteration on M^{-1/2} K M^{-1/2}, using the force kernel itself for K·x, so the estimate
includes the actual neighbourhoods, the volume term and the stabilisation. With Kelvin–Voigt
damping (time τ) the limit shrinks to 2/ω (√(1+ζ²) − ζ), ζ = τω/2.

DESIGN.md's rule of thumb Δt = cfl · min h / c, c = √((λ+2μ+k_v)/ρ), is reported beside it
(``phyxel info``); the measured operator is the safer of the two because the MLS support spans
two node spacings and the stabilisation adds stiffness the formula does not see.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from phyxel.mechanics import _kernels as mech
from phyxel.mechanics.forces import ForceBuffers, compute_internal_forces

__all__ = ["max_frequency", "stable_time_step", "wave_speed_time_step"]


def max_frequency(nodes, nbr, params, stab_coef, iterations: int = 60, seed: int = 0) -> float:
    """ω_max [rad/s] of the free nodes' linearised dynamics at rest (power iteration)."""
    n = nodes.count
    free = nodes.constraint < 0
    if n == 0 or not free.any():
        return 0.0
    undamped = params.copy()
    undamped[:, mech.DAMPING] = 0.0
    scale = float(np.median(nodes.spacing)) * 1e-6
    probe = SimpleNamespace(
        rest_position=nodes.rest_position, displacement=np.zeros((n, 3)),
        velocity=np.zeros((n, 3)), volume=nodes.volume, material=nodes.material,
        plastic_strain=nodes.plastic_strain.copy(),
    )
    buffers = ForceBuffers.allocate(n, nbr.pair_count)
    buffers.stab_coef[:] = stab_coef
    inv_sqrt_m = 1.0 / np.sqrt(nodes.mass)
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, 3)) * free[:, None]
    x /= np.linalg.norm(x)
    lam = 0.0
    for _ in range(iterations):
        probe.displacement[:] = scale * x * inv_sqrt_m[:, None]
        force = compute_internal_forces(probe, nbr, undamped, buffers)
        y = -(force * inv_sqrt_m[:, None]) / scale * free[:, None]
        lam = float(np.sum(x * y))
        norm = np.linalg.norm(y)
        if norm == 0.0:
            return 0.0
        x = y / norm
    return float(np.sqrt(max(lam, 0.0)) * 1.05)


def stable_time_step(omega_max: float, damping_time: float) -> float:
    """Largest stable leap-frog step [s] for frequency ω_max and Kelvin–Voigt time τ."""
    if omega_max <= 0.0:
        return np.inf
    zeta = 0.5 * damping_time * omega_max
    return 2.0 / omega_max * (np.sqrt(1.0 + zeta * zeta) - zeta)


def wave_speed_time_step(support_radius: np.ndarray, params: np.ndarray, density: np.ndarray,
                         material: np.ndarray) -> float:
    """DESIGN.md's estimate min_i h_i / c_i with c = √((λ+2μ+k_v)/ρ) [s] (cfl = 1)."""
    p = params[material]
    c = np.sqrt((p[:, mech.LAMBDA] + 2 * p[:, mech.MU] + p[:, mech.VOLUME_STIFFNESS])
                / density[material])
    return float(np.min(support_radius / c))
