"""A self-describing run directory (DESIGN.md "Outputs", STYLE.md §12).

    manifest.json         scene, command, versions, git commit, seed, sizes, status
    stats.jsonl           one JSON line per frame
    frames/surfels_NNNN.ply, frames/nodes_NNNN.npz (surfels with their splat axes and
                                                  crease lines, see phyxel.io.ply)
    frames/cracks_NNNN.json  the crack fronts: polylines in rest and world space
    checkpoint.npz        the whole state at the last frame written
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
import subprocess
from pathlib import Path

import numpy as np

from phyxel.io.ply import SPLAT_FIELDS, write_surfels
from phyxel.render.splat_frame import CreaseCache, splat_frame

__all__ = ["RunDirectory", "versions", "git_commit"]


def versions() -> dict[str, str]:
    """Versions of phyxel and the libraries that shape its numbers."""
    import numba
    import scipy

    import phyxel

    return {"phyxel": phyxel.__version__, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__}


def git_commit() -> str | None:
    """Commit of the phyxel source tree, if it is a git checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


class RunDirectory:
    """Writes one run's outputs; frames are flushed as they come, so a crash keeps them."""

    def __init__(self, path: Path, manifest: dict, write_nodes: bool):
        self.path = path
        self.manifest = manifest
        self.write_nodes = write_nodes
        self._creases = CreaseCache()
        self._stats = open(path / "stats.jsonl", "w", encoding="utf-8")  # noqa: SIM115

    @classmethod
    def create(cls, path: str | Path, sim, command: str = "",
               frames: int | None = None) -> RunDirectory:
        path = Path(path)
        (path / "frames").mkdir(parents=True, exist_ok=True)
        for old in path.glob("frames/*_[0-9][0-9][0-9][0-9].*"):
            old.unlink()
        model = sim.model
        manifest = {
            "scene": sim.scene.to_dict(), "command": command, "versions": versions(),
            "git_commit": git_commit(), "seed": model.seed, "started": _now(),
            "nodes": sim.nodes.count, "surfels": sim.surfels.count,
            "time_step": model.time_step, "substeps_per_frame": model.substeps,
            "stable_time_step": model.stable_time_step, "fps": model.fps,
            "frames_planned": model.frames if frames is None else frames,
            "frames_written": 0, "status": "running",
            "sheets": [{"index": s.index, "kind": s.kind, "body": s.body, "crack": s.crack,
                        "creases": list(s.creases)} for s in sim.sheets],
        }
        run = cls(path, manifest, write_nodes=sim.scene.output.nodes)
        run._write_manifest()
        return run

    def _write_manifest(self) -> None:
        tmp = self.path / "manifest.json.tmp"
        tmp.write_text(json.dumps(self.manifest, indent=2), encoding="utf-8")
        tmp.replace(self.path / "manifest.json")

    def write_frame(self, frame: int, sim, record: dict) -> None:
        """Write the surfels (and nodes) of the current state and its stats line."""
        splats = splat_frame(sim, self._creases)
        write_surfels(self.path / "frames" / f"surfels_{frame:04d}.ply", splats.position,
                      splats.normal, splats.radius, splats.sheet, splats.kind,
                      splat={key: getattr(splats, key) for key in SPLAT_FIELDS})
        if self.write_nodes:
            nodes = sim.nodes
            np.savez_compressed(
                self.path / "frames" / f"nodes_{frame:04d}.npz", position=nodes.position,
                rest_position=nodes.rest_position, velocity=nodes.velocity,
                mass=nodes.mass, support_radius=nodes.support_radius,
                plastic_strain=nodes.plastic_strain, stress=sim.stress,
                fragment=nodes.fragment, body=nodes.body,
            )
        cracks = {"frame": frame, "time": sim.time, "fronts": sim.crack_polylines()}
        (self.path / "frames" / f"cracks_{frame:04d}.json").write_text(json.dumps(cracks))
        self._stats.write(json.dumps(record) + "\n")
        self._stats.flush()
        self.manifest["frames_written"] = frame + 1
        self._write_manifest()

    def write_checkpoint(self, sim) -> None:
        """``checkpoint.npz``: the whole state at the last frame (time, every node and surfel
        column, the transparency weights), for inspection and, later, resuming."""
        world = sim._world
        arrays = {f"nodes_{name}": world.nodes._view(name) for name in world.nodes._columns}
        arrays |= {f"surfels_{name}": world.surfels._view(name)
                   for name in world.surfels._columns}
        arrays["transparency_weight"] = world.neighborhood.transparency_weight
        np.savez_compressed(self.path / "checkpoint.npz", time=sim.time,
                            step_count=sim.step_count, **arrays)

    def close(self, status: str, message: str | None = None) -> None:
        """Finish the manifest (status, end time, message) and close the stats file."""
        self.manifest.update(status=status, finished=_now())
        if message:
            self.manifest["message"] = message
        self._write_manifest()
        self._stats.close()
