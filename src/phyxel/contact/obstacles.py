"""Static obstacles (plane, sphere, box) and their penalty contact forces.

Penalty contact after O'Brien and Hodgins 1999 as used by Pauly et al. 2005, §5. The spring is
set from the time step (ω_c = 0.3/Δt per unit mass) so contact never limits stability and the
resting penetration stays far below a node spacing; the damper is critical for ω_c scaled by
``restitution_damping``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.contact import _kernels

__all__ = ["ObstacleSet", "obstacle_forces"]

CONTACT_OMEGA_DT = 0.3
"""Contact spring frequency × Δt."""
CONTACT_DAMPING_RATIO = 0.2
"""Fraction of critical damping in the normal direction (some bounce remains)."""


@dataclass(frozen=True)
class ObstacleSet:
    """Obstacle table: kind (m,) int32, geometry (m, 7) float64, friction (m,) float64."""

    kind: np.ndarray
    geometry: np.ndarray
    friction: np.ndarray

    @property
    def count(self) -> int:
        return len(self.kind)

    @classmethod
    def from_scene(cls, obstacles) -> ObstacleSet:
        kinds, rows, friction = [], [], []
        for obs in obstacles:
            row = np.zeros(7)
            if obs.kind == "plane":
                kinds.append(_kernels.PLANE)
                normal = np.asarray(obs.normal, float)
                row[:3], row[3:6] = obs.point, normal / np.linalg.norm(normal)
            elif obs.kind == "sphere":
                kinds.append(_kernels.SPHERE)
                row[:3], row[6] = obs.center, obs.radius
            else:
                kinds.append(_kernels.BOX)
                row[:3], row[3:6] = obs.center, 0.5 * np.asarray(obs.size, float)
            rows.append(row)
            friction.append(obs.friction)
        return cls(np.asarray(kinds, np.int32), np.asarray(rows, float).reshape(-1, 7),
                   np.asarray(friction, float))


def obstacle_forces(nodes, obstacles: ObstacleSet, dt: float, out_force: np.ndarray) -> None:
    """Add contact forces of all obstacles to ``out_force`` (n, 3) [N]."""
    if obstacles.count == 0:
        return
    omega = CONTACT_OMEGA_DT / dt
    _kernels.obstacle_forces(
        nodes.rest_position, nodes.displacement, nodes.velocity, nodes.mass,
        nodes.contact_radius, nodes.constraint,
        obstacles.kind, obstacles.geometry, obstacles.friction, omega * omega,
        2.0 * CONTACT_DAMPING_RATIO * omega, dt, out_force,
    )
