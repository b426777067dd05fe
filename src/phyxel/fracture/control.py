"""Fracture control (Pauly et al. 2005, §5 "Control"): what the scene's painted cracks,
threshold textures and pre-scoring level sets become, and the few queries the fracture
stage asks of them.

- ``FractureControl`` (frozen, on the model): per body the threshold texture, all painted
  curves as samples (``phyxel.fracture.painted``), whether pre-scoring is on.
- ``threshold_at``: material threshold × texture at rest points (nodes at build time, the
  stochastic initiation samples and crack nodes at run time).
- ``fracture_stress``: the stress the fracture stage reads (pre-scored, ``prescoring``).
- ``CrackSettings``: a crack started on a painted curve keeps that curve's threshold and
  history γ for its whole life (state, ``World.crack_settings``, by crack index; fronts
  split from it share its crack index, a merge keeps the surviving crack's settings).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phyxel.fracture.painted import PaintedSamples
from phyxel.fracture.prescoring import scored_stress
from phyxel.mechanics.ductile import exhausted_threshold, tears_at_tip

__all__ = ["FractureControl", "CrackSettings", "threshold_at", "node_thresholds",
           "fracture_stress", "crack_history", "crack_speed", "front_speeds", "front_thresholds",
           "register_crack"]


@dataclass(frozen=True)
class CrackSettings:
    """threshold [Pa] (NaN: the material's, textured), history γ (NaN: the material's),
    crack speed factor α [m/(Pa·s)] (NaN: the material's) and the painted curve the crack
    started on (−1: none; its path steers the crack, ``painted_guide``)."""

    threshold: float = np.nan
    history: float = np.nan
    speed: float = np.nan
    curve: int = -1


@dataclass(frozen=True)
class FractureControl:
    textures: tuple  # per body: a texture field with .factor(local) or None
    painted: PaintedSamples | None = None
    prescored: bool = False

    @property
    def active(self) -> bool:
        return any(t is not None for t in self.textures) or self.painted is not None \
            or self.prescored


def threshold_at(model, points: np.ndarray, body: np.ndarray,
                 material: np.ndarray) -> np.ndarray:
    """(m,) fracture threshold [Pa] at rest points of the given bodies and materials: the
    material's ``fracture_threshold`` times the body's texture factor (if any)."""
    out = model.fracture_threshold[material].astype(float)
    control = model.control
    if control is None:
        return out
    for b in np.unique(body):
        texture = control.textures[b]
        if texture is None:
            continue
        rows = np.flatnonzero(body == b)
        geometry = model.bodies[b]
        local = (points[rows] - geometry.offset) @ geometry.rotation
        out[rows] *= texture.factor(local)
    return out


def node_thresholds(model, nodes) -> np.ndarray:
    """(n,) the textured threshold at every node (before constraints and cracks)."""
    return threshold_at(model, nodes.rest_position, nodes.body, nodes.material)


def fracture_stress(world) -> np.ndarray:
    """(n, 6) node stress the fracture stage reads: the elastic stress, pre-scored where a
    body has level sets (a new array then; otherwise the buffer itself)."""
    stress = world.buffers.stress
    control = world.model.control
    if control is None or not control.prescored:
        return stress
    nodes = world.nodes
    return scored_stress(stress, nodes.score_gain, nodes.score_normal)


def crack_history(world, crack: int, material: int) -> float:
    """γ of a crack: its painted curve's, else its material's."""
    settings = world.crack_settings.get(crack)
    if settings is not None and np.isfinite(settings.history):
        return float(settings.history)
    return float(world.model.propagation_history[material])


def crack_speed(world, crack: int, material: int) -> float:
    """α of a crack: its painted curve's, else its material's."""
    settings = world.crack_settings.get(crack)
    if settings is not None and np.isfinite(settings.speed):
        return float(settings.speed)
    return float(world.model.crack_speed[material])


def front_thresholds(world, fronts, nearest: np.ndarray,
                     textured: np.ndarray | None = None) -> np.ndarray:
    """(k,) threshold [Pa] at every crack node of ``fronts`` (concatenated): the crack's own
    (painted) threshold, else the textured material threshold at the node. nearest : (k,)
    a node near each crack node (its material and body); textured : (k,) the textured
    material threshold at the crack nodes (``threshold_at``), if the caller knows it."""
    nodes = world.nodes
    if textured is None:
        points = np.concatenate([f.nodes for f in fronts])
        out = threshold_at(world.model, points, nodes.body[nearest], nodes.material[nearest])
    else:
        out = np.array(textured, float)
    # hook for ductile tearing (mechanics/ductile.py): a front tears through ductile
    # material at its yield stress (the strain at its tip is past any limit once it flows)
    drawn = tears_at_tip(world, nearest)
    out[drawn] = np.minimum(out[drawn], exhausted_threshold(world.model.material_params,
                                                            nodes.material[nearest[drawn]]))
    if world.crack_settings:
        start = 0
        for f in fronts:
            settings = world.crack_settings.get(f.crack)
            if settings is not None and np.isfinite(settings.threshold):
                out[start:start + f.count] = settings.threshold
            start += f.count
    return out


def front_speeds(world, fronts, material: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """α and γ per front (``crack_speed``, ``crack_history``), material : (f,) the material
    at each front (its first crack node's)."""
    model = world.model
    speed = np.asarray(model.crack_speed, float)[material]
    history = np.asarray(model.propagation_history, float)[material]
    for index, f in enumerate(fronts):
        if f.crack in world.crack_settings:  # a painted crack's own
            speed[index] = crack_speed(world, f.crack, int(material[index]))
            history[index] = crack_history(world, f.crack, int(material[index]))
    return speed, history


def register_crack(world, crack: int, painted: int) -> None:
    """Crack ``crack`` starts on painted curve ``painted`` (−1: none): it keeps the curve's
    threshold, history and speed, and the curve steers it (``painted_guide``)."""
    if painted < 0:
        return
    samples = world.model.control.painted
    world.crack_settings[crack] = CrackSettings(float(samples.threshold[painted]),
                                                float(samples.history[painted]),
                                                float(samples.speed[painted]), int(painted))
