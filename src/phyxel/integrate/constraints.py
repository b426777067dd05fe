"""Kinematic constraints: nodes whose motion is prescribed (``fixed`` and ``moving``).

A moving constraint carries its nodes rigidly: x(t) = c + v t + R(ω t)(X − c), where R(θ) is
the rotation by |θ| about θ/|θ| (Rodrigues). Two moving constraints with opposite ω twist a
bar about its axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ConstraintSet", "apply_constraints", "rotation_matrix"]


@dataclass(frozen=True)
class ConstraintSet:
    """Constraint parameters (model data). Arrays of shape (c, 3): velocity [m/s],
    angular_velocity [rad/s], center [m]."""

    velocity: np.ndarray
    angular_velocity: np.ndarray
    center: np.ndarray

    @property
    def count(self) -> int:
        return len(self.velocity)

    @classmethod
    def empty(cls) -> ConstraintSet:
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))


def rotation_matrix(rotation_vector: np.ndarray) -> np.ndarray:
    """(3, 3) rotation by angle |θ| [rad] about θ/|θ| (Rodrigues' formula)."""
    angle = float(np.linalg.norm(rotation_vector))
    if angle == 0.0:
        return np.eye(3)
    k = np.asarray(rotation_vector, dtype=float) / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def apply_constraints(nodes, constraints: ConstraintSet, time: float) -> None:
    """Set displacement and velocity of every constrained node to its prescribed motion at
    ``time`` [s]. The motion carries the node's ``origin`` (its rest position at t = 0), so it
    stays right after the body re-references."""
    if constraints.count == 0:
        return
    for c in range(constraints.count):
        members = np.flatnonzero(nodes.constraint == c)
        if len(members) == 0:
            continue
        X = nodes.origin[members]
        center = constraints.center[c]
        omega = constraints.angular_velocity[c]
        moved_center = center + constraints.velocity[c] * time
        x = moved_center + (X - center) @ rotation_matrix(omega * time).T
        nodes.displacement[members] = x - nodes.rest_position[members]
        nodes.velocity[members] = constraints.velocity[c] + np.cross(omega, x - moved_center)
