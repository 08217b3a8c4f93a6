"""The stereo pivots' zones drawn as rings in the 3D viewport (only while the method is Stereo).

Each pivot empty of the settings' pivot collection gets one horizontal circle per zone radius
(``camnet_radii``), centred on it at its own height: zone 1 is inside the first ring, the last zone beyond the
last.  Drawn live from the custom properties, so editing a radius moves its ring; nothing is written to the
scene.  A pivot whose properties do not parse is skipped here (Optimise and the panel report it).  There is
no drawing in background mode (no GPU), so nothing is registered there.
"""
from __future__ import annotations

import math

import bpy

from . import scene_io

SEGMENTS = 64
COLOUR = (1.0, 0.55, 0.05, 0.9)
LINE_WIDTH = 2.0
_handle = None


def ring_segments(center, radii, segments: int = SEGMENTS) -> list:
    """Line-segment end points (pairs) of horizontal circles of ``radii`` around ``center``."""
    out = []
    cx, cy, cz = center
    for r in radii:
        if not (r > 0 and math.isfinite(r)):
            continue
        pts = [(cx + r * math.cos(2 * math.pi * k / segments), cy + r * math.sin(2 * math.pi * k / segments), cz)
               for k in range(segments)]
        for k in range(segments):
            out += [pts[k], pts[(k + 1) % segments]]
    return out


def _coords(scene) -> list:
    props = getattr(scene, "camnet", None)
    if props is None or props.method != "STEREO" or props.stereo_pivots is None:
        return []
    coords = []
    for obj in props.stereo_pivots.all_objects:
        if obj.type != "EMPTY" or scene_io.RADII_PROPERTY not in obj.keys():
            continue
        try:
            radii, _ = scene_io.pivot_zones(obj)
        except scene_io.InputError:
            continue
        coords += ring_segments(tuple(obj.matrix_world.translation), radii)
    return coords


def draw():
    context = bpy.context
    coords = _coords(context.scene)
    if not coords:
        return
    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
    batch = batch_for_shader(shader, "LINES", {"pos": coords})
    region = context.region
    gpu.state.blend_set("ALPHA")
    shader.bind()
    shader.uniform_float("viewportSize", (region.width, region.height))
    shader.uniform_float("lineWidth", LINE_WIDTH)
    shader.uniform_float("color", COLOUR)
    batch.draw(shader)
    gpu.state.blend_set("NONE")


def register():
    global _handle
    if bpy.app.background or _handle is not None:
        return
    _handle = bpy.types.SpaceView3D.draw_handler_add(draw, (), "WINDOW", "POST_VIEW")


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
