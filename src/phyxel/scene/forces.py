"""The ``[[forces]]`` array: external force events (explosions).
"""

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field
from pydantic_core import PydanticCustomError

from phyxel.scene.values import NonNegative, Positive, Vec3, _Strict


class ExplosionForce(_Strict):
    """Radial velocity impulse given once, at `time`, to every node (Pauly et al. 2005, Fig. 1).

    A node at distance r from `center` gains ``strength · (1 - r / radius)`` (clamped at 0)
    along the direction away from the centre, or ``strength`` everywhere without a radius.
    """

    kind: Literal["explosion"] = "explosion"
    center: Vec3 = Field(description="Centre of the explosion [m].")
    strength: float = Field(
        description="Speed given at the centre, pointing away from it [m/s]; negative implodes."
    )
    radius: Positive | None = Field(
        None,
        description="Distance where the impulse has fallen linearly to 0 [m]; "
        "absent = same strength everywhere.",
    )
    time: NonNegative = Field(0.0, description="Simulation time of the impulse [s], >= 0.")


def _require_kind(value: Any) -> Any:
    if isinstance(value, dict) and "kind" not in value:
        raise PydanticCustomError(
            "scene_missing_kind", "required key 'kind' is missing; allowed kinds: explosion"
        )
    return value


Force = Annotated[ExplosionForce, BeforeValidator(_require_kind)]
"""An external force event, chosen by ``kind``: explosion (the only kind so far)."""
