"""Ray casting of target → camera segments against triangle meshes, accelerated, in numpy.

:class:`MeshOccluder` implements the occluder seam of :mod:`core.visibility` (``segments_blocked``).  Its
acceleration exploits what camera networks ask: many segments share an end point (the camera centre).  For
each shared end point it builds a *cube map* of the scene seen from there: the six faces of a cube around
the point, each a G x G grid of bins over the part of the face's image plane the segments point into (their
footprint); every triangle that can reach a segment (in front of the face, not wholly beyond the farthest
segment start, its projection meeting the footprint) is clipped to the half-space in front of the face,
projected, and listed in the bins its projected bounding box covers.  A segment then only
meets the triangles of the bin its direction falls in, tested exactly (Möller–Trumbore).  The same test runs
for every candidate, so the answers are those of the brute-force test (:class:`TriangleOccluder`), which is
used for segments that share no end point.

Written here because neither numpy nor scipy has a ray-casting acceleration structure; inside Blender the
add-on can supply ``mathutils.bvhtree`` behind the same seam (a test checks that they agree).
"""
from __future__ import annotations

import numpy as np

from .visibility import TriangleOccluder

# the six cube faces as (rows of a rotation whose third row is the face's axis)
_FACES = np.array([
    [[0, 1, 0], [0, 0, 1], [1, 0, 0]], [[0, -1, 0], [0, 0, 1], [-1, 0, 0]],
    [[0, 0, 1], [1, 0, 0], [0, 1, 0]], [[0, 0, -1], [1, 0, 0], [0, -1, 0]],
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]], [[-1, 0, 0], [0, 1, 0], [0, 0, -1]],
], dtype=float)
_EDGES = ((0, 1), (1, 2), (2, 0))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (K, 3) arrays (np.cross's generic broadcasting is ~3x slower here)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


class MeshOccluder:
    """Occlusion by triangle meshes: ``vertices`` (V, 3), ``triangles`` (F, 3); hits closer than
    ``ignore_near`` to a segment's start are ignored (the spec's ``1e-6 · scene size``)."""

    def __init__(self, vertices, triangles, ignore_near: float, min_group: int = 64, pairs_per_chunk: int = 1 << 21):
        self.brute = TriangleOccluder(vertices, triangles, ignore_near)
        self.vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
        self.triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        self.corners = self.vertices[self.triangles]        # (F, 3 corners, 3): gathered once, read per camera
        self._extent = float(np.abs(self.corners).max()) if len(self.corners) else 0.0
        self.ignore_near = float(ignore_near)
        self.min_group = int(min_group)
        self.pairs_per_chunk = int(pairs_per_chunk)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def segments_blocked(self, starts, ends) -> np.ndarray:
        starts = np.asarray(starts, dtype=float).reshape(-1, 3)
        ends = np.asarray(ends, dtype=float).reshape(-1, 3)
        out = np.zeros(len(starts), dtype=bool)
        if len(starts) == 0 or self.n_triangles == 0:
            return out
        uniq, inverse, counts = np.unique(ends, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        order = np.argsort(inverse, kind="stable")
        bounds = np.concatenate([[0], np.cumsum(counts)])
        loose = []
        for g, end in enumerate(uniq):  # a Python loop over cameras (tens), never over targets
            idx = order[bounds[g]:bounds[g + 1]]
            if len(idx) < self.min_group:
                loose.append(idx)
                continue
            out[idx] = self._blocked_from(end, starts[idx])
        if loose:
            idx = np.concatenate(loose)
            out[idx] = self.brute.segments_blocked(starts[idx], ends[idx])
        return out

    # ---------------------------------------------------------------- one end point, cube-map binning
    def _blocked_from(self, end: np.ndarray, starts: np.ndarray) -> np.ndarray:
        out = np.zeros(len(starts), dtype=bool)
        d = starts - end                                   # direction from the end point to each start
        axis = np.argmax(np.abs(d), axis=1)                # cube face: major axis and its sign
        face_of = 2 * axis + (d[np.arange(len(d)), axis] < 0)
        rel = self.corners - end                           # (F, 3, 3) triangle corners seen from the end point
        # "in front of a face" means z > eps, eps relative to the scene's extent seen from the end point
        eps = 1e-9 * max(1.0, self._extent + float(np.abs(end).max()))
        for f in range(6):
            sel = np.flatnonzero(face_of == f)
            if len(sel) == 0:
                continue
            R = _FACES[f]
            seg = d[sel] @ R.T                              # face frame: z along the face's axis
            u = seg[:, 0] / seg[:, 2]
            v = seg[:, 1] / seg[:, 2]
            # the segments' footprint on the face (their directions' (u, v) box) and their farthest depth:
            # only triangles reaching into both can block one of them, so the bins cover just the footprint
            box = (u.min(), u.max(), v.min(), v.max())
            # triangles wholly behind the end point, or wholly beyond every segment's far end, meet none:
            # culled on the corners' depths alone before anything else is computed for them
            zt = (rel.reshape(-1, 3) @ R[2]).reshape(-1, 3)
            z_far = seg[:, 2].max() * (1 + 1e-9)
            keep = ((np.maximum(np.maximum(zt[:, 0], zt[:, 1]), zt[:, 2]) > eps)
                    & (np.minimum(np.minimum(zt[:, 0], zt[:, 1]), zt[:, 2]) <= z_far))
            n_keep = int(np.count_nonzero(keep))
            if n_keep == 0:
                continue
            ids = np.flatnonzero(keep) if n_keep < len(keep) else np.arange(len(keep))
            kept = rel[ids] if n_keep < len(keep) else rel
            g, lists, starts_csr = self._bin_face(ids, (kept.reshape(-1, 3) @ R.T).reshape(-1, 3, 3), box, eps)
            if g == 0:
                continue
            b = self._bin_of(u, v, box, g)
            n_cand = starts_csr[b + 1] - starts_csr[b]
            out[sel] = self._test_candidates(starts[sel], end, b, n_cand, starts_csr, lists)
        return out

    @staticmethod
    def _bin_of(u, v, box, g: int) -> np.ndarray:
        """Bin index (row-major, g x g over ``box``) of face-plane points (u, v)."""
        u0, u1, v0, v1 = box
        # clipped as floats, then cast: far or clipped triangles project to huge (u, v), and a footprint of one
        # direction has zero width (every point then falls in bin 0, where its triangles are listed too)
        bx = np.clip((u - u0) * (g / max(u1 - u0, 1e-300)), 0, g - 1).astype(np.int64)
        by = np.clip((v - v0) * (g / max(v1 - v0, 1e-300)), 0, g - 1).astype(np.int64)
        return by * g + bx

    def _bin_face(self, ids: np.ndarray, corners: np.ndarray, box, eps: float):
        """Bin triangles ``ids`` (their corners (F, 3, 3) in one cube face's frame) over the segments' footprint
        ``box`` (u0, u1, v0, v1) of that face; returns (G, triangle ids, CSR starts) or (0, None, None)."""
        z = corners[..., 2]
        front = z > eps
        # projected bounding box of each triangle clipped to z ≥ eps.  Wholly in front (the usual case): the box
        # of its three projected corners, by elementwise min/max over the corners (reductions over a length-3
        # axis are slow in numpy).  Straddling z = eps: its front corners and the points where its edges cross.
        lo_u, hi_u, lo_v, hi_v = (np.empty(len(ids)) for _ in range(4))
        whole = front.all(axis=1)
        zw = z[whole]
        pu, pv = corners[whole, :, 0] / zw, corners[whole, :, 1] / zw
        lo_u[whole] = np.minimum(np.minimum(pu[:, 0], pu[:, 1]), pu[:, 2])
        hi_u[whole] = np.maximum(np.maximum(pu[:, 0], pu[:, 1]), pu[:, 2])
        lo_v[whole] = np.minimum(np.minimum(pv[:, 0], pv[:, 1]), pv[:, 2])
        hi_v[whole] = np.maximum(np.maximum(pv[:, 0], pv[:, 1]), pv[:, 2])
        part = ~whole
        if part.any():
            cp, zp, fp = corners[part], z[part], front[part]
            with np.errstate(divide="ignore", invalid="ignore"):
                cu = [np.where(fp, cp[..., 0] / zp, np.nan)]
                cv = [np.where(fp, cp[..., 1] / zp, np.nan)]
                for i, j in _EDGES:
                    zi, zj = zp[:, i], zp[:, j]
                    crosses = fp[:, i] != fp[:, j]
                    t = (eps - zi) / (zj - zi)
                    q = cp[:, i] + t[:, None] * (cp[:, j] - cp[:, i])
                    cu.append(np.where(crosses, q[:, 0] / eps, np.nan)[:, None])
                    cv.append(np.where(crosses, q[:, 1] / eps, np.nan)[:, None])
            cu, cv = np.concatenate(cu, axis=1), np.concatenate(cv, axis=1)
            lo_u[part], hi_u[part] = np.nanmin(cu, axis=1), np.nanmax(cu, axis=1)
            lo_v[part], hi_v[part] = np.nanmin(cv, axis=1), np.nanmax(cv, axis=1)
        # pad by rounding: a hit point projects where its ray's direction does, up to a few ulps
        pad_u, pad_v = 1e-9 * (1 + np.abs(lo_u) + np.abs(hi_u)), 1e-9 * (1 + np.abs(lo_v) + np.abs(hi_v))
        lo_u, hi_u, lo_v, hi_v = lo_u - pad_u, hi_u + pad_u, lo_v - pad_v, hi_v + pad_v
        u0, u1, v0, v1 = box
        inside = (hi_u >= u0) & (lo_u <= u1) & (hi_v >= v0) & (lo_v <= v1)
        if not inside.any():
            return 0, None, None
        ids, lo_u, hi_u, lo_v, hi_v = ids[inside], lo_u[inside], hi_u[inside], lo_v[inside], hi_v[inside]
        g = int(np.clip(np.sqrt(len(ids) / 2.0), 8, 1024))
        x0, y0 = np.divmod(self._bin_of(lo_u, lo_v, box, g), g)[::-1]
        x1, y1 = np.divmod(self._bin_of(hi_u, hi_v, box, g), g)[::-1]
        # expand every triangle into the bins of its box (a pair list sorted by bin → CSR)
        nx, ny = x1 - x0 + 1, y1 - y0 + 1
        n = nx * ny
        owner = np.repeat(np.arange(len(ids)), n)
        k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        bins = (y0[owner] + k // nx[owner]) * g + x0[owner] + k % nx[owner]
        order = np.argsort(bins, kind="stable")
        lists = ids[owner[order]]
        starts_csr = np.searchsorted(bins[order], np.arange(g * g + 1))
        return g, lists, starts_csr

    def _test_candidates(self, starts, end, b, n_cand, starts_csr, lists) -> np.ndarray:
        """Exact segment-triangle tests of each segment against the triangles of its bin, in chunks."""
        out = np.zeros(len(starts), dtype=bool)
        csum = np.cumsum(n_cand)
        total = int(csum[-1]) if len(csum) else 0
        if total == 0:
            return out
        s0 = 0
        while s0 < len(starts):
            # as many segments as fit in one chunk of candidate pairs
            base = csum[s0 - 1] if s0 else 0
            s1 = int(np.searchsorted(csum, base + self.pairs_per_chunk, side="right"))
            s1 = max(s1, s0 + 1)
            cnt = n_cand[s0:s1]
            seg_idx = np.repeat(np.arange(s0, s1), cnt)
            k = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            cand = lists[starts_csr[b[seg_idx]] + k]
            o = starts[seg_idx]
            dvec = end - o
            corner = self.corners[cand]
            p0 = corner[:, 0]
            e1 = corner[:, 1] - p0
            e2 = corner[:, 2] - p0
            pvec = _cross(dvec, e2)
            det = np.einsum("ij,ij->i", pvec, e1)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                tvec = o - p0
                uu = np.einsum("ij,ij->i", tvec, pvec) * inv
                qvec = _cross(tvec, e1)
                vv = np.einsum("ij,ij->i", dvec, qvec) * inv
                t = np.einsum("ij,ij->i", qvec, e2) * inv
                near = self.ignore_near / np.linalg.norm(dvec, axis=1)
            hit = (np.abs(det) > 1e-300) & (uu >= 0) & (vv >= 0) & (uu + vv <= 1) & (t > near) & (t < 1)
            out[seg_idx[hit]] = True
            s0 = s1
        return out
