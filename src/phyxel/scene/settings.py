"""The ``[simulation]`` table: frames, time step safety, gravity, solver options.
"""

from typing import Annotated

from pydantic import Field

from phyxel.scene.values import NonNegative, Vec3, _Range, _Strict


class SimulationSettings(_Strict):
    """Global settings of a run: output frames, time step safety, gravity, randomness."""

    frames: Annotated[int, _Range(lo=0, lo_open=True)] = Field(
        60, description="Number of output frames (> 0)."
    )
    fps: Annotated[float, _Range(lo=0, lo_open=True)] = Field(
        30.0, description="Output frames per second [1/s] (> 0)."
    )
    cfl: Annotated[float, _Range(lo=0, hi=1, lo_open=True)] = Field(
        0.4,
        description="Time step as a fraction of the stable leap-frog step, which phyxel "
        "measures on the discretised operator (2/ω_max), in (0, 1]; never set dt by hand.",
    )
    gravity: Vec3 = Field((0.0, -9.81, 0.0), description="Gravitational acceleration [m/s²].")
    seed: Annotated[int, _Range(lo=0)] = Field(
        0, description="Seed of every random choice (sampling jitter), >= 0."
    )
    crack_samples: Annotated[int, _Range(lo=0)] = Field(
        16,
        description="Random surface and interior points per step where the stress is tested "
        "for crack initiation, besides every node (Pauly et al. 2005, §3.2), >= 0.",
    )
    contact_friction: NonNegative = Field(
        0.5,
        description="Coulomb friction coefficient between parts that touch (fragments, "
        "bodies), >= 0.",
    )
    self_contact: bool = Field(
        False,
        description="Also let far-apart parts of one connected piece collide (a bar folded "
        "onto itself); costs a contact search every step even for a single piece.",
    )
    rigid_fragment_nodes: Annotated[int, _Range(lo=0)] = Field(
        8,
        description="Pieces with fewer nodes than this move as rigid bodies (Pauly et al. "
        "2005, §6), >= 0; 0 = never.",
    )
    stabilization: Annotated[float, _Range(lo=0)] = Field(
        0.1,
        description="Strength of the zero-energy-mode (hourglass) stabilization, >= 0, "
        "dimensionless: the penalty on the non-affine displacement u_j - u_i - G_i X_ij as a "
        "fraction of the elastic stiffness (Ganzenmüller 2015). 0 turns it off.",
    )
    resample_omega: Annotated[float, _Range(lo=0)] = Field(
        0.0,
        description="Ω_min of dynamic resampling (Pauly et al. 2005, §4; the paper uses 10): a "
        "node whose normalised weight sum Ω falls below it (and below its initial Ω) gets new "
        "nodes in its support, >= 0; 0 (the default) turns resampling off.",
    )
    resample_min_radius: Annotated[float, _Range(lo=0, hi=1, lo_open=True)] = Field(
        0.85,
        description="Smallest support radius resampling gives a node, as a fraction of the "
        "body's smallest initial support radius, in (0, 1]; raised to 1.25 × cfl so the time "
        "step stays stable.",
    )
