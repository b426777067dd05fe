"""Mutable simulation state: struct-of-arrays containers indexed by node or surfel.

Everything indexed by node is state, because dynamic resampling (paper §4) changes the node
count. Arrays live in buffers with spare capacity that grow by doubling; the public attributes
are views of the first ``count`` rows, so writing into them writes the state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Nodes", "Surfels", "Sheet", "SHEET_BOUNDARY", "SHEET_FRACTURE"]

SHEET_BOUNDARY = 0
SHEET_FRACTURE = 1


class _Columns:
    """Named columns sharing one row count, stored with spare capacity (grow by doubling)."""

    _columns: dict[str, tuple[tuple[int, ...], type]] = {}

    def __init__(self, count: int, **arrays: np.ndarray):
        self._count = int(count)
        self._buffers: dict[str, np.ndarray] = {}
        for name, (tail, dtype) in self._columns.items():
            buffer = np.zeros((max(self._count, 1), *tail), dtype=dtype)
            if name in arrays:
                buffer[: self._count] = arrays[name]
            self._buffers[name] = buffer

    @property
    def count(self) -> int:
        """Number of live rows."""
        return self._count

    def _view(self, name: str) -> np.ndarray:
        return self._buffers[name][: self._count]

    def append(self, **arrays: np.ndarray) -> np.ndarray:
        """Append rows (columns not given are zero); returns the indices of the new rows."""
        added = len(next(iter(arrays.values())))
        needed = self._count + added
        capacity = len(next(iter(self._buffers.values())))
        if needed > capacity:
            capacity = max(needed, 2 * capacity)
            for name, buffer in self._buffers.items():
                grown = np.zeros((capacity, *buffer.shape[1:]), dtype=buffer.dtype)
                grown[: self._count] = buffer[: self._count]
                self._buffers[name] = grown
        for name, values in arrays.items():
            self._buffers[name][self._count : needed] = values
        start, self._count = self._count, needed
        return np.arange(start, needed)


def _column(name: str, doc: str) -> property:
    return property(lambda self: self._view(name), doc=doc)


class Nodes(_Columns):
    """Simulation nodes (phyxels): the MLS collocation points.

    ``position`` = ``rest_position + displacement`` (Pauly et al. 2005, §2: x + u).
    """

    _columns = {
        "rest_position": ((3,), np.float64),
        "displacement": ((3,), np.float64),
        "velocity": ((3,), np.float64),
        "mass": ((), np.float64),
        "volume": ((), np.float64),
        "support_radius": ((), np.float64),
        "spacing": ((), np.float64),
        "contact_radius": ((), np.float64),
        "plastic_strain": ((6,), np.float64),
        "material": ((), np.int32),
        "body": ((), np.int32),
        "constraint": ((), np.int32),
        "fragment": ((), np.int32),
        "threshold": ((), np.float64),
        "score_gain": ((), np.float64),
        "score_normal": ((3,), np.float64),
        "origin": ((3,), np.float64),
        "initial_omega": ((), np.float64),
        "drawn_strain": ((6,), np.float64),
        "weight_per_mass": ((), np.float64),
        "reference_plastic_strain": ((6,), np.float64),
    }

    rest_position = _column("rest_position", "(n, 3) float64, rest (material) positions X [m]")
    displacement = _column("displacement", "(n, 3) float64, displacements u [m] (writable)")
    velocity = _column("velocity", "(n, 3) float64, velocities [m/s] (writable)")
    mass = _column("mass", "(n,) float64, node masses [kg]")
    volume = _column("volume", "(n,) float64, rest volumes V_i [m³]")
    support_radius = _column("support_radius", "(n,) float64, MLS support radii h_i [m]")
    spacing = _column("spacing", "(n,) float64, local node spacing (octree cell edge) [m]")
    contact_radius = _column(
        "contact_radius", "(n,) float64, rest distance to the body surface, capped [m]"
    )
    plastic_strain = _column(
        "plastic_strain", "(n, 6) float64, plastic Green strain E_p, Voigt xx yy zz yz xz xy"
    )
    material = _column("material", "(n,) int32, index into Model.materials")
    body = _column("body", "(n,) int32, index of the scene body the node belongs to")
    constraint = _column("constraint", "(n,) int32, index into Model.constraints, -1 = free")
    fragment = _column("fragment", "(n,) int32, fragment label (connected component)")
    threshold = _column(
        "threshold", "(n,) float64, principal stress that starts a crack here [Pa]; inf where "
        "it never does (unbreakable, held by a constraint, or already near a crack)"
    )

    score_gain = _column(
        "score_gain", "(n,) float64, pre-scoring gain g = k ω(|φ|/w) near a level set, 0 "
        "elsewhere (phyxel.fracture.prescoring)"
    )
    score_normal = _column(
        "score_normal", "(n, 3) float64, rest-space unit normal of the pre-scoring level set "
        "(where score_gain > 0)"
    )
    origin = _column(
        "origin", "(n, 3) float64, rest position in the frame of t = 0 [m], where prescribed "
        "motions are defined (it differs from rest_position once a body re-references)"
    )
    initial_omega = _column(
        "initial_omega", "(n,) float64, Ω_i of the initial sampling (its neighbour count); "
        "resampling holds a node to min(Ω_min, this), so it never rewrites the initial sampling"
    )
    drawn_strain = _column(
        "drawn_strain", "(n, 6) float64, the true (Hencky) strain tensor of the deformation "
        "the node's body went through over its re-references, in the current rest frame "
        "(Voigt xx yy zz yz xz xy): how far a highly plastic material has been drawn"
    )
    reference_plastic_strain = _column(
        "reference_plastic_strain", "(n, 6) float64, the plastic strain E_p right after the "
        "node's last re-reference (zero before): what has flowed since is E_p minus it"
    )
    weight_per_mass = _column(
        "weight_per_mass", "(n,) float64, MLS weight per kg [1/kg]: 1/m at the initial "
        "sampling, inherited by the nodes split off (§4), so mass × weight_per_mass is a "
        "node's share of its initial sample (``mls.neighborhood.node_weights``)"
    )

    @property
    def position(self) -> np.ndarray:
        """(n, 3) float64, world positions x = X + u [m] (a new array)."""
        return self.rest_position + self.displacement


@dataclass(frozen=True)
class Sheet:
    """One surface sheet: a smooth piece of boundary (or, later, a fracture face).

    ``creases`` lists the sheets that meet this one along a sharp crease (Pauly et al. 2005,
    §3.1; clipped at render time after Wicke et al. 2004).
    """

    index: int
    kind: int = SHEET_BOUNDARY
    body: int = 0
    crack: int = -1
    creases: tuple[int, ...] = field(default_factory=tuple)


class Surfels(_Columns):
    """Surface samples (surfels) in rest space, embedded in the node field.

    World positions and normals are evaluated on demand by free-form deformation
    (Müller et al. 2004, §5; see ``phyxel.mls.embedding``).
    """

    _columns = {
        "rest_position": ((3,), np.float64),
        "rest_normal": ((3,), np.float64),
        "radius": ((), np.float64),
        "sheet": ((), np.int32),
        "kind": ((), np.int8),
        "body": ((), np.int32),
        "split": ((), np.int8),
    }

    rest_position = _column("rest_position", "(k, 3) float64, rest positions [m]")
    rest_normal = _column("rest_normal", "(k, 3) float64, rest unit normals")
    radius = _column("radius", "(k,) float64, splat radii [m]")
    sheet = _column("sheet", "(k,) int32, sheet index")
    kind = _column("kind", "(k,) int8, 0 boundary, 1 fracture")
    body = _column("body", "(k,) int32, body index")
    split = _column("split", "(k,) int8, 1 for an outer surfel cut by a crack and for its "
                    "copy across it (``fracture.surfel_split``); each is split once")
