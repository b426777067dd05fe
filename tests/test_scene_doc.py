"""docs/scene-format.md lists every scene key the code accepts (so the two cannot drift)."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel

from phyxel import scene

DOC = (Path(__file__).resolve().parents[1] / "docs" / "scene-format.md").read_text("utf-8")


def test_every_scene_key_is_documented():
    models = [obj for obj in vars(scene).values()
              if isinstance(obj, type) and issubclass(obj, BaseModel) and obj.__module__ ==
              scene.__name__ and not obj.__name__.startswith("_")]
    assert len(models) > 10
    missing = [f"{model.__name__}.{name}" for model in models for name in model.model_fields
               if f"`{name}`" not in DOC]
    assert not missing, f"undocumented scene keys: {missing}"
