"""Scene errors: :class:`SceneError`, and the translation of pydantic and TOML errors into it.

Every message names the key path in TOML terms (``materials.glass.poisson``,
``bodies[0].shape.radius``) and what is allowed there.
"""

import difflib
import json
import re
import tomllib
import types
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError

from phyxel.scene.values import _show

if TYPE_CHECKING:
    from phyxel.scene.scene_file import Scene


class SceneError(Exception):
    """A mistake in a scene: bad TOML, a missing file, or a value that fails validation.

    ``source`` is the scene file path (or ``"<scene>"``); ``issues`` is a list of
    ``(where, message)`` pairs, ``where`` being a TOML key path such as ``bodies[0].shape``,
    ``"top level"``, or a ``line L, column C`` position. ``str(error)`` has one issue per line.
    """

    def __init__(self, source: str, issues: list[tuple[str, str]]):
        self.source = source
        self.issues = list(dict.fromkeys(issues))
        super().__init__(
            "\n".join(
                f"{source}: {where}: {message}" if where else f"{source}: {message}"
                for where, message in self.issues
            )
        )



def _did_you_mean(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _names(names: list[str]) -> str:
    return ", ".join(names) if names else "(none)"



def _validate(
    cls: "type[Scene]", data: dict[str, Any], base_dir: str | Path, source: str
) -> "Scene":
    try:
        return cls.model_validate(data, context={"base_dir": Path(base_dir)})
    except ValidationError as error:
        issues: list[tuple[str, str]] = []
        for detail in error.errors(include_url=False):
            issues.extend(_translate(detail, cls))
        raise SceneError(source, issues) from None


def _toml_syntax_issue(error: tomllib.TOMLDecodeError) -> tuple[str, str]:
    message = str(error)
    match = re.search(r"\s*\(at line (\d+), column (\d+)\)\s*$", message)
    if match is None:
        match = re.search(r"\s*\(at end of document\)\s*$", message)
        where = "end of document" if match else ""
    else:
        where = f"line {match.group(1)}, column {match.group(2)}"
    reason = message[: match.start()] if match else message
    return where, f"invalid TOML: {reason}"


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _unwrap(annotation: Any) -> Any:
    """Strip Annotated and Optional to the type that validates the value."""
    while True:
        if get_origin(annotation) is Annotated:
            annotation = get_args(annotation)[0]
            continue
        if get_origin(annotation) in (Union, types.UnionType):
            members = [arg for arg in get_args(annotation) if arg is not type(None)]
            if len(members) == 1:
                annotation = members[0]
                continue
        return annotation


def _kinds(annotation: Any) -> dict[str, type[BaseModel]]:
    """For a union of models told apart by a ``kind`` literal: kind -> model."""
    if get_origin(annotation) not in (Union, types.UnionType):
        return {}
    kinds = {}
    for member in map(_unwrap, get_args(annotation)):
        if isinstance(member, type) and issubclass(member, BaseModel):
            field = member.model_fields.get("kind")
            if field is not None and get_origin(field.annotation) is Literal:
                kinds.update(dict.fromkeys(get_args(field.annotation), member))
    return kinds


def _child(annotation: Any, key: str | int) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        field = annotation.model_fields.get(key) if isinstance(key, str) else None
        return field.annotation if field is not None else None
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is dict and len(args) == 2:
        return args[1]
    if origin is list and args:
        return args[0]
    if origin is tuple and args and isinstance(key, int):
        return args[key] if key < len(args) else None
    return None


def _locate(loc: tuple[str | int, ...], root: type[BaseModel]) -> tuple[str, Any]:
    """A pydantic location below ``root`` (the :class:`Scene`) as a TOML key path, and the
    (unwrapped) type expected there.

    Pydantic puts the ``kind`` tag of a discriminated union into the location
    (``bodies.0.shape.sphere.radius``); it is dropped from the path.
    """
    parts: list[str | int] = []
    annotation: Any = root
    for key in loc:
        annotation = _unwrap(annotation)
        kinds = _kinds(annotation)
        if isinstance(key, str) and key in kinds:
            annotation = kinds[key]
            continue
        parts.append(key)
        annotation = _child(annotation, key)
    path = ""
    for part in parts:
        if isinstance(part, int):
            path += f"[{part}]"
        else:
            text = part if _BARE_KEY.match(part) else json.dumps(part, ensure_ascii=False)
            path += f".{text}" if path else text
    return path or "top level", _unwrap(annotation)


_TYPE_NAMES = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "a string",
    "finite_number": "a finite number",
    "list_type": "an array",
    "tuple_type": "an array",
    "dict_type": "a table",
    "model_type": "a table",
    "model_attributes_type": "a table",
}


def _translate(detail: dict[str, Any], root: type[BaseModel]) -> list[tuple[str, str]]:
    """One pydantic error as ``(key path, message)`` issues in the scene's own terms."""
    kind, loc = detail["type"], tuple(detail["loc"])
    ctx = detail.get("ctx") or {}
    value = detail.get("input")

    if kind == "scene_issues":
        return [(_locate(loc + tuple(at), root)[0], message) for at, message in ctx["issues"]]
    if kind == "missing":
        where, parent = _locate(loc[:-1], root)
        message = f"required key {loc[-1]!r} is missing"
        choices = get_args(_unwrap(_child(parent, loc[-1])))
        if loc[-1] == "kind" and choices:
            message += f"; allowed kinds: {', '.join(choices)}"
        return [(where, message)]
    if kind == "extra_forbidden":
        where, parent = _locate(loc[:-1], root)
        key = str(loc[-1])
        allowed = (
            list(parent.model_fields)
            if isinstance(parent, type) and issubclass(parent, BaseModel)
            else []
        )
        hint = _did_you_mean(key, allowed) or (
            f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        )
        return [(where, f"unknown key {key!r}{hint}")]

    where, annotation = _locate(loc, root)
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        kinds = list(_kinds(annotation))
        allowed = f"allowed kinds: {', '.join(kinds)}"
        if kind == "union_tag_not_found":
            if not isinstance(value, dict):
                return [(where, f"must be a table with a 'kind' key, got {_show(value)}")]
            return [(where, f"required key 'kind' is missing; {allowed}")]
        tag = str(ctx.get("tag", value.get("kind") if isinstance(value, dict) else value))
        return [(where, f"unknown kind {_show(tag)}; {allowed}{_did_you_mean(tag, kinds)}")]
    if kind == "literal_error":
        choices = (
            [str(choice) for choice in get_args(annotation)]
            if get_origin(annotation) is Literal
            else []
        )
        if loc and loc[-1] == "kind":
            where = _locate(loc[:-1], root)[0]
            return [
                (
                    where,
                    f"unknown kind {_show(value)}; allowed kinds: {', '.join(choices)}"
                    f"{_did_you_mean(str(value), choices)}",
                )
            ]
        return [(where, f"must be one of {', '.join(map(repr, choices))}, got {_show(value)}")]
    if kind in _TYPE_NAMES:
        return [(where, f"must be {_TYPE_NAMES[kind]}, got {_show(value)}")]
    message = detail["msg"]
    if kind == "value_error":
        message = message.removeprefix("Value error, ")
    elif not kind.startswith("scene_"):
        message = re.sub(r"^Input should be", "must be", message) + f", got {_show(value)}"
    return [(where, message)]
