"""The ``[output]`` table: where a run writes its directory and what goes in it.
"""

from pathlib import Path

from pydantic import Field

from phyxel.scene.values import _Strict


class OutputSettings(_Strict):
    """Where a run writes its directory and what goes in it."""

    directory: str | None = Field(
        None,
        description='Run directory, relative to the scene file; default "runs/<scene name>".',
    )
    nodes: bool = Field(True, description="Write frames/nodes_NNNN.npz for every frame.")

    def resolved_directory(self, base_dir: str | Path, scene_name: str = "scene") -> Path:
        """The run directory as an absolute path, taken relative to ``base_dir``."""
        directory = self.directory if self.directory is not None else f"runs/{scene_name}"
        return (Path(base_dir) / Path(directory).expanduser()).resolve()
