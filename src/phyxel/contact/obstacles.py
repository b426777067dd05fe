"""Obstacles (plane, sphere, box), static or moving, and their penalty contact forces.

A moving obstacle is kinematic: its prescribed motion is x(t) = x(0) + v min(t, t_stop), a
projectile or a press; nodes feel it through the relative velocity (damping, friction).

Penalty contact after O'Brien and Hodgins 1999 as used by Pauly et al. 2005, §5. The spring is
set from the time step (ω_c = 0.3/Δt per unit mass) so contact never limits stability and the
resting penetration stays far below a node spacing. The obstacles' damper acts on approach
only (so it never pulls a leaving node back) and is critical (OBSTACLE_DAMPING_RATIO = 1):
the normal restitution of a node then is e = exp(−ζ/√(1−ζ²) · atan(√(1−ζ²)/ζ)) → 1/e ≈ 0.37
as ζ → 1 (a damped quarter swing in, an undamped one out), whatever the node's mass or speed:
a chip falling on the ground bounces to 1/e² ≈ 14% of its height, not 50–80% as with ζ = 0.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.contact import _kernels

__all__ = ["ObstacleSet", "obstacle_forces", "obstacle_restitution"]

CONTACT_OMEGA_DT = 0.3
"""Contact spring frequency × Δt."""
CONTACT_DAMPING_RATIO = 0.2
"""Fraction of critical damping in the normal direction between fragments (some bounce
remains)."""
OBSTACLE_DAMPING_RATIO = 1.0
"""Fraction of critical damping of the obstacles' normal damper, on approach only: a
restitution of 1/e ≈ 0.37 (``obstacle_restitution``)."""


def obstacle_restitution(ratio: float = OBSTACLE_DAMPING_RATIO) -> float:
    """Normal restitution of a node on an obstacle with an approach-only damper of damping
    ratio ζ ≤ 1 (the closed form of the module docstring; ζ = 1 is its limit 1/e)."""
    if ratio >= 1.0:
        return float(np.exp(-1.0))
    root = np.sqrt(1.0 - ratio * ratio)
    return float(np.exp(-ratio / root * np.arctan2(root, ratio)))


@dataclass(frozen=True)
class ObstacleSet:
    """Obstacle table: kind (m,) int32, geometry (m, 7) float64 at t = 0, friction (m,)
    float64, velocity (m, 3) float64 [m/s], stop_time (m,) float64 [s] (inf: never stops)."""

    kind: np.ndarray
    geometry: np.ndarray
    friction: np.ndarray
    velocity: np.ndarray = None
    stop_time: np.ndarray = None

    def __post_init__(self):
        if self.velocity is None:
            object.__setattr__(self, "velocity", np.zeros((len(self.kind), 3)))
        if self.stop_time is None:
            object.__setattr__(self, "stop_time", np.full(len(self.kind), np.inf))

    @property
    def count(self) -> int:
        return len(self.kind)

    @property
    def moving(self) -> bool:
        return bool(np.any(self.velocity != 0.0))

    def at(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """Geometry (m, 7) and velocity (m, 3) [m/s] at ``time`` [s]: the point or centre
        moved by v min(t, t_stop); a stopped obstacle has velocity 0."""
        if not self.moving:
            return self.geometry, self.velocity
        geometry = self.geometry.copy()
        travel = np.minimum(time, self.stop_time)[:, None] * self.velocity
        geometry[:, :3] += travel
        velocity = np.where((time < self.stop_time)[:, None], self.velocity, 0.0)
        return geometry, velocity

    @classmethod
    def from_scene(cls, obstacles) -> ObstacleSet:
        kinds, rows, friction, velocity, stop = [], [], [], [], []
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
            velocity.append(obs.velocity)
            stop.append(np.inf if obs.stop_time is None else obs.stop_time)
        return cls(np.asarray(kinds, np.int32), np.asarray(rows, float).reshape(-1, 7),
                   np.asarray(friction, float), np.asarray(velocity, float).reshape(-1, 3),
                   np.asarray(stop, float))


def obstacle_forces(nodes, obstacles: ObstacleSet, dt: float, out_force: np.ndarray,
                    time: float = 0.0) -> None:
    """Add contact forces of all obstacles, where they are at ``time`` [s], to
    ``out_force`` (n, 3) [N]."""
    if obstacles.count == 0:
        return
    omega = CONTACT_OMEGA_DT / dt
    geometry, velocity = obstacles.at(time)
    _kernels.obstacle_forces(
        nodes.rest_position, nodes.displacement, nodes.velocity, nodes.mass,
        nodes.contact_radius, nodes.constraint,
        obstacles.kind, geometry, velocity, obstacles.friction, omega * omega,
        2.0 * OBSTACLE_DAMPING_RATIO * omega, dt, out_force,
    )
