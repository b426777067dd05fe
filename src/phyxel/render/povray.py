"""POV-Ray export: a frame as a ``.pov`` scene of clipped elliptical discs, rendered with the
``povray`` program when it is installed (Debian/Ubuntu: ``apt-get install povray``).

Each splat is the unit ``disc`` mapped by ``matrix <U, V, n, c>`` to its ellipse
``c + a U + b V``; its crease lines ``α a + β b ≤ γ`` are ``clipped_by`` planes in the disc's
own coordinates, carried by the same matrix (Wicke et al. 2004 clipping, as in the built-in
renderer). Splats are grouped in one ``union`` per sheet colour and kind, whose texture sits
in world space, so the ``normal { bumps }`` noise of fracture faces is continuous across
discs. Obstacles (planes other than the ground, spheres, boxes) are POV-Ray primitives with a
plain grey material, where their prescribed motion puts them at the frame. The paper's
images were made with POV-Ray (Pauly et al. 2005, §6), extended to ray-trace point-set
surfaces; here discs are flat, so curved surfaces look finely faceted up close.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np

from phyxel.render.obstacles import OBSTACLE_COLOR
from phyxel.render.splat_frame import SplatFrame

__all__ = ["MISSING", "executable", "write_pov", "render_pov"]

MISSING = ("POV-Ray is not installed (no `povray` program on PATH); install it "
           "(Debian/Ubuntu: apt-get install povray) or use --engine splat")


def executable() -> str | None:
    """Path of the ``povray`` program, or None."""
    return shutil.which("povray")


def _vec(v) -> str:
    return "<" + ", ".join(f"{float(c):.6g}" for c in v) + ">"


def _texture(color, kind: int, setup) -> str:
    look = setup.look
    ambient = _vec(look.ambient_sky)
    if kind == 1:
        color = np.asarray(color) + look.fracture_lighten * (1.0 - np.asarray(color))
        bumps = min(1.0, look.bump_amplitude)
        return (f"texture {{ pigment {{ color rgb {_vec(color)} }} "
                f"normal {{ bumps {bumps:.4g} scale {look.bump_scale:.6g} }} "
                f"finish {{ ambient rgb {ambient} diffuse 1.0 specular {look.fracture_specular}"
                f" roughness 0.2 }} }}")
    return (f"texture {{ pigment {{ color rgb {_vec(color)} }} "
            f"finish {{ ambient rgb {ambient} diffuse 1.0 specular {look.boundary_specular}"
            f" roughness {1.0 / look.boundary_shininess:.4g} }} }}")


def _obstacle(shape, setup) -> str:
    """A POV-Ray primitive of an :class:`~phyxel.render.obstacles.ObstacleShape`."""
    texture = (f"texture {{ pigment {{ color rgb {_vec(OBSTACLE_COLOR)} }} finish {{ ambient "
               f"rgb {_vec(setup.look.ambient_sky)} diffuse 0.9 specular 0.3 roughness 0.05 }} }}")
    if shape.kind == "plane":
        # POV-Ray's plane is the solid half-space below the normal, like the obstacle's
        normal = np.asarray(shape.normal, float)
        return f"plane {{ {_vec(normal)}, {float(np.dot(normal, shape.point)):.6g} {texture} }}"
    if shape.kind == "sphere":
        return f"sphere {{ {_vec(shape.point)}, {shape.radius:.6g} {texture} }}"
    low, high = shape.point - shape.half, shape.point + shape.half
    return f"box {{ {_vec(low)}, {_vec(high)} {texture} }}"


def write_pov(path: str | Path, frame: SplatFrame, albedo: np.ndarray, setup,
              obstacles=()) -> Path:
    """Write ``frame`` with per-splat linear RGB ``albedo`` (k, 3), a
    :class:`~phyxel.render.run.RenderSetup` (camera, lights, ground, look) and the
    ``obstacles`` at the frame (:func:`~phyxel.render.obstacles.obstacle_shapes` without the
    ground, which ``setup`` draws) as a POV-Ray 3.7 scene."""
    view = setup.view
    aspect = view.width / view.height
    eye = view.origin
    target = eye + view.basis[2]
    half_v = math.atan(0.5 * view.pixel * view.height)
    angle = math.degrees(2.0 * math.atan(math.tan(half_v) * aspect))
    lines = [
        "// phyxel frame: elliptical surfels as clipped discs",
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 }",
        f"background {{ color rgb {_vec(setup.look.background)} }}",
        # a negative right vector: phyxel's coordinates are right-handed
        f"camera {{ perspective location {_vec(eye)} up y right -x*{aspect:.6g} "
        f"angle {angle:.6g} sky y look_at {_vec(target)} }}",
    ]
    center = frame.position.mean(axis=0) if frame.count else np.zeros(3)
    span = float(np.ptp(frame.position, axis=0).max()) if frame.count else 1.0
    for light in setup.lights:
        where = center + 100.0 * max(span, 1.0) * np.asarray(light.direction)
        shadow = "" if light.shadows else " shadowless"
        lines.append(f"light_source {{ {_vec(where)} color rgb {_vec(light.color)} parallel "
                     f"point_at {_vec(center)}{shadow} }}")
    if setup.ground is not None:
        g = setup.ground
        distance = float(np.dot(g.normal, g.point))
        lines.append(
            f"plane {{ {_vec(g.normal)}, {distance:.6g} texture {{ pigment {{ color rgb "
            f"{_vec(g.color)} }} finish {{ ambient rgb {_vec(setup.look.ambient_sky)} "
            "diffuse 1.0 } } }")
    lines.extend(_obstacle(shape, setup) for shape in obstacles)
    normal = np.cross(frame.axis_u, frame.axis_v)
    area = np.linalg.norm(normal, axis=1)
    good = area > 1e-12 * np.maximum(np.einsum("ka,ka->k", frame.axis_u, frame.axis_u), 1e-300)
    unit = np.divide(normal, area[:, None], out=np.zeros_like(normal), where=area[:, None] > 0)
    groups: dict[tuple, list[int]] = {}
    for index in np.flatnonzero(good):
        key = (*np.round(albedo[index], 4), int(frame.kind[index]))
        groups.setdefault(key, []).append(int(index))
    for key, members in groups.items():
        lines.append("union {")
        for i in members:
            clip = ""
            cuts = [c for c in frame.clip[i] if c[0] != 0.0 or c[1] != 0.0]
            if cuts:
                planes = " ".join(f"plane {{ <{c[0]:.6g}, {c[1]:.6g}, 0>, {c[2]:.6g} }}"
                                  for c in cuts)
                clip = f" clipped_by {{ intersection {{ {planes} }} }}" if len(cuts) > 1 \
                    else f" clipped_by {{ {planes} }}"
            u, v, n, c = frame.axis_u[i], frame.axis_v[i], unit[i], frame.position[i]
            numbers = ", ".join(f"{x:.7g}" for x in (*u, *v, *n, *c))
            lines.append(f" disc {{ <0, 0, 0>, z, 1{clip} matrix <{numbers}> }}")
        lines.append(f" {_texture(np.array(key[:3]), key[3], setup)}")
        lines.append("}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def render_pov(pov: str | Path, png: str | Path, width: int, height: int,
               antialias: bool = True, timeout: float = 3600.0) -> Path:
    """Render a ``.pov`` file with POV-Ray to a PNG; RenderError if POV-Ray is not installed
    or fails (with the end of its message)."""
    from phyxel.render.run import RenderError

    program = executable()
    if program is None:
        raise RenderError(MISSING)
    command = [program, f"+I{pov}", f"+O{png}", f"+W{width}", f"+H{height}", "+FN", "-D",
               "-V", "-GA", "+WT2"]
    if antialias:
        command.append("+A0.3")
    result = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    if result.returncode != 0 or not Path(png).is_file():
        tail = "\n".join((result.stderr or result.stdout).strip().splitlines()[-8:])
        raise RenderError(f"povray failed on {pov} (status {result.returncode}):\n{tail}")
    return Path(png)
