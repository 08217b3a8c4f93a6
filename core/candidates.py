"""Candidate positions: any placement region restricted to a lattice of its parameters.

Occlusion depends on a camera's centre only, and ray casting a new centre against a large scene costs far more
than the rest of an evaluation (100,000 triangles x 10,000 targets: ~70 ms a centre, against ~1 ms for the
covariances of one camera).  A continuous optimiser proposes new centres at every step, so a real scene makes
it crawl.  :class:`LatticeRegion` restricts the centres to a lattice of ``n_i`` points per placement parameter
(the sphere's α and β, a box's x, y, z, a surface's u, v, a rail's s): the optimiser still works on the
continuous parameters, each snapped to its nearest lattice node, so the set of centres is finite and known in
advance.  :meth:`core.accuracy.AccuracyModel.prime_occlusion` ray-casts them all once (``samples()`` lists
them); every evaluation after that only looks occlusion up, and the answers are exact for the positions used.
Orientation (free orientation's yaw, pitch, roll) stays continuous: it does not change occlusion.

The snapped landscape is piecewise constant in position, so gradient-based polishing is pointless there:
the region says ``discrete = True`` and :class:`core.optimise.hybrid.DEMinimax` skips its polish.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError


class LatticeRegion:
    """``region`` with its placement parameters snapped to ``points`` lattice nodes each (an int for all, or
    one per parameter).  A bounded parameter's nodes include both bounds (``n ≥ 2``, step
    ``(hi − lo)/(n − 1)``); a periodic one's are ``n`` equal steps round its period (``n ≥ 1``)."""

    discrete = True

    def __init__(self, region, points):
        self.region = region
        k = int(region.n_params)
        pts = np.asarray(points)
        if pts.ndim == 0:
            pts = np.full(k, pts)
        if pts.shape != (k,) or not all(float(p).is_integer() for p in pts.ravel()):
            raise InputError(f"lattice needs one whole number of points per placement parameter ({k} for the "
                             f"{region.to_json()['kind']} region), got {np.asarray(points).tolist()!r}")
        self.points = pts.astype(np.int64)
        self.bounds = np.asarray(region.bounds, dtype=float)
        self.periodic = np.asarray(region.periodic, dtype=bool)
        need = np.where(self.periodic, 1, 2)
        bad = np.flatnonzero(self.points < need)
        if len(bad):
            i = int(bad[0])
            raise InputError(f"lattice: parameter {i + 1} of the {region.to_json()['kind']} region needs at least "
                             f"{need[i]} points, got {int(self.points[i])}")
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        self.step = (hi - lo) / np.where(self.periodic, self.points, np.maximum(self.points - 1, 1))
        self.n_params = k
        if int(np.prod(self.points)) > 1_000_000:
            raise InputError(f"lattice of {int(np.prod(self.points)):,} nodes is too fine (at most 1,000,000)")
        # every node's position, computed once: a camera's centre is always the same bits, so the occlusion
        # cache (keyed by centre) recognises it whatever population it comes in
        self._table = np.asarray(region.param_positions(self.nodes()), dtype=float)

    @property
    def aim(self):
        return self.region.aim

    def __getattr__(self, name):
        # what the wrapped region offers beyond the interface (a sphere's radius, poses, angles, ...)
        if name == "region":
            raise AttributeError(name)
        return getattr(self.region, name)

    def _index(self, p) -> np.ndarray:
        """Lattice index (..., n_params) of the node nearest to parameters p."""
        k = np.rint((np.asarray(p, dtype=float) - self.bounds[:, 0]) / self.step)
        return np.where(self.periodic, np.mod(k, self.points), np.clip(k, 0, self.points - 1)).astype(np.int64)

    def snap(self, p) -> np.ndarray:
        """Parameters (..., n_params) moved to their nearest lattice node."""
        return self.bounds[:, 0] + self._index(p) * self.step

    def param_positions(self, p) -> np.ndarray:
        k = self._index(p)
        return self._table[np.ravel_multi_index(tuple(np.moveaxis(k, -1, 0)), tuple(self.points))]

    def nodes(self) -> np.ndarray:
        """Every lattice node's parameters, (N, n_params)."""
        lo = self.bounds[:, 0]
        axes = [lo[i] + np.arange(n) * self.step[i] for i, n in enumerate(self.points)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, self.n_params)

    def samples(self) -> np.ndarray:
        """The distinct candidate positions (a sphere's pole, say, is one position for every β)."""
        return np.unique(self._table, axis=0)

    def to_json(self) -> dict:
        return {**self.region.to_json(), "lattice": self.points.tolist(), "candidates": int(len(self.samples()))}
