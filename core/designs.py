"""The six designs of the paper's Figure 11, as target sets with a search space and a camera.

The paper does not publish its targets; these follow its pictures: 1 m square planes of regularly spaced
targets (normals out of the surface), a unit cube for the box designs.  Shared by the benchmarks and by the
script that builds the bundled .blend scenes, so both describe the same experiments.

=====  ==============================  =======  =========================================
name   Figure 11                        cameras  targets
=====  ==============================  =======  =========================================
a      3 cameras observing a plane      3        5x5 plane z = 0
b      4 cameras over a plane           4        5x5 plane z = 0 (the spec's worked check)
c      8 over 2 adjoining planes        8        5x5 on the top and the front face of a cube
d      16 over 3 adjoining faces        16       10x10 on top, front and right faces (300)
e      8 observing 3 opposite faces     8        5x5 on top, front and back faces
f      8 over 3 adjoining faces         8        5x5 on top, front and right faces
=====  ==============================  =======  =========================================
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import Intrinsics
from .placement import ViewingSphere
from .targets import Targets

WORKED_CAMERA = Intrinsics(lens=35, sensor_width=36, sensor_height=24, sensor_fit="HORIZONTAL",
                           resolution=(1920, 1080))

# faces of the unit cube centred at (0, 0, 0.5) resting on z = 0: (centre, normal, in-plane u, in-plane v)
CUBE_FACES = {
    "top": ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "front": ((0.0, -0.5, 0.5), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "back": ((0.0, 0.5, 0.5), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "right": ((0.5, 0.0, 0.5), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
}


@dataclass(frozen=True)
class Design:
    name: str
    title: str
    count: int
    targets: Targets
    sphere: ViewingSphere
    intrinsics: Intrinsics
    faces: tuple[str, ...]   # which faces carry targets ("plane" for the single plane)
    grid: int                # targets per face side


def face_grid(face: str, n: int, inset: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """n x n targets on a cube face, inset from its edges; (positions, normals)."""
    c, nrm, u, v = (np.array(a) for a in CUBE_FACES[face])
    g = np.linspace(-0.5 + inset, 0.5 - inset, n)
    U, V = np.meshgrid(g, g, indexing="ij")
    pos = c + U.reshape(-1, 1) * u + V.reshape(-1, 1) * v
    return pos, np.tile(nrm, (len(pos), 1))


def plane_grid(n: int = 5, half: float = 0.5) -> Targets:
    g = np.linspace(-half, half, n)
    X, Y = np.meshgrid(g, g)
    pos = np.c_[X.ravel(), Y.ravel(), np.zeros(n * n)]
    return Targets.from_arrays(pos, np.tile([0.0, 0.0, 1.0], (n * n, 1)), source="plane design")


def _box(faces, n):
    parts = [face_grid(f, n) for f in faces]
    return Targets.from_arrays(np.vstack([p for p, _ in parts]), np.vstack([q for _, q in parts]),
                               source="box design")


def design(name: str) -> Design:
    """One of the six designs, 'a' to 'f'."""
    if name in ("a", "b"):
        count = 3 if name == "a" else 4
        title = "3 cameras observing a plane" if name == "a" else "4 cameras over a plane"
        return Design(name, title, count, plane_grid(), ViewingSphere(radius=2.0, alpha_max=80.0), WORKED_CAMERA,
                      ("plane",), 5)
    spec = {"c": ("8 cameras over 2 adjoining planes", 8, ("top", "front"), 5),
            "d": ("16 cameras over 3 adjoining faces", 16, ("top", "front", "right"), 10),
            "e": ("8 cameras observing 3 opposite faces", 8, ("top", "front", "back"), 5),
            "f": ("8 cameras over 3 adjoining faces", 8, ("top", "front", "right"), 5)}
    if name not in spec:
        raise KeyError(f"design must be one of a-f, got {name!r}")
    title, count, faces, n = spec[name]
    targets = _box(faces, n)
    # the cube (1 m, diagonal 1.73 m) fits the 35 mm frame's short side from 3.2 m; cameras may go a little
    # below the horizon of the cube's centre to see the side faces squarely
    sphere = ViewingSphere(center=tuple(targets.centroid), radius=3.2, alpha_min=0.0, alpha_max=110.0)
    return Design(name, title, count, targets, sphere, WORKED_CAMERA, faces, n)


DESIGNS = tuple("abcdef")
