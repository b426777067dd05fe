"""The ``[materials.<name>]`` tables: elastic, plastic and fracture parameters.
"""

import math
from typing import Annotated

from pydantic import BeforeValidator, Field

from phyxel.scene.values import (
    Color,
    NonNegative,
    Positive,
    UnitInterval,
    _infinity_word,
    _Range,
    _Strict,
)


class Material(_Strict):
    """Elastic, plastic and fracture parameters of one material (Pauly et al. 2005, §2–3)."""

    density: Positive = Field(description="Mass density ρ [kg/m³] (> 0).")
    young: Positive = Field(description="Young's modulus E [Pa] (> 0).")
    poisson: Annotated[
        float, _Range(lo=-1, hi=0.5, lo_open=True, hi_open=True, label="Poisson ratio")
    ] = Field(description="Poisson ratio ν, dimensionless, in (-1, 0.5).")
    volume_stiffness: NonNegative = Field(
        0.0, description="Volume-conservation stiffness k_v [Pa] on (det F - 1)², >= 0."
    )
    damping: NonNegative = Field(
        0.0, description="Kelvin–Voigt (strain-rate) damping time [s], >= 0; 0 = undamped."
    )
    plastic_yield: NonNegative = Field(
        0.0, description="Elastic limit (Frobenius norm of elastic strain), >= 0; 0 = elastic."
    )
    plastic_creep: NonNegative = Field(
        0.0, description="Rate at which strain beyond the yield becomes plastic [1/s], >= 0."
    )
    plastic_max: NonNegative = Field(
        0.0, description="Largest norm of the plastic strain, dimensionless, >= 0; 0 = no cap."
    )
    fracture_threshold: Annotated[
        float,
        BeforeValidator(_infinity_word),
        _Range(lo=0, lo_open=True, label="fracture threshold"),
    ] = Field(
        math.inf,
        allow_inf_nan=True,
        description="Tensile principal stress that starts a crack [Pa], > 0; inf (or the "
        'string "inf") = never breaks.',
    )
    crack_speed: NonNegative | None = Field(
        None,
        description="Crack propagation factor α [m/(Pa·s)] in d = α λ (v × t), >= 0; absent = "
        "a crack at the threshold stress runs at half the Rayleigh wave speed.",
    )
    propagation_history: UnitInterval = Field(
        0.0, description="Weight γ of the previous propagation direction, in [0, 1]."
    )
    rereference_strain: Annotated[
        float,
        BeforeValidator(_infinity_word),
        _Range(lo=0, lo_open=True, label="re-reference strain"),
    ] = Field(
        math.inf,
        allow_inf_nan=True,
        description="Norm of the plastic strain flowed since a body's last re-reference at "
        "which a body of this material takes its current shape as its new rest shape (highly "
        "plastic materials, Pauly et al. 2005, §5; at most once in a quarter frame), "
        '> 0; inf (or "inf") = never. A body with cracks no longer re-references.',
    )
    ductile_strain: Annotated[
        float,
        BeforeValidator(_infinity_word),
        _Range(lo=0, lo_open=True, label="ductile strain"),
    ] = Field(
        math.inf,
        allow_inf_nan=True,
        description="Norm of the true (Hencky) strain of the deformation a re-referencing "
        "material has gone through (accumulated as a tensor over its re-references, averaged "
        "over a node's support) at which it tears: where it is exceeded the fracture threshold "
        "drops to the uniaxial yield stress young × plastic_yield / √(1 + 2 poisson²), so the "
        "drawing stress starts a crack; a crack front in this material tears through all "
        'material ahead of it that flows at that stress, > 0; inf (or "inf") = never.',
    )
    color: Color = Field((0.75, 0.72, 0.68), description="Linear RGB albedo, each in [0, 1].")

    @property
    def lame_lambda(self) -> float:
        """First Lamé parameter λ = Eν / ((1 + ν)(1 - 2ν)) [Pa]."""
        nu = self.poisson
        return self.young * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def lame_mu(self) -> float:
        """Shear modulus μ = E / (2(1 + ν)) [Pa]."""
        return self.young / (2.0 * (1.0 + self.poisson))

    @property
    def wave_speed(self) -> float:
        """Pressure wave speed c = sqrt((λ + 2μ + k_v) / ρ) [m/s] used by the CFL step."""
        stiffness = self.lame_lambda + 2.0 * self.lame_mu + self.volume_stiffness
        return math.sqrt(stiffness / self.density)

    @property
    def rayleigh_speed(self) -> float:
        """Rayleigh surface wave speed c_R ≈ c_s (0.862 + 1.14 ν) / (1 + ν) [m/s] (Viktorov's
        approximation), the limiting speed of a running crack."""
        shear = math.sqrt(self.lame_mu / self.density)
        return shear * (0.862 + 1.14 * self.poisson) / (1.0 + self.poisson)

    @property
    def crack_speed_factor(self) -> float:
        """α [m/(Pa·s)]: ``crack_speed`` if given, else ½ c_R / threshold (0 if unbreakable)."""
        if self.crack_speed is not None:
            return self.crack_speed
        if not math.isfinite(self.fracture_threshold):
            return 0.0
        return 0.5 * self.rayleigh_speed / self.fracture_threshold
