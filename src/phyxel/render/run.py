"""Rendering a run directory: ``frames/surfels_NNNN.ply`` to ``render/NNNN.png`` and
``animation.mp4``, with the built-in splat renderer or POV-Ray.

The camera, lights and ground are fixed for the whole animation from the scene's ``[render]``
table (:class:`RenderSetup`); what is automatic is derived from frame 0, so rendering as the
simulation goes (``phyxel run --render``) and afterwards (``phyxel render``) give the same
pictures. Colours come from the manifest: sheet → body → material ``color``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from phyxel.io.ply import read_surfels
from phyxel.render.camera import View, auto_camera
from phyxel.render.splat import Ground, Light, Look, ground_fade, render_splats, to_srgb8
from phyxel.render.splat_frame import SplatFrame, tangent_axes

__all__ = ["ENGINES", "LiveRenderer", "RenderError", "RenderSetup", "RunFrames", "parse_frames",
           "render_run"]

log = logging.getLogger(__name__)

ENGINES = ("splat", "povray")


class RenderError(Exception):
    """A mistake in what to render (no such run directory, a bad frame range, no POV-Ray);
    the message names it."""


def parse_frames(text: str | None, count: int) -> range:
    """Frames ``A:B`` (A included, B excluded, either may be left out), ``N`` (one frame) or
    None (all) of a run with ``count`` frames, as a range; RenderError when bad or empty."""
    if text is None:
        return range(count)
    spec = text.strip()
    try:
        if ":" in spec:
            head, _, tail = spec.partition(":")
            start = int(head) if head.strip() else 0
            stop = int(tail) if tail.strip() else count
        else:
            start = int(spec)
            stop = start + 1
    except ValueError:
        raise RenderError(f"--frames {text!r}: expected A:B (A included, B excluded), A:, :B "
                          "or N, with whole numbers") from None
    if start < 0 or stop <= start:
        raise RenderError(f"--frames {text!r}: need 0 <= A < B, got A = {start}, B = {stop}")
    if start >= count:
        raise RenderError(f"--frames {text!r}: the run has frames 0 to {count - 1} only")
    return range(start, min(stop, count))


class RunFrames:
    """The frames of a run directory and what they are made of (manifest, scene, colours)."""

    def __init__(self, path: str | Path):
        from phyxel.scene import Scene, SceneError

        self.path = Path(path)
        manifest_path = self.path / "manifest.json"
        if not self.path.is_dir():
            raise RenderError(f"{self.path}: no such run directory")
        if not manifest_path.is_file():
            raise RenderError(f"{self.path}: not a run directory (no manifest.json); "
                              "make one with `phyxel run SCENE`")
        try:
            self.manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:
            raise RenderError(f"{manifest_path}: unreadable manifest ({error})") from None
        try:
            self.scene = Scene.from_dict(self.manifest["scene"], source=str(manifest_path))
        except SceneError as error:
            raise RenderError(f"{manifest_path}: the recorded scene no longer loads: "
                              f"{error}") from None
        self.fps = float(self.manifest.get("fps", self.scene.simulation.fps))
        self.count = len(list((self.path / "frames").glob("surfels_[0-9][0-9][0-9][0-9].ply")))
        if self.count == 0:
            raise RenderError(f"{self.path}: has no frames yet (frames/surfels_NNNN.ply)")
        sheets = self.manifest.get("sheets", [])
        colors = [self.scene.materials[body.material].color for body in self.scene.bodies]
        size = max([s["index"] for s in sheets], default=-1) + 1
        self.sheet_color = np.tile(np.array([0.75, 0.72, 0.68]), (max(size, 1), 1))
        for s in sheets:
            self.sheet_color[s["index"]] = colors[s["body"]]

    def ply(self, frame: int) -> Path:
        return self.path / "frames" / f"surfels_{frame:04d}.ply"

    def frame(self, frame: int) -> SplatFrame:
        """Frame ``frame`` as splats; frames written without splat axes get round discs."""
        data = read_surfels(self.ply(frame))
        if "axis_u" not in data:
            e1, e2 = tangent_axes(data["normal"])
            r = data["radius"][:, None]
            data |= {"axis_u": e1 * r, "axis_v": e2 * r, "rest_position": data["position"],
                     "rest_axis_u": e1 * r, "rest_axis_v": e2 * r,
                     "clip": np.tile([0.0, 0.0, 1.0], (len(r), 2, 1))}
        return SplatFrame(
            position=data["position"], normal=data["normal"], axis_u=data["axis_u"],
            axis_v=data["axis_v"], rest_position=data["rest_position"],
            rest_axis_u=data["rest_axis_u"], rest_axis_v=data["rest_axis_v"],
            clip=np.ascontiguousarray(data["clip"]), radius=data["radius"],
            sheet=data["sheet"], kind=data["kind"])

    def albedo(self, frame: SplatFrame) -> np.ndarray:
        """(k, 3) linear RGB: the material colour of each surfel's body."""
        sheet = np.clip(frame.sheet, 0, len(self.sheet_color) - 1)
        return np.ascontiguousarray(self.sheet_color[sheet])


