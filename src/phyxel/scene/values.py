"""Value types every scene table shares: checked numbers and vectors, the strict base model.

A number outside its interval, a vector of the wrong length or an empty name raises a
:class:`pydantic_core.PydanticCustomError` whose message states what is allowed;
:mod:`phyxel.scene.errors` turns these into :class:`~phyxel.scene.errors.SceneError` lines.
"""

import json
import math
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict
from pydantic_core import PydanticCustomError, core_schema


def _show(value: Any) -> str:
    """A value as the user wrote it, in TOML spelling, kept short."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, dict):
        return "a table"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(_show(item) for item in value) + "]"
    else:
        text = str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value: float) -> str:
    return repr(value) if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class _Range:
    """Annotation: the number must lie in an interval; the error states the interval.

    Written as ``(lo, hi]`` style intervals rather than separate ``gt``/``le`` checks so the
    message always shows the whole allowed range. NaN fails every range.
    """

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    label: str = ""

    def allowed(self) -> str:
        if self.lo is not None and self.hi is not None:
            left = "(" if self.lo_open else "["
            right = ")" if self.hi_open else "]"
            return f"in {left}{_number(self.lo)}, {_number(self.hi)}{right}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {_number(self.lo)}"
        return f"{'<' if self.hi_open else '<='} {_number(self.hi)}"

    def check(self, value: float) -> float:
        ok = True
        if self.lo is not None:
            ok = value > self.lo if self.lo_open else value >= self.lo
        if ok and self.hi is not None:
            ok = value < self.hi if self.hi_open else value <= self.hi
        if not ok:
            raise PydanticCustomError(
                "scene_out_of_range",
                f"{self.label} must be {{allowed}}, got {{got}}".lstrip(),
                {"allowed": self.allowed(), "got": _show(value)},
            )
        return value

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> Any:
        return core_schema.no_info_after_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> Any:
        result = handler(schema)
        if self.lo is not None:
            result["exclusiveMinimum" if self.lo_open else "minimum"] = self.lo
        if self.hi is not None:
            result["exclusiveMaximum" if self.hi_open else "maximum"] = self.hi
        return result


def _three(value: Any) -> Any:
    if not isinstance(value, list | tuple):
        raise PydanticCustomError(
            "scene_vector", "expected 3 numbers, got {got}", {"got": _show(value)}
        )
    if len(value) != 3:
        raise PydanticCustomError(
            "scene_vector",
            "expected 3 numbers, got {count}: {got}",
            {"count": len(value), "got": _show(value)},
        )
    return tuple(value)


def _infinity_word(value: Any) -> Any:
    if isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "infinity"):
        return math.inf
    return value


def _non_empty_text(value: str) -> str:
    if not value.strip():
        raise PydanticCustomError("scene_empty", "must not be empty")
    return value


Positive = Annotated[float, _Range(lo=0, lo_open=True)]
NonNegative = Annotated[float, _Range(lo=0)]
UnitInterval = Annotated[float, _Range(lo=0, hi=1)]

Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_three)]
"""Three finite floats (a TOML array of 3 numbers)."""
PositiveVec3 = Annotated[tuple[Positive, Positive, Positive], BeforeValidator(_three)]
"""Three finite floats, each > 0."""
Color = Annotated[tuple[UnitInterval, UnitInterval, UnitInterval], BeforeValidator(_three)]
"""Linear RGB, each channel in [0, 1]."""


class _Strict(BaseModel):
    """Base of every scene model: unknown keys rejected, immutable, finite floats, no coercion."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _issues(*issues: tuple[tuple[str | int, ...], str]) -> PydanticCustomError:
    """One validation error carrying several problems, each at a location below the raiser."""
    return PydanticCustomError(
        "scene_issues",
        "{summary}",
        {"summary": "; ".join(message for _, message in issues), "issues": list(issues)},
    )
