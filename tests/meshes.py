"""The shared third-party test meshes (``../shared/data/meshes``), skipped when absent."""

from __future__ import annotations

from pathlib import Path

import pytest

MESHES = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"


def mesh_path(name: str) -> Path:
    """Path of a shared test mesh, or skip the test with the reason."""
    if not MESHES.is_dir():
        pytest.skip(f"test meshes not found at {MESHES} (shared data folder absent)")
    path = MESHES / name
    if not path.is_file():
        pytest.skip(f"test mesh {path} absent")
    return path