@dataclass(frozen=True)
class RenderSetup:
    """Camera, lights, ground and look of a whole animation."""

    view: View
    lights: list[Light]
    ground: Ground | None
    look: Look

    @classmethod
    def from_scene(cls, scene, first: SplatFrame) -> RenderSetup:
        """From the scene's ``[render]`` table; the automatic camera and ground from the
        first frame."""
        from phyxel.scene import RenderSettings

        settings = scene.render or RenderSettings()
        ground = None
        if settings.ground:
            plane = next((o for o in scene.obstacles if o.kind == "plane"), None)
            if plane is not None:
                ground = Ground(np.array(plane.point, float), np.array(plane.normal, float),
                                np.array(settings.ground_color, float))
            elif first.count:
                low = float(first.position[:, 1].min() - first.radius.max())
                ground = Ground(np.array([0.0, low, 0.0]), np.array([0.0, 1.0, 0.0]),
                                np.array(settings.ground_color, float))
        if settings.camera is not None:
            cam = settings.camera
            view = View.look_at(cam.position, cam.look_at, cam.fov, settings.width,
                                settings.height)
        else:
            if first.count:
                lo, hi = first.position.min(axis=0), first.position.max(axis=0)
            else:
                lo, hi = -np.ones(3), np.ones(3)
            floor = None
            if ground is not None and abs(ground.normal[1]) > 0.9:
                floor = float(ground.point[1])
            view = auto_camera(lo, hi, settings.width, settings.height, ground_height=floor)
        if settings.lights is None:
            lights = default_lights(view)
        else:
            lights = [Light(np.asarray(light.direction, float)
                            / np.linalg.norm(light.direction),
                            light.intensity * np.asarray(light.color, float), light.shadows)
                      for light in settings.lights]
        look = Look(background=settings.background, supersampling=settings.supersampling,
                    bump_amplitude=settings.bump_amplitude, bump_scale=settings.bump_scale)
        if ground is not None:  # fixed like the camera: a per-frame fade swims
            ground = dataclasses.replace(ground, fade=ground_fade(first, ground))
        return cls(view, lights, ground, look)


def default_lights(view: View) -> list[Light]:
    """A warm key light with shadows from above left of the camera and a cool fill light
    from its right."""
    right, forward = view.basis[0], view.basis[2]
    up = np.array([0.0, 1.0, 0.0])
    key = -0.45 * right + 1.0 * up - 0.55 * forward
    fill = 0.9 * right + 0.35 * up - 0.5 * forward
    return [Light(key / np.linalg.norm(key), np.array([0.85, 0.82, 0.78]), True),
            Light(fill / np.linalg.norm(fill), np.array([0.22, 0.24, 0.28]), False)]


def render_frame_png(run: RunFrames, setup: RenderSetup, frame: int, out: Path) -> Path:
    """Render one frame with the splat renderer to ``out`` (PNG)."""
    from phyxel.render.obstacles import with_obstacles
    from phyxel.render.video import write_png

    splats = run.frame(frame)
    splats, albedo = with_obstacles(splats, run.albedo(splats), run.scene, frame / run.fps)
    image = render_splats(splats, albedo, setup.view, setup.lights, setup.ground, setup.look)
    write_png(out, to_srgb8(image))
    return out


def render_run(path: str | Path, frames: str | range | None = None, engine: str = "splat",
               progress: Callable[[int], None] | None = None, video: bool = True) -> list[Path]:
    """Render frames of a run directory to ``render/NNNN.png`` (and ``.pov`` for POV-Ray),
    then ``animation.mp4``; returns the PNG paths. ``frames``: see :func:`parse_frames`;
    ``progress`` is called with each frame number when done."""
    from phyxel.render import povray
    from phyxel.render.obstacles import obstacle_shapes
    from phyxel.render.video import write_video

    if engine not in ENGINES:
        raise RenderError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    if engine == "povray" and povray.executable() is None:
        raise RenderError(povray.MISSING)
    run = RunFrames(path)
    selected = frames if isinstance(frames, range) else parse_frames(frames, run.count)
    setup = RenderSetup.from_scene(run.scene, run.frame(0))
    out_dir = run.path / "render"
    out_dir.mkdir(exist_ok=True)
    written = []
    for frame in selected:
        png = out_dir / f"{frame:04d}.png"
        if engine == "splat":
            render_frame_png(run, setup, frame, png)
        else:
            splats = run.frame(frame)
            pov = out_dir / f"{frame:04d}.pov"
            povray.write_pov(pov, splats, run.albedo(splats), setup,
                             obstacle_shapes(run.scene, frame / run.fps, ground=False))
            povray.render_pov(pov, png, setup.view.width, setup.view.height)
        written.append(png)
        if progress:
            progress(frame)
    if video and written:
        write_video(written, run.path / "animation.mp4", run.fps)
    return written


class LiveRenderer:
    """Renders the frames of a run directory as the simulation writes them
    (``phyxel run --render``): the setup is fixed at frame 0, the video made at the end."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._run: RunFrames | None = None
        self._setup: RenderSetup | None = None
        self.written: list[Path] = []

    def render(self, frame: int) -> Path:
        if self._run is None:
            self._run = RunFrames(self.path)
            self._setup = RenderSetup.from_scene(self._run.scene, self._run.frame(0))
            (self.path / "render").mkdir(exist_ok=True)
        png = render_frame_png(self._run, self._setup, frame,
                               self.path / "render" / f"{frame:04d}.png")
        self.written.append(png)
        return png

    def finish(self) -> Path | None:
        """Write ``animation.mp4`` from the frames rendered; its path (None if none)."""
        from phyxel.render.video import write_video

        if not self.written or self._run is None:
            return None
        return write_video(self.written, self.path / "animation.mp4", self._run.fps)
