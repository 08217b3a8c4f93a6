"""Occlusion inside Blender: ``mathutils.bvhtree`` behind core's occluder seam (``segments_blocked``).

Same answers as core's numpy back end (core/occlusion.py), up to single-precision rounding on hits that graze
a triangle's edge: the BVH works in floats.  Used by batch mode inside Blender; a test compares the two on
10,000 random segments.
"""
from __future__ import annotations

import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree


class BVHOccluder:
    """Triangles ``vertices`` (V, 3), ``triangles`` (F, 3) in a BVH; hits closer than ``ignore_near`` to a
    segment's start are ignored, as are hits at its end (the camera)."""

    def __init__(self, vertices, triangles, ignore_near: float):
        v = np.asarray(vertices, dtype=float).reshape(-1, 3)
        t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        self.tree = BVHTree.FromPolygons([tuple(p) for p in v], [tuple(int(i) for i in f) for f in t],
                                         all_triangles=True, epsilon=0.0)
        self.ignore_near = float(ignore_near)

    def segments_blocked(self, starts, ends) -> np.ndarray:
        starts = np.asarray(starts, dtype=float).reshape(-1, 3)
        ends = np.asarray(ends, dtype=float).reshape(-1, 3)
        d = ends - starts
        length = np.linalg.norm(d, axis=1)
        unit = d / np.where(length > 0, length, 1.0)[:, None]
        origin = starts + self.ignore_near * unit
        reach = length - self.ignore_near
        out = np.zeros(len(starts), dtype=bool)
        cast = self.tree.ray_cast
        for i in range(len(starts)):  # one ray per segment: the BVH does the search, in C
            if reach[i] > 0:
                out[i] = cast(Vector(origin[i]), Vector(unit[i]), float(reach[i]))[0] is not None
        return out
