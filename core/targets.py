"""Targets: world positions and unit outward normals (targets are one-sided)."""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

CSV_HEADER = ("x", "y", "z", "nx", "ny", "nz")


@dataclass(frozen=True)
class Targets:
    """``positions`` (T, 3) and unit ``normals`` (T, 3), float64."""

    positions: np.ndarray
    normals: np.ndarray

    @classmethod
    def from_arrays(cls, positions, normals, source: str = "targets") -> "Targets":
        """Validate and normalise: finite numbers, at least one target, no zero-length normal."""
        try:
            p = np.array(positions, dtype=float).reshape(-1, 3) if np.size(positions) else np.zeros((0, 3))
            n = np.array(normals, dtype=float).reshape(-1, 3) if np.size(normals) else np.zeros((0, 3))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{source}: positions and normals must be numbers in rows of three ({exc})") from None
        if len(p) < 1:
            raise InputError(f"{source}: needs at least one target, found none")
        if p.shape != n.shape:
            raise InputError(f"{source}: {len(p)} positions but {len(n)} normals")
        for name, arr in (("position", p), ("normal", n)):
            bad = ~np.isfinite(arr).all(axis=1)
            if bad.any():
                raise InputError(f"{source}: target {int(np.argmax(bad)) + 1} has a {name} that is not a finite number")
        length = np.linalg.norm(n, axis=1)
        zero = length <= 1e-12
        if zero.any():
            raise InputError(f"{source}: target {int(np.argmax(zero)) + 1} has a zero-length normal")
        p.setflags(write=False)
        n = n / length[:, None]
        n.setflags(write=False)
        return cls(p, n)

    @classmethod
    def from_csv(cls, path) -> "Targets":
        """Read a CSV with the header ``x,y,z,nx,ny,nz``; errors name the file, row and column."""
        path = Path(path)
        try:
            with open(path, newline="", encoding="utf-8-sig") as fh:
                rows = list(csv.reader(fh))
        except FileNotFoundError:
            raise InputError(f"targets CSV {path}: file not found") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"targets CSV {path}: cannot be read ({exc.__class__.__name__}: {exc})") from None
        rows = [r for r in rows if any(cell.strip() for cell in r)]
        if not rows:
            raise InputError(f"targets CSV {path}: file is empty, expected header {','.join(CSV_HEADER)}")
        header = tuple(cell.strip().lower() for cell in rows[0])
        if header != CSV_HEADER:
            raise InputError(f"targets CSV {path}: header must be {','.join(CSV_HEADER)}, got {','.join(rows[0])}")
        data = np.empty((len(rows) - 1, 6))
        for i, row in enumerate(rows[1:]):
            if len(row) != 6:
                raise InputError(f"targets CSV {path}: row {i + 2} has {len(row)} cells, expected 6")
            for j, cell in enumerate(row):
                try:
                    value = float(cell)
                except ValueError:
                    raise InputError(f"targets CSV {path}: row {i + 2}, column {CSV_HEADER[j]}: "
                                     f"{cell.strip()!r} is not a number") from None
                if not np.isfinite(value):
                    raise InputError(f"targets CSV {path}: row {i + 2}, column {CSV_HEADER[j]}: "
                                     f"{cell.strip()!r} is not a finite number")
                data[i, j] = value
        return cls.from_arrays(data[:, :3], data[:, 3:], source=f"targets CSV {path}")

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def centroid(self) -> np.ndarray:
        return self.positions.mean(axis=0)

    @property
    def scene_size(self) -> float:
        """Diagonal of the targets' bounding box (1.0 for a single target)."""
        extent = float(np.linalg.norm(self.positions.max(axis=0) - self.positions.min(axis=0)))
        return extent if extent > 0 else 1.0

    def typical_spacing(self) -> float:
        """Median nearest-neighbour distance between targets (scene size for a single target)."""
        if len(self) < 2:
            return self.scene_size
        try:
            from scipy.spatial import cKDTree  # a kd-tree is what this needs
            d, _ = cKDTree(self.positions).query(self.positions, k=2)
            nearest = d[:, 1]
        except ImportError:  # without scipy (a Blender without it): blocked brute force, O(T²) but no memory blow-up
            nearest = np.empty(len(self))
            for i in range(0, len(self), 512):
                d2 = ((self.positions[i:i + 512, None, :] - self.positions[None, :, :]) ** 2).sum(axis=-1)
                d2[d2 == 0] = np.inf  # itself (and exact duplicates)
                nearest[i:i + 512] = np.sqrt(d2.min(axis=1))
        positive = nearest[(nearest > 0) & np.isfinite(nearest)]
        return float(np.median(positive)) if len(positive) else self.scene_size


def write_csv(path, targets: Targets) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_HEADER)
        for p, n in zip(targets.positions, targets.normals):
            w.writerow([repr(float(v)) for v in (*p, *n)])
