"""The simulation: a fixed pipeline of named stages (Pauly et al. 2005, Fig. 8).

One time step is kick–drift–kick leap-frog around the force stages:

1. contact — penalty forces against obstacles and between parts that touch (§5)
2. strain and stress — MLS displacement gradient, Green strain, plastic flow, stress, forces (§2)
3. fracture — initiate, propagate and split/merge/terminate crack fronts, sample fracture
   surfaces, adapt the shape functions by the transparency method (§3)
4. resample — re-reference highly plastic bodies that flowed far (§5), insert nodes where
   the normalised weight sum Ω fell below Ω_min (§4)
5. integrate — leap-frog (§5); small fragments move as rigid bodies (§6)
"""

from __future__ import annotations

import logging
import time as wallclock
from collections.abc import Callable
from pathlib import Path

import numpy as np

from phyxel.builder import World, build_world
from phyxel.contact.rigid import node_motion, rigid_kick, rigid_kick_drift
from phyxel.contact.stage import contact_energy, contact_stage
from phyxel.contact.topology import force_topology, fragment_labels
from phyxel.fracture.stage import add_notch, can_fracture, fracture_stage
from phyxel.fracture.surface import CrackSet, CrackSurface
from phyxel.fracture.surfel_cuts import settle_surfel_cuts
from phyxel.fracture.surfels import visibility_points
from phyxel.integrate.constraints import apply_constraints
from phyxel.integrate.leapfrog import kick, kick_drift
from phyxel.mechanics.cut_continuity import keep_energy_across_cuts
from phyxel.mechanics.forces import (
    ForceBuffers,
    compute_internal_forces,
    displacement_gradients,
)
from phyxel.mechanics.rereference import rereference_stage
from phyxel.mls.embedding import build_embedding, deform, point_gradient
from phyxel.mls.transparency import cut_embedding, cut_neighborhood
from phyxel.sampling.resample import keep_stable, resample_stage

__all__ = ["Simulation", "SimulationBlowUp", "FrameReport"]

log = logging.getLogger(__name__)


class SimulationBlowUp(RuntimeError):
    """The state became non-finite or ran away; the message says where and the likely cause."""


