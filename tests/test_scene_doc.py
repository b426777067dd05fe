"""docs/scene-format.md lists every scene key the code accepts (so the two cannot drift)."""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

from pydantic import BaseModel

from phyxel import scene

DOC = (Path(__file__).resolve().parents[1] / "docs" / "scene-format.md").read_text("utf-8")


def test_every_scene_key_is_documented():
    modules = [importlib.import_module(f"{scene.__name__}.{info.name}")
               for info in pkgutil.iter_modules(scene.__path__)]
    models = [obj for module in modules for obj in vars(module).values()
              if isinstance(obj, type) and issubclass(obj, BaseModel) and obj.__module__ ==
              module.__name__ and not obj.__name__.startswith("_")]
    assert len(models) > 10
    missing = [f"{model.__name__}.{name}" for model in models for name in model.model_fields
               if f"`{name}`" not in DOC]
    assert not missing, f"undocumented scene keys: {missing}"
