"""Scene → model and initial state: sampling, materials, constraints, time step.

The only place configuration turns into arrays (STYLE.md §9).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from phyxel.contact.obstacles import ObstacleSet
from phyxel.fracture.control import FractureControl, node_thresholds
from phyxel.fracture.nearest import NearestNodes
from phyxel.fracture.painted import sample_painted
from phyxel.fracture.prescoring import score_nodes
from phyxel.fracture.propagation import STEP_CAP
from phyxel.fracture.stage import FractureEvents
from phyxel.fracture.surfel_cuts import PendingCuts
from phyxel.fracture.textures import TextureError, make_texture
from phyxel.geometry import GeometryError, make_shape
from phyxel.integrate import timestep
from phyxel.integrate.constraints import ConstraintSet, apply_constraints
from phyxel.mechanics import _kernels as mech
from phyxel.mechanics.forces import ForceBuffers, material_table, node_stabilization
from phyxel.mls.boundary_visibility import cut_through_boundary
from phyxel.mls.embedding import Embedding, build_embedding
from phyxel.mls.neighborhood import Neighborhood, build_neighborhood, node_weights
from phyxel.mls.transparency import PairCuts
from phyxel.model import BodyGeometry, Explosion, Model
from phyxel.sampling.octree import sample_volume
from phyxel.sampling.surface import sample_surface
from phyxel.state import Nodes, Sheet, Surfels

__all__ = ["World", "build_world"]

log = logging.getLogger(__name__)

SPEED_LIMIT_FACTOR = 20.0
"""A node faster than this × (wave speed + prescribed speeds) means the run blew up."""

CRACK_NODES_PER_SPACING = 3.0
"""Crack fronts are sampled, and fracture surfels sized, at the boundary surfels' radius
(§3.2) but no finer than this many crack nodes per node spacing: finer fronts cost time per
crack node and fracture surfels without resolving more of the stress field. (A sculpture
with 249k surfels on 4.3k nodes would otherwise get seven crack nodes per node spacing.)"""


@dataclass
class World:
    """Everything a simulation owns: the frozen model, the state and the derived caches."""

    model: Model
    nodes: Nodes
    surfels: Surfels
    sheets: list[Sheet]
    neighborhood: Neighborhood
    embedding: Embedding
    buffers: ForceBuffers
    contact_force: np.ndarray
    time: float = 0.0
    step_count: int = 0
    fired: set[int] = field(default_factory=set)
    scratch: ForceBuffers | None = None
    crack_surfaces: list = field(default_factory=list)
    fronts: list = field(default_factory=list)
    crack_sheets: list[int] = field(default_factory=list)
    rest_tree: object = None
    boundary_surfels: int = 0
    fracture_rng: np.random.Generator = field(default_factory=np.random.default_rng)
    fracture_events: FractureEvents = field(default_factory=FractureEvents)
    crack_set: object = None
    """``fracture.crack_index.CrackIndex`` of every crack (``fracture.stage.all_cracks``)."""
    pair_cuts: PairCuts | None = None
    surfel_cuts: PairCuts | None = None
    contact: object = None
    crack_settings: dict = field(default_factory=dict)
    resample_rng: np.random.Generator = field(default_factory=np.random.default_rng)
    rereferences: int = 0
    measured_mass: float | None = None
    pending_cuts: PendingCuts = field(default_factory=PendingCuts)
    contact_grid: object = None
    painted_exclusion: object = None
    crack_node_nearest: NearestNodes = field(default_factory=NearestNodes)
    """The node nearest each crack node, remembered between fracture updates."""
    probe_nearest: NearestNodes = field(default_factory=NearestNodes)
    """The node nearest each point where a crack node's stress is read."""
    reading_places: object = None
    """``fracture.front_stress.ReadingPlaces``: where the fronts' stress was last read."""
    parted_key: tuple | None = None
    """The state the surfels last left their parted nodes in
    (``fracture.surfel_parts.follow_parted_nodes``); None after their weights changed."""

    def __post_init__(self):
        if self.pair_cuts is None:
            self.pair_cuts = PairCuts.empty(self.neighborhood.pair_count)
        if self.surfel_cuts is None:
            self.surfel_cuts = PairCuts.empty(len(self.embedding.indices))


@dataclass
class _BodySamples:
    nodes: dict[str, np.ndarray]
    surfels: dict[str, np.ndarray]
    sheets: list[Sheet]
    geometry: BodyGeometry


