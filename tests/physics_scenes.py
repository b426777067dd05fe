"""Small scenes for the physics tests, built from TOML text like a user would write."""

from __future__ import annotations

import numpy as np

from phyxel import Scene, Simulation


def material(young=1e6, poisson=0.3, density=1000.0, **extra) -> str:
    lines = [f"density = {density}", f"young = {young}", f"poisson = {poisson}"]
    lines += [f"{key} = {value}" for key, value in extra.items()]
    return "\n".join(lines)


def box_scene(size, resolution, *, gravity=(0.0, 0.0, 0.0), mat=None, position=(0, 0, 0),
              constraints="", obstacles="", velocity=(0, 0, 0), angular_velocity=(0, 0, 0),
              fps=30, frames=2, surfels=500, cfl=0.4, shape=None) -> Scene:
    shape = shape or f'{{ kind = "box", size = [{size[0]}, {size[1]}, {size[2]}] }}'
    text = f"""
name = "test"
[simulation]
frames = {frames}
fps = {fps}
cfl = {cfl}
gravity = [{gravity[0]}, {gravity[1]}, {gravity[2]}]
[materials.m]
{mat or material()}
[[bodies]]
name = "b"
material = "m"
shape = {shape}
position = [{position[0]}, {position[1]}, {position[2]}]
velocity = [{velocity[0]}, {velocity[1]}, {velocity[2]}]
angular_velocity = [{angular_velocity[0]}, {angular_velocity[1]}, {angular_velocity[2]}]
resolution = {resolution}
surfels = {surfels}
{constraints}
{obstacles}
"""
    return Scene.from_toml(text, base_dir=".")


def momentum(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    nodes = sim.nodes
    p = (nodes.mass[:, None] * nodes.velocity).sum(0)
    L = (nodes.mass[:, None] * np.cross(nodes.position, nodes.velocity)).sum(0)
    return p, L
