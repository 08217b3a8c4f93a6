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

    def angles(self, positions) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`positions` (α in [0, 180], β in [0, 360)) for points on or off the sphere."""
        d = (np.asarray(positions, dtype=float) - np.asarray(self.center, dtype=float)) @ self.frame().T
        alpha = np.degrees(np.arctan2(np.hypot(d[..., 0], d[..., 1]), d[..., 2]))
        beta = np.degrees(np.arctan2(d[..., 1], d[..., 0])) % 360.0
        return alpha, beta
