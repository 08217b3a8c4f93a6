"""Search spaces for camera centres: the paper's viewing sphere (§2.5.1).

A camera at polar angle α from the axis ``a`` and azimuth β (from +X towards +Y when ``a = +Z``) sits at
``c = o + r (sin α cos β, sin α sin β, cos α)`` and looks at the centre ``o`` with the look-at rule of
:func:`core.camera.look_at_rotation`.  α ∈ [α_min, α_max] (default [0°, 80°]), β ∈ [0°, 360°).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import look_at_rotation
from .errors import InputError


@dataclass(frozen=True)
class ViewingSphere:
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 1.0
    alpha_min: float = 0.0
    alpha_max: float = 80.0
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self):
        c = np.asarray(self.center, dtype=float)
        if c.shape != (3,) or not np.isfinite(c).all():
            raise InputError(f"sphere center must be three finite numbers, got {self.center!r}")
        if not np.isfinite(self.radius) or self.radius <= 0:
            raise InputError(f"sphere radius must be a positive number, got {self.radius!r}")
        lo, hi = self.alpha_min, self.alpha_max
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo <= 180.0 and 0.0 <= hi <= 180.0):
            raise InputError(f"sphere alpha range must lie within [0, 180] degrees, got [{lo!r}, {hi!r}]")
        if lo > hi:
            raise InputError(f"sphere alpha range is empty: alpha_min {lo!r} > alpha_max {hi!r}")
        a = np.asarray(self.axis, dtype=float)
        if a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) < 1e-12:
            raise InputError(f"sphere axis must be a non-zero vector of three numbers, got {self.axis!r}")

    def frame(self) -> np.ndarray:
        """Rows e1, e2, a: the frame in which (α, β) are spherical angles (identity for a = +Z)."""
        a = np.asarray(self.axis, dtype=float)
        a = a / np.linalg.norm(a)
        ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = ref - (ref @ a) * a
        e1 /= np.linalg.norm(e1)
        return np.stack([e1, np.cross(a, e1), a])

    def positions(self, alpha_deg, beta_deg) -> np.ndarray:
        """Camera centres (..., 3) for angles in degrees."""
        al = np.radians(np.asarray(alpha_deg, dtype=float))
        be = np.radians(np.asarray(beta_deg, dtype=float))
        local = np.stack([np.sin(al) * np.cos(be), np.sin(al) * np.sin(be), np.cos(al)], axis=-1)
        if tuple(self.axis) != (0.0, 0.0, 1.0):
            local = local @ self.frame()
        return np.asarray(self.center, dtype=float) + self.radius * local

    def poses(self, alpha_deg, beta_deg) -> tuple[np.ndarray, np.ndarray]:
        """(rotation (..., 3, 3), centre (..., 3)) of cameras looking at the sphere's centre."""
        c = self.positions(alpha_deg, beta_deg)
        return look_at_rotation(c, np.asarray(self.center, dtype=float)), c

    # ---- the region interface shared with BoxRegion, SurfaceRegion, RailRegion: parameters (α, β)
    n_params = 2

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[self.alpha_min, self.alpha_max], [0.0, 360.0]])

    @property
    def periodic(self) -> np.ndarray:
        return np.array([False, True])

    @property
    def aim(self) -> np.ndarray:
        return np.asarray(self.center, dtype=float)

    def param_positions(self, p) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return self.positions(p[..., 0], p[..., 1])

    def samples(self, step_deg: float = 2.0) -> np.ndarray:
        """Positions every ``step_deg`` in α and β (for the reachability check)."""
        n_alpha = max(2, int(np.ceil((self.alpha_max - self.alpha_min) / step_deg)) + 1)
        A, B = np.meshgrid(np.linspace(self.alpha_min, self.alpha_max, n_alpha), np.arange(0.0, 360.0, step_deg),
                           indexing="ij")
        return self.positions(A.ravel(), B.ravel())

    def to_json(self) -> dict:
        return {"kind": "sphere", "center": [float(v) for v in self.center], "radius": self.radius,
                "alpha_min": self.alpha_min, "alpha_max": self.alpha_max, "axis": [float(v) for v in self.axis]}

    def angles(self, positions) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`positions` (α in [0, 180], β in [0, 360)) for points on or off the sphere."""
        d = (np.asarray(positions, dtype=float) - np.asarray(self.center, dtype=float)) @ self.frame().T
        alpha = np.degrees(np.arctan2(np.hypot(d[..., 0], d[..., 1]), d[..., 2]))
        beta = np.degrees(np.arctan2(d[..., 1], d[..., 0])) % 360.0
        return alpha, beta


# ------------------------------------------------------------------------------------------------------
# Search spaces beyond the sphere: every region maps a few continuous parameters per camera to a camera
# centre (``param_positions``); an aim (a point all cameras look at) or free orientation (three more angles,
# see AccuracyProblem) completes the pose.  A region offers ``n_params``, ``bounds`` (n, 2), ``periodic`` (n,),
# ``param_positions(p)``, ``samples()`` (positions spread over it, for the reachability check) and ``aim``.

@dataclass(frozen=True)
class BoxRegion:
    """Cameras anywhere inside an axis-aligned box (a room, a tripod zone); parameters (x, y, z)."""

    lo: tuple
    hi: tuple
    aim: np.ndarray | None = None

    def __post_init__(self):
        lo, hi = np.asarray(self.lo, dtype=float), np.asarray(self.hi, dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise InputError("box region needs two corners of three finite numbers")
        if (hi < lo).any():
            raise InputError(f"box region is empty: a coordinate of its upper corner {hi.tolist()} is below the lower "
                             f"corner {lo.tolist()}")

    n_params = 3

    @property
    def bounds(self):
        return np.stack([np.asarray(self.lo, dtype=float), np.asarray(self.hi, dtype=float)], axis=1)

    @property
    def periodic(self):
        return np.zeros(3, dtype=bool)

    def param_positions(self, p):
        return np.asarray(p, dtype=float)

    def samples(self, n: int = 9):
        axes = [np.linspace(a, b, n) for a, b in self.bounds]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def to_json(self):
        return {"kind": "box", "lo": list(map(float, self.lo)), "hi": list(map(float, self.hi))}


class SurfaceRegion:
    """Cameras on a triangle mesh surface (a wall, a ceiling); parameters (u, v) ∈ [0, 1]².

    ``u`` walks the triangles in proportion to their area (so uniform (u, v) is uniform on the surface) and also
    fixes the first barycentric coordinate inside the triangle, ``v`` the second:
    ``P = (1 − √r) A + √r (1 − v) B + √r v C`` with r the fraction of u within its triangle's share.  Continuous
    inside each triangle; the optimisers cope with the seams."""

    n_params = 2

    def __init__(self, vertices, triangles, aim=None, name: str = "surface"):
        v = np.asarray(vertices, dtype=float).reshape(-1, 3)
        t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if len(t) == 0:
            raise InputError(f"{name} region: the mesh has no faces to put cameras on")
        self.a, self.b, self.c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        area = 0.5 * np.linalg.norm(np.cross(self.b - self.a, self.c - self.a), axis=1)
        if area.sum() <= 0:
            raise InputError(f"{name} region: the mesh has no area")
        self.cdf = np.cumsum(area) / area.sum()
        self.start = np.concatenate([[0.0], self.cdf[:-1]])
        self.aim = aim
        self.name = name

    bounds = property(lambda self: np.array([[0.0, 1.0], [0.0, 1.0]]))
    periodic = property(lambda self: np.zeros(2, dtype=bool))

    def param_positions(self, p):
        p = np.asarray(p, dtype=float)
        u, v = np.clip(p[..., 0], 0, 1), np.clip(p[..., 1], 0, 1)
        k = np.minimum(np.searchsorted(self.cdf, u, side="left"), len(self.cdf) - 1)
        share = self.cdf[k] - self.start[k]
        r = np.sqrt(np.clip(np.where(share > 0, (u - self.start[k]) / np.where(share > 0, share, 1), 0), 0, 1))
        return ((1 - r)[..., None] * self.a[k] + (r * (1 - v))[..., None] * self.b[k]
                + (r * v)[..., None] * self.c[k])

    def samples(self, n: int = 40):
        U, V = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
        return self.param_positions(np.stack([U.ravel(), V.ravel()], axis=-1))

    def to_json(self):
        return {"kind": "surface", "triangles": int(len(self.a)), "area": float(np.linalg.norm(
            np.cross(self.b - self.a, self.c - self.a), axis=1).sum() / 2)}


class RailRegion:
    """Cameras on a polyline (a rail, a truss); parameter s ∈ [0, 1] along its length."""

    n_params = 1

    def __init__(self, points, aim=None):
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(pts) < 2 or not np.isfinite(pts).all():
            raise InputError("rail region needs at least two points of three finite numbers")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if seg.sum() <= 0:
            raise InputError("rail region has zero length")
        self.points = pts
        self.cum = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
        self.aim = aim

    bounds = property(lambda self: np.array([[0.0, 1.0]]))
    periodic = property(lambda self: np.zeros(1, dtype=bool))

    def param_positions(self, p):
        s = np.clip(np.asarray(p, dtype=float)[..., 0], 0, 1)
        return np.stack([np.interp(s, self.cum, self.points[:, i]) for i in range(3)], axis=-1)

    def samples(self, n: int = 200):
        return self.param_positions(np.linspace(0, 1, n)[:, None])

    def to_json(self):
        return {"kind": "rail", "points": self.points.tolist()}


def free_rotation(yaw_deg, pitch_deg, roll_deg) -> np.ndarray:
    """World-to-camera rows for a camera looking along (yaw, pitch) — yaw from +X towards +Y, pitch up from the
    horizontal — then rolled about its optical axis."""
    y, p, r = (np.radians(np.asarray(a, dtype=float)) for a in (yaw_deg, pitch_deg, roll_deg))
    z = np.stack([np.cos(p) * np.cos(y), np.cos(p) * np.sin(y), np.sin(p)], axis=-1)
    base = look_at_rotation(np.zeros(z.shape), z)   # looking along z from the origin, the spec's up rule
    c, s = np.cos(r)[..., None], np.sin(r)[..., None]
    x = c * base[..., 0, :] + s * base[..., 1, :]
    yv = -s * base[..., 0, :] + c * base[..., 1, :]
    return np.stack([x, yv, base[..., 2, :]], axis=-2)
