"""A node bouncing on an obstacle: the normal restitution of the approach-only damper
(``contact.obstacles``) against its closed form, and friction's loss."""

from __future__ import annotations

import numpy as np
import pytest

from phyxel.contact import _kernels
from phyxel.contact.obstacles import (
    CONTACT_OMEGA_DT,
    OBSTACLE_DAMPING_RATIO,
    obstacle_restitution,
)


def _bounce(v0: np.ndarray, ratio: float, friction: float = 0.0, dt: float = 1e-4,
            omega_dt: float = CONTACT_OMEGA_DT) -> np.ndarray:
    """A free node (mass 0.01 kg, contact radius 1 mm) hitting the plane y = 0 with velocity
    v0, no gravity, leap-frog as the simulation's; its velocity after the contact."""
    X = np.array([[0.0, 0.0015, 0.0]])
    u, v = np.zeros((1, 3)), np.array([v0], float)
    mass, radius, constraint = np.array([0.01]), np.array([0.001]), np.array([-1], np.int32)
    kind = np.array([_kernels.PLANE], np.int32)
    geometry = np.array([[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    omega = omega_dt / dt
    steps = int(20 / omega_dt)  # about three contact times
    force = np.zeros((1, 3))

    def contact():
        force[:] = 0.0
        _kernels.obstacle_forces(X, u, v, mass, radius, constraint, kind, geometry,
                                 np.zeros((1, 3)), np.array([friction]), omega * omega,
                                 2.0 * ratio * omega, dt, force)

    contact()
    for _ in range(steps):
        v += 0.5 * dt * force / mass[:, None]
        u += dt * v
        contact()
        v += 0.5 * dt * force / mass[:, None]
    assert u[0, 1] + X[0, 1] > radius[0]  # it has left the plane
    return v[0]


@pytest.mark.parametrize("ratio", [0.2, 0.5, OBSTACLE_DAMPING_RATIO])
def test_normal_restitution_is_the_closed_form_of_the_approach_only_damper(ratio):
    # continuous time (a fine step): a damped quarter swing in, an undamped one out
    fine = _bounce(np.array([0.0, -1.0, 0.0]), ratio, omega_dt=0.01)
    np.testing.assert_allclose(fine[1], obstacle_restitution(ratio), rtol=0.01)
    # the simulation's step (ω Δt = 0.3) resolves the contact in about ten steps
    out = _bounce(np.array([0.0, -1.0, 0.0]), ratio)
    np.testing.assert_allclose(out[1], obstacle_restitution(ratio), rtol=0.1)


def test_a_chip_keeps_a_seventh_of_its_drop_height_and_friction_slows_its_slide():
    e = obstacle_restitution()
    np.testing.assert_allclose(e, np.exp(-1.0))
    assert e * e < 0.15  # bounce height / drop height (was 0.57 at ζ = 0.2)
    v0 = np.array([2.0, -1.0, 0.0])
    free = _bounce(v0, OBSTACLE_DAMPING_RATIO)
    rough = _bounce(v0, OBSTACLE_DAMPING_RATIO, friction=0.5)
    np.testing.assert_allclose(free[0], 2.0, rtol=1e-12)  # no friction: the slide is kept
    np.testing.assert_allclose(rough[1], free[1], rtol=1e-12)  # friction is tangential
    # Coulomb while sliding: the tangential impulse is μ times the normal one, (1 + e) m |v_n|
    np.testing.assert_allclose(2.0 - rough[0], 0.5 * (1.0 + rough[1]), rtol=1e-6)
