"""The ``phyxel`` command: ``phyxel run SCENE``, ``phyxel info SCENE`` and
``phyxel render RUN_DIR``.

User mistakes (bad scene, missing or open mesh, no such run directory, a bad frame range) print
one clear message and exit with status 2;
a run that blows up exits with status 3 after keeping every frame written so far.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
from pathlib import Path

from rich.console import Console
from rich.logging import RichHandler
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from phyxel.integrate.timestep import wave_speed_time_step

__all__ = ["main"]

EXIT_USER_ERROR = 2
EXIT_BLOW_UP = 3

console = Console(stderr=True)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="phyxel", description="Meshless animation of elastic, plastic and fracturing solids."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log what happens")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scene and write a run directory")
    run.add_argument("scene", type=Path, help="scene file (TOML)")
    run.add_argument("-o", "--output", type=Path, help="run directory (default: [output])")
    run.add_argument("--frames", type=int, help="number of frames (default: the scene's)")
    run.add_argument("--render", action="store_true",
                     help="render each frame as it is written (render/NNNN.png) and "
                          "animation.mp4 at the end")
    info = sub.add_parser("info", help="sample a scene and print its size and time step")
    info.add_argument("scene", type=Path, help="scene file (TOML)")
    for command in (run, info):
        command.add_argument("--preview", action="store_true",
                             help="reduced resolution for a quick look: one octree level "
                                  "coarser (about 8x fewer nodes), 1/4 of the surfels; "
                                  "the run directory gets a -preview suffix")
    render = sub.add_parser("render", help="render a run directory to PNGs and animation.mp4")
    render.add_argument("run_dir", type=Path, help="run directory (written by `phyxel run`)")
    render.add_argument("--engine", choices=("splat", "povray"), default="splat",
                        help="built-in splat renderer (default) or POV-Ray (if installed)")
    render.add_argument("--frames", metavar="A:B",
                        help="frames A (included) to B (excluded); A:, :B or one frame N")
    return parser


def _memory_bytes(sim) -> int:
    """Bytes held by the state and the derived caches."""
    world = sim._world
    total = 0
    for holder in (world.nodes, world.surfels):
        total += sum(b.nbytes for b in holder._buffers.values())
    for holder in (world.neighborhood, world.buffers, world.embedding):
        total += sum(getattr(holder, name).nbytes for name in vars(holder)
                     if hasattr(getattr(holder, name), "nbytes"))
    return total


def _size_table(sim, frames: int | None = None) -> Table:
    model = sim.model
    table = Table(title=f"scene '{model.name}'", show_header=False)
    nbr = sim.neighborhood
    rule_of_thumb = wave_speed_time_step(sim.nodes.support_radius, model.material_params,
                                         model.density, sim.nodes.material)
    rows = [
        ("nodes", f"{sim.nodes.count:,}"),
        ("surfels", f"{sim.surfels.count:,}"),
        ("sheets", f"{len(sim.sheets)}"),
        ("neighbours per node", f"{nbr.pair_count / max(sim.nodes.count, 1):.1f} (mean)"),
        ("time step", f"{model.time_step:.3e} s (cfl {model.cfl} × stable "
                      f"{model.stable_time_step:.3e} s)"),
        ("steps per frame", f"{model.substeps} at {model.fps:g} fps"),
        ("rule-of-thumb step", f"{rule_of_thumb:.3e} s (min h / c, for comparison)"),
        ("frames", f"{frames or model.frames}"),
        ("memory", f"{_memory_bytes(sim) / 2**20:.1f} MiB"),
    ]
    if model.stable_time_step < 0.5 * model.undamped_time_step:
        rows.append(("note", f"damping limits the step: without it the stable step is "
                             f"{model.undamped_time_step:.3e} s; a smaller material damping "
                             "runs faster"))
    for key, value in rows:
        table.add_row(key, value)
    return table


def _load(scene_path: Path, preview: bool = False):
    from phyxel import Simulation, load_scene

    scene = load_scene(scene_path)
    if preview:
        scene = scene.preview()
    with console.status(f"sampling {scene_path}{' (preview)' if preview else ''} …"):
        return Simulation(scene)


def _cmd_info(args) -> int:
    sim = _load(args.scene, args.preview)
    Console().print(_size_table(sim))
    return 0


def _cmd_run(args) -> int:
    from phyxel.simulation import SimulationBlowUp

    if args.frames is not None and args.frames < 1:
        console.print(f"[red]error:[/] --frames must be at least 1, got {args.frames}")
        return EXIT_USER_ERROR
    sim = _load(args.scene, args.preview)
    frames = args.frames or sim.model.frames
    out = args.output or sim.scene.output_directory()
    console.print(_size_table(sim, frames))
    walls: list[float] = []
    columns = (TextColumn("frame {task.completed}/{task.total}"), BarColumn(),
               TextColumn("t = {task.fields[sim_time]:.3f} s"),
               TextColumn("{task.fields[per_frame]:.2f} s/frame"), TimeRemainingColumn())
    command = " ".join(["phyxel", *sys.argv[1:]])
    renderer = None
    if args.render:
        from phyxel.render.run import LiveRenderer

        renderer = LiveRenderer(out)
    try:
        with Progress(*columns, console=console, transient=False) as progress:
            task = progress.add_task("run", total=frames, sim_time=0.0, per_frame=0.0)

            def report(record):
                if record["frame"] > 0:
                    walls.append(record["wall_seconds"])
                if renderer is not None:
                    renderer.render(record["frame"])
                progress.update(task, completed=record["frame"], sim_time=record["time"],
                                per_frame=statistics.median(walls) if walls else 0.0)

            sim.run(out_dir=out, frames=frames, progress=report, command=command)
    except SimulationBlowUp as error:
        console.print(f"[red]the simulation blew up:[/] {error}")
        console.print(f"frames written so far are kept in {out}")
        if renderer is not None and renderer.finish():
            console.print(f"video of those frames: {Path(out) / 'animation.mp4'}")
        return EXIT_BLOW_UP
    video = renderer.finish() if renderer is not None else None
    summary = Table(title="run complete", show_header=False)
    energy = sim.energy()
    for key, value in [
        ("run directory", str(out)), ("frames", str(frames)),
        ("simulated time", f"{sim.time:.3f} s"), ("steps", f"{sim.step_count:,}"),
        ("seconds per frame", f"{statistics.median(walls):.3f} (median)" if walls else "-"),
        ("node-steps per second",
         f"{sim.nodes.count * sim.step_count / max(sum(walls), 1e-9):,.0f}"),
        ("fragments", str(int(sim.fragments().max() + 1))),
        *([("video", str(video))] if video else []),
        ("energy (kin / elastic / contact / grav)",
         f"{energy['kinetic']:.4g} / {energy['elastic']:.4g} / {energy['contact']:.4g} / "
         f"{energy['gravity']:.4g} J"),
    ]:
        summary.add_row(key, value)
    Console().print(summary)
    return 0


def _cmd_render(args) -> int:
    from phyxel.render.run import RenderError, RunFrames, parse_frames, render_run

    run = RunFrames(args.run_dir)
    selected = parse_frames(args.frames, run.count)
    if args.engine == "povray":
        from phyxel.render import povray

        if povray.executable() is None:
            raise RenderError(povray.MISSING)
    columns = (TextColumn("render {task.completed}/{task.total}"), BarColumn(),
               TextColumn("frame {task.fields[frame]}"), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        task = progress.add_task("render", total=len(selected), frame=selected.start)
        written = render_run(run.path, selected, engine=args.engine,
                             progress=lambda frame: progress.update(task, advance=1, frame=frame))
    summary = Table(title="render complete", show_header=False)
    for key, value in [("engine", args.engine), ("frames", f"{len(written)} "
                        f"({selected.start} to {selected.stop - 1})"),
                       ("images", str(run.path / "render" / "NNNN.png")),
                       ("video", str(run.path / "animation.mp4"))]:
        summary.add_row(key, value)
    Console().print(summary)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``phyxel`` command; returns the exit status."""
    from phyxel.geometry import GeometryError
    from phyxel.render.run import RenderError
    from phyxel.scene import SceneError

    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(message)s", handlers=[RichHandler(console=console)])
    try:
        return {"run": _cmd_run, "info": _cmd_info, "render": _cmd_render}[args.command](args)
    except (SceneError, GeometryError, RenderError) as error:
        console.print(f"[red]error:[/] {error}", highlight=False)
        return EXIT_USER_ERROR
    except OSError as error:  # an unwritable or clashing output path, a full disk
        console.print(f"[red]error:[/] {error.strerror or error}: {error.filename or ''}",
                      highlight=False)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        console.print("interrupted; frames written so far are kept")
        return 130


if __name__ == "__main__":
    sys.exit(main())
