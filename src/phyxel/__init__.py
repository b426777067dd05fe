"""phyxel: meshless animation of elastic, plastic and fracturing solids.

Pauly, Keiser, Adams, Dutré, Gross, Guibas, "Meshless Animation of Fracturing Solids",
SIGGRAPH 2005; built on Müller et al., "Point Based Animation of Elastic, Plastic and
Melting Objects", SCA 2004.

>>> import phyxel                                     # doctest: +SKIP
>>> sim = phyxel.Simulation(phyxel.load_scene("scenes/cantilever.toml"))  # doctest: +SKIP
>>> sim.run(out_dir="runs/cantilever")                # doctest: +SKIP
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Scene": "phyxel.scene", "SceneError": "phyxel.scene", "load_scene": "phyxel.scene",
    "Simulation": "phyxel.simulation", "SimulationBlowUp": "phyxel.simulation",
}


def __getattr__(name: str):
    """Import the public names on first use, so ``import phyxel`` (and the CLI) start fast."""
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'phyxel' has no attribute {name!r}")

__all__ = ["Scene", "SceneError", "Simulation", "SimulationBlowUp", "load_scene", "__version__"]
