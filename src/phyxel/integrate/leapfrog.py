"""Kick–drift–kick leap-frog: symplectic, second order, exact momentum conservation when the
internal forces sum to zero (Pauly et al. 2005, §5: "an explicit Leap-frog scheme")."""

from __future__ import annotations

import numpy as np

from phyxel.integrate import _kernels

__all__ = ["kick", "drift", "kick_drift"]


def kick(nodes, internal_force: np.ndarray, external_force: np.ndarray, gravity: np.ndarray,
         half_dt: float, motion: np.ndarray | None = None) -> None:
    """Half-step velocity update of the free nodes from forces [N] and gravity [m/s²].

    ``motion`` (n,) int32 replaces ``nodes.constraint`` to also leave out the nodes of rigid
    fragments (``_kernels.RIGID``)."""
    _kernels.kick(nodes.velocity, internal_force, external_force, nodes.mass, gravity, half_dt,
                  nodes.constraint if motion is None else motion)


def drift(nodes, dt: float) -> None:
    """Full-step displacement update u += Δt v."""
    _kernels.drift(nodes.displacement, nodes.velocity, dt)


def kick_drift(nodes, internal_force: np.ndarray, external_force: np.ndarray,
               gravity: np.ndarray, dt: float, motion: np.ndarray | None = None) -> None:
    """The first half-kick and the drift of a step, fused into one pass over the nodes
    (``motion``: as in :func:`kick`)."""
    _kernels.kick_drift(nodes.displacement, nodes.velocity, internal_force, external_force,
                        nodes.mass, gravity, 0.5 * dt, dt,
                        nodes.constraint if motion is None else motion)