def _sample_body(scene, index: int, body, material_index: int, sheet_offset: int,
                 density: float) -> _BodySamples:
    """Nodes and surfels of one body in world coordinates (rest space = world at t = 0)."""
    try:
        spec, resolution = _shape_spec(body, scene.base_dir)
        shape = make_shape(spec)
        rng = np.random.default_rng([scene.simulation.seed, index])
        volume = sample_volume(shape, resolution, rng)
        surface = sample_surface(shape, body.surfels, rng)
    except ValueError as error:  # GeometryError included: say which body
        raise GeometryError(
            f"bodies[{index}] ('{body.name}', resolution {body.resolution:g}): {error}"
        ) from None
    R = Rotation.from_euler("xyz", body.rotation, degrees=True).as_matrix()
    offset = np.asarray(body.position, dtype=float)
    X = volume.position @ R.T + offset
    mass = density * volume.volume
    com = (mass[:, None] * X).sum(0) / mass.sum()
    velocity = np.asarray(body.velocity, float) + np.cross(body.angular_velocity, X - com)
    depth = np.clip(-shape.signed_distance(volume.position), 0.0, None)
    n = len(X)
    nodes = {
        "rest_position": X, "origin": X, "velocity": velocity, "mass": mass,
        "volume": volume.volume,
        "support_radius": volume.support_radius, "spacing": volume.cell_size,
        "contact_radius": np.minimum(depth, volume.cell_size),
        "material": np.full(n, material_index), "body": np.full(n, index),
        "constraint": np.full(n, -1), "fragment": np.full(n, index),
    }
    k = len(surface.position)
    surfels = {
        "rest_position": surface.position @ R.T + offset, "rest_normal": surface.normal @ R.T,
        "radius": surface.radius, "sheet": surface.sheet + sheet_offset,
        "kind": np.zeros(k), "body": np.full(k, index),
    }
    sheets = [
        Sheet(index=s.index + sheet_offset, body=index,
              creases=tuple(c + sheet_offset for c in s.creases))
        for s in surface.sheets
    ]
    log.info("body %s: %d nodes, %d surfels, %d sheets", body.name, n, k, len(sheets))
    return _BodySamples(nodes, surfels, sheets, BodyGeometry(shape, R, offset))


def _shape_spec(body, base_dir) -> tuple[object, float]:
    """The body's shape and octree level, a mesh path made absolute (relative to the scene
    file), or the mesh's fallback when its file is missing."""
    shape = body.shape
    if shape.kind != "mesh":
        return shape, body.resolution
    path = shape.resolved_path(base_dir)
    if shape.fallback is not None and not path.is_file():
        fallback = shape.fallback
        log.warning("body %s: mesh file %s not found, using its fallback shape (%s)",
                    body.name, path, fallback.shape.kind)
        return fallback.shape, fallback.resolution or body.resolution
    return shape.model_copy(update={"path": str(path)}), body.resolution


def _crack_spacing(samples: _BodySamples) -> float:
    """Spacing of crack nodes and radius of fracture surfels in one body [m]."""
    surfel = float(np.mean(samples.surfels["radius"]))
    return max(surfel, float(np.median(samples.nodes["spacing"])) / CRACK_NODES_PER_SPACING)


def _assign_constraints(scene, nodes: Nodes) -> ConstraintSet:
    X = nodes.rest_position
    names = [b.name for b in scene.bodies]
    for c, spec in enumerate(scene.constraints):
        lo, hi = np.asarray(spec.region.min), np.asarray(spec.region.max)
        inside = np.all((X >= lo) & (X <= hi), axis=1) & (nodes.body == names.index(spec.body))
        if not inside.any():
            log.warning("constraint %d (%s) holds no node", c, spec.kind)
        nodes.constraint[inside] = c
    if not scene.constraints:
        return ConstraintSet.empty()
    return ConstraintSet(
        velocity=np.array([c.velocity for c in scene.constraints], float),
        angular_velocity=np.array([c.angular_velocity for c in scene.constraints], float),
        center=np.array([c.center for c in scene.constraints], float),
    )


