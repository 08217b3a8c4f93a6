"""Reports and files.  Everything is written to a temporary folder first and moved into place at the end,
``report.json`` last, so a failed or interrupted job never leaves a report that looks complete."""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

import core
from core.accuracy import NetworkResult, ellipsoids


def _finite_or_none(x):
    x = float(x)
    return x if np.isfinite(x) else None


def _matrix_or_none(m):
    m = np.asarray(m, dtype=float)
    return m.tolist() if np.isfinite(m).all() else None


def camera_entries(job, cameras) -> list[dict]:
    """cameras: [{name, rotation, center, (alpha, beta)}] → report rows."""
    k = job.intrinsics
    rows = []
    for cam in cameras:
        row = {"name": cam["name"], "location": np.asarray(cam["center"]).tolist(),
               "rotation": np.asarray(cam["rotation"]).tolist(), "focal_px": k.focal_px,
               "principal_point": list(k.principal_point), "resolution": list(k.resolution)}
        if "alpha" in cam:
            row["alpha"], row["beta"] = float(cam["alpha"]), float(cam["beta"])
        rows.append(row)
    return rows


def accuracy_report(job, cameras, result: NetworkResult, command: str, extra: dict | None = None) -> dict:
    t = job.targets
    ell = ellipsoids(t, result, k=job.ellipsoid_k, exaggeration=job.ellipsoid_exaggeration)
    target_rows = []
    for j in range(len(t)):
        target_rows.append({
            "position": t.positions[j].tolist(), "normal": t.normals[j].tolist(),
            "covariance": _matrix_or_none(result.covariance[j]), "views": int(result.views[j]),
            "sigma_max": _finite_or_none(result.sigma_max[j]),
            "criterion": _finite_or_none(result.target_criterion[j]),
        })
    sig = result.sigma_max[result.observable]
    report = {
        "camnet": core.__version__, "command": command, "method": "accuracy",
        "job": job.raw, "job_file": str(job.path),
        "settings": {"max_incidence": job.model.max_incidence, "noise": job.model.noise.to_json(),
                     "propagation": job.model.propagation, "criterion": job.model.criterion},
        "criterion": {"name": result.criterion, "value": _finite_or_none(result.value),
                      "unobservable": result.unobservable},
        "summary": {"targets": len(t), "sigma_max_worst": _finite_or_none(sig.max()) if len(sig) else None,
                    "sigma_max_median": _finite_or_none(np.median(sig)) if len(sig) else None,
                    "views_min": int(result.views.min()), "views_max": int(result.views.max()),
                    "seen_by_fewer_than_2": int((result.views < 2).sum())},
        "cameras": camera_entries(job, cameras),
        "targets": target_rows,
        "ellipsoids": {"k": ell.k, "exaggeration": ell.exaggeration, "target_index": ell.target_index.tolist(),
                       "semi_axes": ell.semi_axes.tolist(), "axes": ell.axes.tolist()},
    }
    if extra:
        report.update(extra)
    return report


class OutputFolder:
    """Collects files in a temporary sibling folder; :meth:`commit` moves them into ``out``.

    Use as a context manager: leaving with an exception removes the temporary folder and leaves ``out``
    untouched.
    """

    def __init__(self, out):
        self.out = Path(out)
        if self.out.exists() and not self.out.is_dir():
            from core.errors import InputError
            raise InputError(f"--out {self.out}: exists and is not a folder")
        parent = self.out.resolve().parent
        if not parent.is_dir():
            from core.errors import InputError
            raise InputError(f"--out {self.out}: its parent folder {parent} does not exist")
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.", suffix=".tmp", dir=parent))
        self._order: list[str] = []

    def path(self, name: str) -> Path:
        self._order.append(name)
        return self.tmp / name

    def write_json(self, name: str, data) -> None:
        with open(self.path(name), "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1, allow_nan=False)
            fh.write("\n")

    def commit(self) -> None:
        self.out.mkdir(exist_ok=True)
        names = [n for n in dict.fromkeys(self._order) if n != "report.json"]
        if "report.json" in self._order:
            names.append("report.json")  # last: its presence means the rest is there
        for name in names:
            os.replace(self.tmp / name, self.out / name)
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
        else:
            shutil.rmtree(self.tmp, ignore_errors=True)
        return False


def write_cameras_csv(path, rows) -> None:
    import csv
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["name", "x", "y", "z", "r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33",
                    "focal_px", "cx", "cy", "width", "height"])
        for r in rows:
            w.writerow([r["name"], *map(repr, r["location"]), *(repr(v) for row in r["rotation"] for v in row),
                        repr(r["focal_px"]), *map(repr, r["principal_point"]), *r["resolution"]])
