"""Rendering: the built-in splat renderer, POV-Ray export, frames to PNG and video.

:func:`~phyxel.render.splat.render_splats` draws a :class:`~phyxel.render.splat_frame.
SplatFrame` (elliptical, crease-clipped surfels); :mod:`phyxel.render.run` renders the frames
of a run directory.
"""

from phyxel.render.camera import View, auto_camera
from phyxel.render.splat import Ground, Light, Look, render_splats, splat_buffers, to_srgb8
from phyxel.render.splat_frame import SplatFrame, splat_frame, tangent_axes

__all__ = ["Ground", "Light", "Look", "SplatFrame", "View", "auto_camera", "render_splats",
           "splat_buffers", "splat_frame", "tangent_axes", "to_srgb8"]
