"""Frozen per-run parameters: what the builder derived from the scene and never changes.

Anything indexed by node lives in the state (``phyxel.state``), not here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.contact.obstacles import ObstacleSet
from phyxel.integrate.constraints import ConstraintSet

__all__ = ["Model", "Explosion", "BodyGeometry"]


@dataclass(frozen=True)
class Explosion:
    """Radial velocity impulse: ``strength`` [m/s] at ``center`` [m], falling linearly to 0 at
    ``radius`` [m] (None: uniform), applied once when the clock passes ``time`` [s]."""

    center: np.ndarray
    strength: float
    radius: float | None
    time: float


@dataclass(frozen=True)
class BodyGeometry:
    """A body's solid in its own frame and the rigid map to rest space: X = R x + offset."""

    shape: object
    rotation: np.ndarray
    offset: np.ndarray

    def signed_distance(self, rest_points: np.ndarray) -> np.ndarray:
        """(m,) signed distance of rest-space points to the body surface [m], < 0 inside."""
        local = (np.asarray(rest_points, float) - self.offset) @ self.rotation
        return self.shape.signed_distance(local)


@dataclass(frozen=True)
class Model:
    """Parameters of one run.

    material_params : (m, 8) kernel table (``mechanics._kernels.MATERIAL_COLUMNS``)
    density : (m,) [kg/m³]; gravity : (3,) [m/s²]; time_step [s]; substeps per frame;
    stable_time_step : the leap-frog limit [s] with damping, undamped_time_step without;
    stabilization : κ, the dimensionless zero-energy-mode stabilisation strength;
    fracture_threshold, crack_speed, propagation_history : (m,) per material [Pa],
    α [m/(Pa·s)], γ; bodies : the solids (for inside tests of crack nodes);
    surfel_spacing : (b,) mean boundary surfel radius per body [m];
    crack_samples : random points per step tested for crack initiation;
    fracture_interval : time steps per fracture update (the stage runs every this many
    steps with their summed Δt; see ``builder.fracture_interval``);
    contact_friction : Coulomb coefficient between parts; self_contact : far-apart parts of
    one piece collide too; rigid_fragment_nodes : pieces with fewer nodes move rigidly (0: off).
    control : ``phyxel.fracture.control.FractureControl`` (painted cracks, threshold
    textures, pre-scoring), None without any.
    resample_omega : Ω_min of dynamic resampling (§4), 0 = off; min_support_radius : (b,) the
    smallest support radius resampling gives a node of each body [m]; rereference_strain : (m,)
    Green strain norm at which a body of each material re-references (inf = never, §5);
    ductile_strain : (m,) accumulated Hencky strain norm at which it tears (inf = never).
    """

    name: str
    material_names: tuple[str, ...]
    material_params: np.ndarray
    density: np.ndarray
    gravity: np.ndarray
    obstacles: ObstacleSet
    constraints: ConstraintSet
    explosions: tuple[Explosion, ...]
    frames: int
    fps: float
    cfl: float
    stabilization: float
    seed: int
    time_step: float
    substeps: int
    stable_time_step: float
    undamped_time_step: float
    speed_limit: float
    fracture_threshold: np.ndarray
    crack_speed: np.ndarray
    propagation_history: np.ndarray
    bodies: tuple[BodyGeometry, ...]
    surfel_spacing: np.ndarray
    crack_samples: int = 0
    fracture_interval: int = 1
    contact_friction: float = 0.5
    self_contact: bool = False
    rigid_fragment_nodes: int = 8
    control: object = None
    resample_omega: float = 0.0
    min_support_radius: np.ndarray | None = None
    rereference_strain: np.ndarray | None = None
    ductile_strain: np.ndarray | None = None

    @property
    def frame_time(self) -> float:
        """Simulated seconds per output frame."""
        return 1.0 / self.fps