class SurfelView:
    """World-space view of the surfels (evaluated on demand by free-form deformation)."""

    def __init__(self, world: World):
        self._world = world

    @property
    def count(self) -> int:
        return self._world.surfels.count

    @property
    def radius(self) -> np.ndarray:
        """(k,) float64 splat radii [m]."""
        return self._world.surfels.radius

    @property
    def sheet(self) -> np.ndarray:
        """(k,) int32 sheet index."""
        return self._world.surfels.sheet

    @property
    def kind(self) -> np.ndarray:
        """(k,) int8, 0 boundary, 1 fracture."""
        return self._world.surfels.kind

    @property
    def rest_position(self) -> np.ndarray:
        return self._world.surfels.rest_position

    def deformed(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (k, 3) [m] and unit normals (k, 3) of the current displacement
        (gradients are recomputed, so edits of ``nodes.displacement`` show at once)."""
        w = self._world
        settle_surfel_cuts(w)
        gradient = displacement_gradients(w.nodes, w.neighborhood)
        return deform(w.embedding, w.surfels.rest_position, w.surfels.rest_normal,
                      w.nodes.rest_position, w.nodes.displacement, gradient)

    def deformation_gradient(self) -> np.ndarray:
        """(k, 3, 3) float64 deformation gradient F at the surfels (the field that moves them):
        a rest tangent t maps to F t in world space (the splats' elliptical axes)."""
        w = self._world
        settle_surfel_cuts(w)
        return point_gradient(w.embedding, displacement_gradients(w.nodes, w.neighborhood))

    @property
    def rest_normal(self) -> np.ndarray:
        """(k, 3) float64 rest unit normals."""
        return self._world.surfels.rest_normal

    def position(self) -> np.ndarray:
        """(k, 3) float64 world positions [m]."""
        return self.deformed()[0]

    def normal(self) -> np.ndarray:
        """(k, 3) float64 world unit normals."""
        return self.deformed()[1]


FrameReport = dict
"""One line of stats.jsonl: frame, time, steps, nodes, surfels, ... (see ``Simulation.stats``)."""


class Simulation:
    """Meshless elastoplastic simulation of a scene.

    >>> sim = Simulation(load_scene("scenes/demo.toml"))   # doctest: +SKIP
    >>> sim.advance(0.1)                                    # doctest: +SKIP
    """

    def __init__(self, scene):
        self.scene = scene
        self._world = build_world(scene)
        if self.model.resample_omega > 0:  # resampling checks the nodes the cracks touch
            self._world.neighborhood.touched = np.zeros(self._world.nodes.count, bool)
        names = [b.name for b in scene.bodies]
        for notch in scene.notches:
            add_notch(self._world, names.index(notch.body), notch.center, notch.normal,
                      notch.radius)
        self._fracturing = can_fracture(self._world)
        self._update_forces()

    # --- state access -------------------------------------------------------------------
    @property
    def model(self):
        """The run's parameters (``phyxel.model.Model``; a re-reference replaces the bodies'
        rest geometry)."""
        return self._world.model

    @model.setter
    def model(self, model) -> None:
        self._world.model = model

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._world.time

    @property
    def time_step(self) -> float:
        """Δt [s], fixed for the run (cfl × the measured stable step, a divisor of a frame)."""
        return self.model.time_step

    @property
    def step_count(self) -> int:
        return self._world.step_count

    @property
    def nodes(self):
        """The simulation nodes (``phyxel.state.Nodes``); displacement/velocity are writable."""
        return self._world.nodes

    @property
    def surfels(self) -> SurfelView:
        return SurfelView(self._world)

    @property
    def sheets(self):
        return self._world.sheets

    @property
    def neighborhood(self):
        return self._world.neighborhood

    @property
    def crack_fronts(self) -> list:
        """The crack fronts (``phyxel.fracture.front.CrackFront``: rest-space polylines)."""
        return self._world.fronts

    @property
    def stress(self) -> np.ndarray:
        """(n, 6) float64 elastic 2nd Piola–Kirchhoff stress at the nodes [Pa], Voigt order."""
        return self._world.buffers.stress

    @property
    def displacement_gradient(self) -> np.ndarray:
        """(n, 3, 3) float64 ∂u/∂X at the nodes."""
        return self._world.buffers.G

    def crack_polylines(self) -> list[dict]:
        """Every crack front as a JSON-ready polyline: its crack, whether it is a loop, and
        its crack nodes in rest space and in world space (carried by the deformation)."""
        w = self._world
        fronts = w.fronts
        if not fronts:
            return []
        points = np.concatenate([f.nodes for f in fronts])
        body = np.concatenate([np.full(f.count, w.sheets[w.crack_sheets[f.crack]].body)
                               for f in fronts])
        nodes = w.nodes
        embedding = build_embedding(points, body, nodes.rest_position, nodes.support_radius,
                                    nodes.body)
        gradient = displacement_gradients(nodes, w.neighborhood)
        world, _ = deform(embedding, points, np.zeros_like(points), nodes.rest_position,
                          nodes.displacement, gradient)
        out, start = [], 0
        for f in fronts:
            rows = slice(start, start + f.count)
            start += f.count
            out.append({"crack": int(f.crack), "closed": bool(f.closed),
                        "rest": np.round(f.nodes, 7).tolist(),
                        "world": np.round(world[rows], 7).tolist()})
        return out

    def add_crack_surface(self, surface: CrackSurface) -> np.ndarray:
        """Cut the material along a rest-space crack surface (a prescribed crack).

        Node pairs and surfel embeddings that cross it are cut by the transparency method;
        shape functions of the affected nodes are rebuilt. Returns the (n,) bool mask of the
        nodes whose neighbourhood changed.
        """
        w = self._world
        nodes = w.nodes
        settle_surfel_cuts(w)
        w.crack_surfaces.append(surface)
        cracks = CrackSet(w.crack_surfaces)
        changed = cut_neighborhood(w.neighborhood, nodes.rest_position, nodes.support_radius,
                                   cracks, cuts=w.pair_cuts)
        cut_embedding(w.embedding, lambda rows: visibility_points(w.surfels, rows),
                      nodes.rest_position, nodes.support_radius, cracks, cuts=w.surfel_cuts)
        w.parted_key = None
        self._update_forces()
        return changed

    # --- the pipeline -------------------------------------------------------------------
    def _update_forces(self, update_plastic: bool = False) -> None:
        w = self._world
        contact_stage(w)
        compute_internal_forces(w.nodes, w.neighborhood, self.model.material_params, w.buffers,
                                self.model.time_step, update_plastic)

    def step(self) -> None:
        """Advance one time step Δt."""
        w, model = self._world, self.model
        half = 0.5 * model.time_step
        self._fire_explosions()
        rigid_kick_drift(w, model.time_step)
        kick_drift(w.nodes, w.buffers.force, w.contact_force, model.gravity, model.time_step,
                   node_motion(w))
        w.time += model.time_step
        w.step_count += 1
        apply_constraints(w.nodes, model.constraints, w.time)
        self._update_forces(update_plastic=True)
        if self._fracturing and w.step_count % model.fracture_interval == 0:
            keep_energy_across_cuts(
                w, lambda: fracture_stage(w, model.fracture_interval * model.time_step),
                w.buffers.G)
        if self._resample_stage():
            self._update_forces()
        kick(w.nodes, w.buffers.force, w.contact_force, model.gravity, half, node_motion(w))
        rigid_kick(w, half)

    def _resample_stage(self) -> bool:
        """Re-reference and resample (§4–5); True if the nodes changed."""
        changed = rereference_stage(self._world)
        resampled = resample_stage(self._world)
        if changed:
            keep_stable(self._world, measure=True)
        return resampled or changed

    def _fire_explosions(self) -> None:
        w = self._world
        for index, blast in enumerate(self.model.explosions):
            if index in w.fired or w.time + 0.5 * self.model.time_step < blast.time:
                continue
            w.fired.add(index)
            offset = w.nodes.position - blast.center
            dist = np.linalg.norm(offset, axis=1)
            scale = np.full(len(dist), blast.strength)
            if blast.radius is not None:
                scale *= np.clip(1.0 - dist / blast.radius, 0.0, None)
            direction = np.divide(offset, dist[:, None], out=np.zeros_like(offset),
                                  where=dist[:, None] > 0)
            free = w.nodes.constraint < 0
            w.nodes.velocity[free] += (scale[:, None] * direction)[free]
            log.info("explosion %d fired at t=%.4g s", index, w.time)

    def advance(self, duration: float) -> int:
        """Simulate ``duration`` seconds (rounded to whole steps); returns the step count."""
        steps = self._steps(max(0, int(round(duration / self.model.time_step))),
                            self.time + duration)
        settle_surfel_cuts(self._world)  # a frame's surfels follow this frame's cracks
        self.check_health()
        return steps

    def _steps(self, count: int, until: float) -> int:
        """``count`` steps; if resampling shrinks the step on the way, steps on until the
        clock is within half a step of ``until`` [s] instead. Returns the steps taken."""
        dt, steps = self.model.time_step, 0
        while steps < count and self.model.time_step == dt:
            self._checked_step()
            steps += 1
        if self.model.time_step != dt:
            while self.time < until - 0.5 * self.model.time_step:
                self._checked_step()
                steps += 1
        return steps

    def _checked_step(self) -> None:
        """One step; a stage that fails on a state gone non-finite or running away (a
        blow-up is checked once a frame, and NaN positions can break the crack geometry
        first) raises SimulationBlowUp instead, saying so."""
        try:
            self.step()
        except SimulationBlowUp:
            raise
        except Exception as error:
            try:
                self.check_health()
            except SimulationBlowUp as blow_up:
                raise SimulationBlowUp(
                    f"{blow_up} (found when a stage failed: {type(error).__name__}: {error})"
                ) from error
            raise

    # --- diagnostics ----------------------------------------------------------------------
    def energy(self) -> dict[str, float]:
        """Kinetic, elastic (incl. volume and stabilisation), contact (the penalty springs
        between parts at the last contact stage; not the obstacles') and gravitational energy
        [J] of the current state. Rigid fragments (§6) store no elastic energy: they keep their
        shape and feel no elastic forces (the few nodes of a chip do not define a strain;
        what such a piece held when it turned rigid is dropped)."""
        w = self._world
        nodes = w.nodes
        if w.scratch is None:
            w.scratch = ForceBuffers.allocate(nodes.count, w.neighborhood.pair_count)
            w.scratch.stab_coef[:] = w.buffers.stab_coef
        compute_internal_forces(nodes, w.neighborhood, self.model.material_params, w.scratch)
        kinetic = 0.5 * float(np.sum(nodes.mass * np.einsum("ij,ij->i", nodes.velocity,
                                                              nodes.velocity)))
        gravity = -float(np.sum(nodes.mass * (nodes.position @ self.model.gravity)))
        deforming = np.ones(nodes.count, bool)
        deforming[force_topology(w).rigid_members] = False
        elastic = float(w.scratch.energy[deforming].sum())
        contact = contact_energy(w)
        return {"kinetic": kinetic, "elastic": elastic, "contact": contact, "gravity": gravity,
                "total": kinetic + elastic + contact + gravity}

    def fragments(self) -> np.ndarray:
        """(n,) int label per node: connected components of the node graph over ω' > 0."""
        labels = fragment_labels(self._world)
        self._world.nodes.fragment[:] = labels
        return labels

    def rigid_fragments(self) -> list[np.ndarray]:
        """The node indices of each fragment that moves rigidly (paper §6)."""
        top = force_topology(self._world)
        return [top.rigid_members[a:b].copy()
                for a, b in zip(top.rigid_offsets[:-1], top.rigid_offsets[1:], strict=True)]

    def check_health(self, frame: int | None = None) -> None:
        """Raise SimulationBlowUp if the state is non-finite or runs away."""
        nodes = self.nodes
        where = f"t = {self.time:.4g} s" if frame is None else \
            f"frame {frame} (t = {self.time:.4g} s)"
        if not (np.isfinite(nodes.displacement).all() and np.isfinite(nodes.velocity).all()):
            raise SimulationBlowUp(
                f"{where}: positions or velocities became NaN/inf. "
                "Likely cause: an unstable time step (lower simulation.cfl), an extreme material "
                "(very high volume_stiffness or young) or an explosive initial condition."
            )
        speed = float(np.linalg.norm(nodes.velocity, axis=1).max(initial=0.0))
        limit = self.model.speed_limit + float(np.linalg.norm(self.model.gravity)) * self.time
        if speed > limit:
            node = int(np.argmax(np.linalg.norm(nodes.velocity, axis=1)))
            raise SimulationBlowUp(
                f"{where}: node {node} moves at {speed:.3g} m/s, "
                f"beyond the plausible limit {limit:.3g} m/s. Likely cause: "
                "instability (lower simulation.cfl, add damping) or a deep obstacle "
                "penetration at start."
            )

    def stats(self, frame: int, wall_seconds: float, steps: int) -> FrameReport:
        """One stats record for the current state."""
        energy = self.energy()
        return {
            "frame": frame, "time": self.time, "steps": steps, "nodes": self.nodes.count,
            "surfels": self.surfels.count, "fronts": len(self.crack_fronts),
            "crack_nodes": sum(f.count for f in self.crack_fronts),
            "fracture_surfels": int((self.surfels.kind == 1).sum()),
            "fragments": int(self.fragments().max(initial=-1) + 1),
            "rigid_fragments": force_topology(self._world).rigid_count,
            "contact_pairs": self._world.contact.pair_count if self._world.contact else 0,
            **{f"cracks_{k}": v for k, v in self._world.fracture_events.as_dict().items()},
            **energy,
            "max_speed": float(np.linalg.norm(self.nodes.velocity, axis=1).max(initial=0.0)),
            "rereferences": self._world.rereferences,
            "wall_seconds": wall_seconds,
        }

    # --- whole runs ---------------------------------------------------------------------------
    def run(self, out_dir: str | Path | None = None, frames: int | None = None,
            progress: Callable[[FrameReport], None] | None = None, command: str = "") -> Path:
        """Simulate all frames and write a run directory (DESIGN.md "Outputs").

        Frame 0 is the initial state. A blow-up raises SimulationBlowUp after the frames so
        far are written. Returns the run directory.
        """
        from phyxel.io.run_directory import RunDirectory

        frame_count = self.model.frames if frames is None else frames
        directory = Path(out_dir) if out_dir is not None else self.scene.output_directory()
        run = RunDirectory.create(directory, self, command=command, frames=frame_count)
        try:
            record = self.stats(0, 0.0, 0)
            run.write_frame(0, self, record)
            if progress:
                progress(record)
            start_time = self.time
            for frame in range(1, frame_count + 1):
                start = wallclock.perf_counter()
                steps = self._steps(self.model.substeps,
                                    start_time + frame * self.model.frame_time)
                # the frame's surfels follow its cracks: simulation work, timed with it
                settle_surfel_cuts(self._world)
                wall = wallclock.perf_counter() - start
                self.check_health(frame)
                record = self.stats(frame, wall, steps)
                run.write_frame(frame, self, record)
                if progress:
                    progress(record)
        except SimulationBlowUp as error:
            run.close(status="blew up", message=str(error))
            raise
        except KeyboardInterrupt:
            run.write_checkpoint(self)
            run.close(status="interrupted")
            raise
        except Exception as error:
            run.close(status="failed", message=f"{type(error).__name__}: {error}")
            raise
        run.write_checkpoint(self)
        run.close(status="complete")
        return directory
