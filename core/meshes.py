"""Polygon meshes as arrays, targets on them, and OBJ/PLY files.

A mesh is ``vertices`` (V, 3) and polygons as a flat corner list ``loops`` with ``starts`` (F,) and ``sizes``
(F,) — Blender's layout, so that targets computed here and by the add-on follow the same rules:

* face targets: the polygon's centre is the mean of its vertices (Blender's ``MeshPolygon.center``), its
  normal the normalised vector area (Newell's method, exact for non-planar polygons too);
* vertex targets: the vertex normal is the corner-angle-weighted sum of the adjacent polygons' normals
  (Blender's rule since 2.90).

A mesh may also hold loose edges (OBJ ``l`` polylines, a PLY ``edge`` element): ``edges()`` (E, 2), for rails.

The OBJ and PLY readers are written here because the library that would read them (trimesh) triangulates
polygons on load, which would move face centres away from Blender's, and is not available inside Blender.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .targets import Targets

SOURCES = ("vertices", "faces")


@dataclass(frozen=True)
class Mesh:
    vertices: np.ndarray   # (V, 3) float
    loops: np.ndarray      # (L,) vertex index of every polygon corner
    starts: np.ndarray     # (F,) first corner of each polygon
    sizes: np.ndarray      # (F,) corners per polygon (≥ 3)
    lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))  # (E, 2) edge elements

    @classmethod
    def from_polygons(cls, vertices, polygons, source: str = "mesh", edges=()) -> "Mesh":
        v = np.asarray(vertices, dtype=float).reshape(-1, 3)
        if len(v) == 0:
            raise InputError(f"{source}: the mesh has no vertices")
        if not np.isfinite(v).all():
            raise InputError(f"{source}: a vertex coordinate is not a finite number")
        sizes = np.array([len(p) for p in polygons], dtype=np.int64)
        if (sizes < 3).any():
            raise InputError(f"{source}: polygon {int(np.argmax(sizes < 3)) + 1} has fewer than 3 corners")
        loops = np.concatenate([np.asarray(p, dtype=np.int64) for p in polygons]) if len(polygons) else \
            np.zeros(0, dtype=np.int64)
        if len(loops) and (loops.min() < 0 or loops.max() >= len(v)):
            raise InputError(f"{source}: a polygon refers to a vertex that does not exist")
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if len(sizes) else sizes
        lines = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        if len(lines) and (lines.min() < 0 or lines.max() >= len(v)):
            raise InputError(f"{source}: an edge (line) refers to a vertex that does not exist")
        return cls(v, loops, starts, sizes, lines)

    def transformed(self, matrix4) -> "Mesh":
        m = np.asarray(matrix4, dtype=float)
        return Mesh(self.vertices @ m[:3, :3].T + m[:3, 3], self.loops, self.starts, self.sizes, self.lines)

    def edges(self) -> np.ndarray:
        """The mesh's edge elements (E, 2) vertex indices — OBJ ``l`` polylines split into their segments, a PLY
        ``edge`` element — not the sides of its polygons; empty when the file has none."""
        return self.lines

    def triangles(self) -> np.ndarray:
        """Fan triangulation (F', 3) vertex indices, for ray casting."""
        if len(self.sizes) == 0:
            return np.zeros((0, 3), dtype=np.int64)
        n_tri = self.sizes - 2
        poly = np.repeat(np.arange(len(self.sizes)), n_tri)
        k = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)  # 0..n-3 within polygon
        first = self.loops[self.starts[poly]]
        return np.stack([first, self.loops[self.starts[poly] + k + 1], self.loops[self.starts[poly] + k + 2]], axis=1)

    def polygon_centres_normals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centres (F, 3), unit normals (F, 3) and areas (F,) of the polygons."""
        poly = np.repeat(np.arange(len(self.sizes)), self.sizes)
        centres = np.zeros((len(self.sizes), 3))
        np.add.at(centres, poly, self.vertices[self.loops])
        centres /= self.sizes[:, None]
        tri = self.triangles()
        cross = np.cross(self.vertices[tri[:, 1]] - self.vertices[tri[:, 0]],
                         self.vertices[tri[:, 2]] - self.vertices[tri[:, 0]])
        area_vec = np.zeros((len(self.sizes), 3))
        np.add.at(area_vec, np.repeat(np.arange(len(self.sizes)), self.sizes - 2), cross)
        length = np.linalg.norm(area_vec, axis=1)
        normals = np.divide(area_vec, length[:, None], out=np.zeros_like(area_vec), where=length[:, None] > 0)
        return centres, normals, 0.5 * length

    def vertex_normals(self) -> np.ndarray:
        """Corner-angle-weighted vertex normals (V, 3); zero for vertices in no polygon."""
        _, pn, _ = self.polygon_centres_normals()
        poly = np.repeat(np.arange(len(self.sizes)), self.sizes)
        idx = np.arange(len(self.loops))
        local = idx - self.starts[poly]
        nxt = self.starts[poly] + (local + 1) % self.sizes[poly]
        prv = self.starts[poly] + (local - 1) % self.sizes[poly]
        p = self.vertices[self.loops]
        e1 = self.vertices[self.loops[nxt]] - p
        e2 = self.vertices[self.loops[prv]] - p
        n1 = np.linalg.norm(e1, axis=1)
        n2 = np.linalg.norm(e2, axis=1)
        ok = (n1 > 0) & (n2 > 0)
        cosang = np.einsum("ij,ij->i", e1, e2) / np.where(ok, n1 * n2, 1.0)
        angle = np.where(ok, np.arccos(np.clip(cosang, -1.0, 1.0)), 0.0)
        acc = np.zeros_like(self.vertices)
        np.add.at(acc, self.loops, angle[:, None] * pn[poly])
        length = np.linalg.norm(acc, axis=1)
        return np.divide(acc, length[:, None], out=np.zeros_like(acc), where=length[:, None] > 0)

    def targets(self, source: str = "vertices", selection=None, name: str = "mesh") -> Targets:
        """Targets on the mesh: every vertex (or the vertices in ``selection``), or every polygon centre."""
        if source not in SOURCES:
            raise InputError(f"{name}: target source must be one of {', '.join(SOURCES)}, got {source!r}")
        if source == "faces":
            if len(self.sizes) == 0:
                raise InputError(f"{name}: the mesh has no faces to put targets on")
            c, n, area = self.polygon_centres_normals()
            keep = area > 0
            return Targets.from_arrays(c[keep], n[keep], source=name)
        normals = self.vertex_normals()
        idx = np.arange(len(self.vertices)) if selection is None else np.asarray(selection, dtype=np.int64)
        if len(idx) == 0:
            raise InputError(f"{name}: no vertices selected for targets")
        loose = np.linalg.norm(normals[idx], axis=1) == 0
        if loose.all():
            raise InputError(f"{name}: no vertex is part of a face, so none has a normal")
        idx = idx[~loose]
        return Targets.from_arrays(self.vertices[idx], normals[idx], source=name)


def read_obj(path) -> Mesh:
    """Vertices, polygons and polylines of a Wavefront OBJ (``v``, ``f`` and ``l`` records; negative indices
    allowed); a polyline ``l 1 2 3`` gives the edges (1, 2) and (2, 3)."""
    path = Path(path)
    verts, polys, edges = [], [], []
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for lineno, line in enumerate(fh, 1):
                parts = line.split()
                if not parts:
                    continue
                if parts[0] == "v":
                    try:
                        verts.append([float(t) for t in parts[1:4]])
                    except ValueError:
                        raise InputError(f"OBJ {path}: line {lineno}: vertex coordinates are not numbers") from None
                    if len(verts[-1]) != 3:
                        raise InputError(f"OBJ {path}: line {lineno}: a vertex needs three coordinates")
                elif parts[0] == "f":
                    try:
                        idx = [int(t.split("/")[0]) for t in parts[1:]]
                    except ValueError:
                        raise InputError(f"OBJ {path}: line {lineno}: face indices are not whole numbers") from None
                    polys.append([i - 1 if i > 0 else len(verts) + i for i in idx])
                elif parts[0] == "l":
                    try:
                        idx = [int(t.split("/")[0]) for t in parts[1:]]
                    except ValueError:
                        raise InputError(f"OBJ {path}: line {lineno}: polyline indices are not whole numbers") from None
                    if len(idx) < 2:
                        raise InputError(f"OBJ {path}: line {lineno}: a polyline (l) needs at least two vertices")
                    idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                    edges += zip(idx[:-1], idx[1:])
    except FileNotFoundError:
        raise InputError(f"OBJ {path}: file not found") from None
    except OSError as exc:
        raise InputError(f"OBJ {path}: cannot be read ({exc})") from None
    return Mesh.from_polygons(verts, polys, source=f"OBJ {path}", edges=edges)


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path) -> Mesh:
    """Vertices (x, y, z), faces (vertex_indices) and edges (vertex1, vertex2) of a PLY file, ASCII or binary."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"PLY {path}: file not found") from None
    except OSError as exc:
        raise InputError(f"PLY {path}: cannot be read ({exc})") from None
    what = f"PLY {path}"
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise InputError(f"{what}: not a PLY file (no 'ply' magic or no end_header)")
    header = data[:end].decode("ascii", errors="replace").splitlines()
    body = data[data.index(b"\n", end) + 1:]
    fmt, elements = None, []
    for line in header:
        t = line.split()
        if not t:
            continue
        if t[0] == "format":
            fmt = t[1]
        elif t[0] == "element":
            elements.append({"name": t[1], "count": int(t[2]), "props": []})
        elif t[0] == "property" and elements:
            elements[-1]["props"].append(t[1:])
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"{what}: unsupported format {fmt!r}")
    verts, faces, edges = None, [], np.zeros((0, 2), dtype=np.int64)
    if fmt == "ascii":
        tokens = body.decode("ascii", errors="replace").split()
        pos = 0
        for el in elements:
            rows = []
            for _ in range(el["count"]):
                row = []
                for prop in el["props"]:
                    if prop[0] == "list":
                        n = int(tokens[pos])
                        row.append([float(x) for x in tokens[pos + 1:pos + 1 + n]])
                        pos += 1 + n
                    else:
                        row.append(float(tokens[pos]))
                        pos += 1
                rows.append(row)
            if el["name"] == "vertex":
                names = [p[-1] for p in el["props"]]
                verts = np.array([[r[names.index(k)] for k in "xyz"] for r in rows])
            elif el["name"] == "face":
                faces = [[int(i) for i in r[0]] for r in rows]
            elif el["name"] == "edge":
                names = [p[-1] for p in el["props"]]
                edges = _ply_edges(what, names, lambda k: [r[names.index(k)] for r in rows])
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        pos = 0
        for el in elements:
            if all(p[0] != "list" for p in el["props"]):
                dt = np.dtype([(p[1], order + _PLY_TYPES[p[0]]) for p in el["props"]])
                arr = np.frombuffer(body, dtype=dt, count=el["count"], offset=pos)
                pos += dt.itemsize * el["count"]
                if el["name"] == "vertex":
                    verts = np.stack([arr[k].astype(float) for k in "xyz"], axis=1)
                elif el["name"] == "edge":
                    edges = _ply_edges(what, arr.dtype.names, lambda k: arr[k])
            else:
                if len(el["props"]) != 1:
                    raise InputError(f"{what}: element {el['name']} mixes lists and scalars (unsupported)")
                _, count_t, item_t, _ = el["props"][0]
                ct, it = np.dtype(order + _PLY_TYPES[count_t]), np.dtype(order + _PLY_TYPES[item_t])
                rows = []
                for _ in range(el["count"]):
                    n = int(np.frombuffer(body, ct, 1, pos)[0])
                    pos += ct.itemsize
                    rows.append(np.frombuffer(body, it, n, pos).astype(np.int64))
                    pos += it.itemsize * n
                if el["name"] == "face":
                    faces = rows
    if verts is None:
        raise InputError(f"{what}: no vertex element")
    return Mesh.from_polygons(verts, faces, source=what, edges=edges)


def _ply_edges(what, names, column) -> np.ndarray:
    """(E, 2) from a PLY edge element's vertex1 and vertex2 properties."""
    if "vertex1" not in names or "vertex2" not in names:
        raise InputError(f"{what}: the edge element needs properties vertex1 and vertex2")
    e = np.stack([np.asarray(column(k), dtype=float) for k in ("vertex1", "vertex2")], axis=1)
    if (e != np.round(e)).any():
        raise InputError(f"{what}: edge vertex indices are not whole numbers")
    return e.astype(np.int64)


def read_mesh(path) -> Mesh:
    suffix = Path(path).suffix.lower()
    if suffix == ".obj":
        return read_obj(path)
    if suffix == ".ply":
        return read_ply(path)
    raise InputError(f"mesh file {path}: unsupported type {suffix or '(none)'} (use .obj or .ply)")
