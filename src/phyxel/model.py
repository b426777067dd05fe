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

    @property
    def exact_closest_point(self) -> bool:
        """Whether :meth:`closest_point` is available (triangle meshes)."""
        return hasattr(self.shape, "closest_point")

    def closest_point(self, rest_points: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                              np.ndarray]:
        """Signed distance (m,), closest surface point (m, 3) and outward unit normal of the
        distance field there (m, 3), in rest space, from one exact query (meshes only)."""
        local = (np.asarray(rest_points, float).reshape(-1, 3) - self.offset) @ self.rotation
        distance, closest, face = self.shape.closest_point(local)
        offset = local - closest
        length = np.linalg.norm(offset, axis=1, keepdims=True)
        # ∇φ = sign(φ)(p − c)/|p − c| off the surface; the face normal on it
        on_surface = length[:, 0] <= 1e-12 * (1.0 + np.abs(local).max(initial=0.0))
        normal = np.divide(offset * np.sign(distance)[:, None], length,
                           out=np.zeros_like(offset), where=~on_surface[:, None])
        normal[on_surface] = self.shape.face_normal[face[on_surface]]
        return distance, closest @ self.rotation.T + self.offset, normal @ self.rotation.T


@dataclass(frozen=True)
class Model:
    """Parameters of one run.

    material_params : (m, 8) kernel table (``mechanics._kernels.MATERIAL_COLUMNS``)
    density : (m,) [kg/m³]; gravity : (3,) [m/s²]; time_step [s]; substeps per frame;
    stable_time_step : the leap-frog limit [s] with damping, undamped_time_step without;
    stabilization : κ, the dimensionless zero-energy-mode stabilisation strength;
    fracture_threshold, crack_speed, propagation_history : (m,) per material [Pa],
    α [m/(Pa·s)], γ; bodies : the solids (for inside tests of crack nodes);
    crack_spacing : (b,) spacing of crack nodes and radius of fracture surfels per body [m]:
        the mean boundary surfel radius, or a third of the node spacing if that is larger;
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
    crack_spacing: np.ndarray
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