def _concatenate(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def build_world(scene) -> World:
    """Sample every body, build neighbourhoods and shape functions, choose the time step."""
    material_names = tuple(scene.materials)
    materials = [scene.materials[name] for name in material_names]
    density = np.array([m.density for m in materials])
    params = material_table(materials)

    samples, sheet_offset = [], 0
    for index, body in enumerate(scene.bodies):
        mat = material_names.index(body.material)
        part = _sample_body(scene, index, body, mat, sheet_offset, density[mat])
        sheet_offset += len(part.sheets)
        samples.append(part)
    node_arrays = _concatenate([s.nodes for s in samples])
    surfel_arrays = _concatenate([s.surfels for s in samples])
    nodes = Nodes(len(node_arrays["mass"]), **node_arrays)
    surfels = Surfels(len(surfel_arrays["radius"]), **surfel_arrays)
    sheets = [sheet for s in samples for sheet in s.sheets]
    constraints = _assign_constraints(scene, nodes)
    apply_constraints(nodes, constraints, 0.0)

    nodes.weight_per_mass[:] = 1.0 / nodes.mass  # every initial node is one whole sample
    nbr = build_neighborhood(nodes.rest_position, nodes.support_radius, nodes.body,
                             node_weights(nodes))
    embedding = build_embedding(surfels.rest_position, surfels.body, nodes.rest_position,
                                nodes.support_radius, nodes.body)
    # the boundary is opaque: no pair couples through the air across a concavity
    cut_through_boundary([s.geometry for s in samples], nodes, nbr, surfels, embedding)
    buffers = ForceBuffers.allocate(nodes.count, nbr.pair_count)
    buffers.stab_coef[:] = node_stabilization(scene.simulation.stabilization, params, nodes, nbr)

    omega = timestep.max_frequency(nodes, nbr, params, buffers.stab_coef)
    dt_stable = timestep.stable_time_step(omega, float(params[:, mech.DAMPING].max()))
    frame_time = 1.0 / scene.simulation.fps
    dt = min(scene.simulation.cfl * dt_stable, frame_time)
    substeps = max(1, math.ceil(frame_time / dt - 1e-9))

    explosions = tuple(
        Explosion(np.asarray(f.center, float), f.strength, f.radius, f.time)
        for f in scene.forces if f.kind == "explosion"
    )
    wave = float(np.sqrt((params[:, mech.LAMBDA] + 2 * params[:, mech.MU]
                          + params[:, mech.VOLUME_STIFFNESS]) / density).max())
    prescribed = max([float(np.linalg.norm(nodes.velocity, axis=1).max(initial=0.0))]
                     + [abs(e.strength) for e in explosions]
                     + [float(np.linalg.norm(o.velocity)) for o in scene.obstacles])
    model = Model(
        name=scene.name, material_names=material_names, material_params=params,
        density=density, gravity=np.asarray(scene.simulation.gravity, float),
        obstacles=ObstacleSet.from_scene(scene.obstacles), constraints=constraints,
        explosions=explosions, frames=scene.simulation.frames, fps=scene.simulation.fps,
        cfl=scene.simulation.cfl, stabilization=scene.simulation.stabilization,
        seed=scene.simulation.seed, time_step=frame_time / substeps, substeps=substeps,
        stable_time_step=dt_stable, undamped_time_step=timestep.stable_time_step(omega, 0.0),
        speed_limit=SPEED_LIMIT_FACTOR * (wave + prescribed),
        fracture_threshold=np.array([m.fracture_threshold for m in materials]),
        crack_speed=np.array([m.crack_speed_factor for m in materials]),
        propagation_history=np.array([m.propagation_history for m in materials]),
        bodies=tuple(s.geometry for s in samples),
        crack_spacing=np.array([_crack_spacing(s) for s in samples]),
        crack_samples=scene.simulation.crack_samples,
        fracture_interval=fracture_interval(materials, nodes, frame_time / substeps),
        contact_friction=scene.simulation.contact_friction,
        self_contact=scene.simulation.self_contact,
        rigid_fragment_nodes=scene.simulation.rigid_fragment_nodes,
        resample_omega=scene.simulation.resample_omega,
        min_support_radius=_min_support_radius(scene, nodes),
        rereference_strain=np.array([m.rereference_strain for m in materials]),
        ductile_strain=np.array([m.ductile_strain for m in materials]),
    )
    model = _with_control(scene, model, nodes, surfels)
    nodes.initial_omega[:] = nbr.omega()
    nodes.threshold[:] = _initiation_thresholds(model, nodes, nbr)
    return World(model=model, nodes=nodes, surfels=surfels, sheets=sheets, neighborhood=nbr,
                 embedding=embedding, buffers=buffers, contact_force=np.zeros((nodes.count, 3)),
                 rest_tree=cKDTree(nodes.rest_position), boundary_surfels=surfels.count,
                 fracture_rng=np.random.default_rng([scene.simulation.seed, 1]),
                 resample_rng=np.random.default_rng([scene.simulation.seed, 2]),
                 measured_mass=float(nodes.mass.min(initial=np.inf)))


def _min_support_radius(scene, nodes: Nodes) -> np.ndarray:
    """(b,) the smallest support radius resampling may give a node of each body [m]: the
    fraction ``simulation.resample_min_radius`` of the body's smallest initial radius, but
    never below 1.25 cfl of it, so that the fixed time step stays stable (the stable step
    scales with h)."""
    fraction = max(scene.simulation.resample_min_radius, 1.25 * scene.simulation.cfl)
    out = np.zeros(len(scene.bodies))
    for b in range(len(scene.bodies)):
        out[b] = fraction * float(nodes.support_radius[nodes.body == b].min(initial=np.inf))
    return out


def fracture_interval(materials, nodes: Nodes, dt: float) -> int:
    """Time steps per fracture update: the most steps in which a crack running at the
    Rayleigh speed c_R, the limit of a real crack (Freund 1990), still advances no more than
    one propagation step cap (``STEP_CAP`` node spacings). Crack fronts are resolved at that
    cap anyway, and the stage's cost is per update, not per simulated second."""
    breakable = [i for i, m in enumerate(materials) if math.isfinite(m.fracture_threshold)]
    if not breakable or dt <= 0.0:
        return 1
    speed = max(materials[i].rayleigh_speed for i in breakable)
    members = np.isin(nodes.material, breakable)
    if speed <= 0.0 or not members.any():
        return 1
    spacing = float(nodes.spacing[members].min())
    return max(1, int(STEP_CAP * spacing / (speed * dt)))


def _initiation_thresholds(model: Model, nodes: Nodes, nbr: Neighborhood) -> np.ndarray:
    """(n,) the material's fracture threshold per node, but inf at nodes held by a
    constraint and at their neighbours: a prescribed boundary is an artificial stress
    raiser, and a crack started there would only cut the grip off."""
    threshold = node_thresholds(model, nodes)
    held = nodes.constraint >= 0
    if held.any():
        touching = np.zeros(nodes.count, bool)
        touching[nbr.sources()[held[nbr.indices]]] = True
        threshold[held | touching] = np.inf
    return threshold


def _with_control(scene, model: Model, nodes: Nodes, surfels: Surfels) -> Model:
    """The model with its fracture control (Pauly et al. 2005, §5): threshold textures,
    painted cracks sampled on the surface, pre-scoring gains at the nodes."""
    bodies = scene.bodies
    if not any(b.threshold_texture or b.painted_cracks or b.prescoring for b in bodies):
        return model
    textures = []
    for index, body in enumerate(bodies):
        try:
            textures.append(make_texture(body.threshold_texture, scene.base_dir))
        except TextureError as error:
            raise GeometryError(f"bodies[{index}] ('{body.name}').threshold_texture: {error}"
                                ) from None
    spacing = np.array([float(nodes.spacing[nodes.body == b].mean()) for b in range(len(bodies))])
    for index, body in enumerate(bodies):
        if not body.prescoring:
            continue
        rows = np.flatnonzero(nodes.body == index)
        geometry = model.bodies[index]
        local = (nodes.rest_position[rows] - geometry.offset) @ geometry.rotation
        gain, normal = score_nodes(body.prescoring, scene.base_dir, local, geometry.rotation,
                                   1e-3 * spacing[index])
        nodes.score_gain[rows] = gain
        nodes.score_normal[rows] = normal
    painted = None
    if any(b.painted_cracks for b in bodies):
        painted = sample_painted([b.painted_cracks for b in bodies], model.bodies, spacing,
                                 surfels, nodes, float(nodes.support_radius.max()),
                                 cKDTree(nodes.rest_position),
                                 lambda b, threshold: _painted_speed(scene, bodies[b], threshold))
    control = FractureControl(tuple(textures), painted, any(b.prescoring for b in bodies))
    return replace(model, control=control)


def _painted_speed(scene, body, threshold: float) -> float:
    """α of a crack painted on ``body``: the material's ``crack_speed`` if given, else
    ½ c_R / the painted threshold (a painted crack at its threshold runs at half the
    Rayleigh speed, as any crack at its material's)."""
    material = scene.materials[body.material]
    if material.crack_speed is not None:
        return material.crack_speed
    return 0.5 * material.rayleigh_speed / threshold
