"""JSON job → validated core objects.  Every user mistake is caught here and named (InputError)."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.accuracy import AccuracyModel
from core.camera import Intrinsics, look_at_rotation
from core.errors import InputError
from core.noise import NoiseModel
from core.placement import ViewingSphere
from core.problems import AccuracyProblem
from core.targets import Targets

METHODS = ("accuracy", "detectability", "stereo")
TOP_KEYS = {"method", "targets", "camera", "template_camera", "cameras", "sphere", "count", "max_incidence", "noise",
            "propagation", "criterion", "optimiser", "ellipsoids", "name"}
TARGET_KEYS = {"csv", "mesh", "objects", "collection", "source"}
NEEDS_BLENDER = ("needs a Blender scene: run it with "
                 "blender -b SCENE.blend --python batch/run.py -- COMMAND JOB.json --out DIR")
CAMERA_KEYS = {"lens", "sensor_width", "sensor_height", "sensor_fit", "resolution", "shift_x", "shift_y"}
SPHERE_KEYS = {"center", "radius", "alpha_min", "alpha_max", "axis"}
ELLIPSOID_KEYS = {"k", "exaggeration"}


@dataclass
class Job:
    path: Path
    raw: dict
    targets: Targets
    intrinsics: Intrinsics
    model: AccuracyModel
    sphere: ViewingSphere | None
    count: int | None
    cameras: list[dict] = field(default_factory=list)   # evaluate: [{name, rotation, center}]
    optimiser: dict = field(default_factory=dict)
    ellipsoid_k: float = 1.0
    ellipsoid_exaggeration: float | None = None

    def problem(self) -> AccuracyProblem:
        if self.sphere is None:
            raise InputError(f"job {self.path}: optimise needs a \"sphere\" (the search space)")
        if self.count is None:
            raise InputError(f"job {self.path}: optimise needs \"count\", the number of cameras")
        return AccuracyProblem(self.model, self.sphere, self.count, self.intrinsics)


def _number(value, what: str, integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{what} must be a finite number, got {json.dumps(value)}")
    if integer and not float(value).is_integer():
        raise InputError(f"{what} must be a whole number, got {json.dumps(value)}")
    return int(value) if integer else float(value)


def _vector(value, what: str, n: int = 3) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InputError(f"{what} must be a list of {n} numbers, got {json.dumps(value)}")
    return np.array([_number(v, f"{what}[{i}]") for i, v in enumerate(value)])


def _check_keys(d, allowed, what: str):
    if not isinstance(d, dict):
        raise InputError(f"{what} must be a JSON object, got {json.dumps(d)}")
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise InputError(f"{what}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                         f"(allowed: {', '.join(sorted(allowed))})")


def load_json(path) -> dict:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"job file {path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"job file {path}: cannot be read ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"job file {path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    if not isinstance(data, dict):
        raise InputError(f"job file {path}: must hold a JSON object")
    return data


def parse_intrinsics(d: dict) -> Intrinsics:
    _check_keys(d, CAMERA_KEYS, "job \"camera\"")
    kw = {}
    for key in ("lens", "sensor_width", "sensor_height", "shift_x", "shift_y"):
        if key in d:
            kw[key] = _number(d[key], f"camera {key}")
    if "sensor_fit" in d:
        kw["sensor_fit"] = d["sensor_fit"]
    if "resolution" in d:
        r = d["resolution"]
        if not isinstance(r, (list, tuple)) or len(r) != 2:
            raise InputError(f"camera resolution must be [W, H], got {json.dumps(r)}")
        kw["resolution"] = tuple(_number(v, "camera resolution", integer=True) for v in r)
    return Intrinsics(**kw)


def parse_noise(value) -> NoiseModel:
    if isinstance(value, str):
        if value == "constant":
            raise InputError("noise \"constant\" needs its σ₀: write {\"constant\": 0.05} (pixels)")
        return NoiseModel(value)
    if isinstance(value, dict) and set(value) == {"constant"}:
        return NoiseModel("constant", _number(value["constant"], "noise constant σ₀"))
    raise InputError(f"noise must be \"anisotropic\", \"isotropic\" or {{\"constant\": σ₀}}, got {json.dumps(value)}")


def parse_sphere(d: dict, targets: Targets) -> ViewingSphere:
    _check_keys(d, SPHERE_KEYS, "job \"sphere\"")
    if "radius" not in d:
        raise InputError("sphere radius is missing")
    center = _vector(d["center"], "sphere center") if d.get("center", "auto") != "auto" else targets.centroid
    kw = dict(center=tuple(center), radius=_number(d["radius"], "sphere radius"))
    for key in ("alpha_min", "alpha_max"):
        if key in d:
            kw[key] = _number(d[key], f"sphere {key}")
    if "axis" in d:
        kw["axis"] = tuple(_vector(d["axis"], "sphere axis"))
    return ViewingSphere(**kw)


def parse_cameras(items, sphere: ViewingSphere | None) -> list[dict]:
    """Evaluate's network: [{location, look_at} | {location, rotation} | {alpha, beta}], optional name."""
    if not isinstance(items, list) or not items:
        raise InputError("job \"cameras\" must be a non-empty list of cameras")
    out = []
    for i, cam in enumerate(items):
        what = f"cameras[{i}]"
        _check_keys(cam, {"name", "location", "look_at", "rotation", "alpha", "beta"}, what)
        name = str(cam.get("name", f"Camera.{i + 1:03d}"))
        if "alpha" in cam or "beta" in cam:
            if sphere is None:
                raise InputError(f"{what}: alpha/beta need a \"sphere\" in the job")
            rot, c = sphere.poses(_number(cam.get("alpha"), f"{what} alpha"), _number(cam.get("beta"), f"{what} beta"))
        elif "location" in cam and "look_at" in cam:
            c = _vector(cam["location"], f"{what} location")
            o = _vector(cam["look_at"], f"{what} look_at")
            if np.linalg.norm(o - c) < 1e-12:
                raise InputError(f"{what}: look_at is the camera's own location")
            rot = look_at_rotation(c, o)
        elif "location" in cam and "rotation" in cam:
            c = _vector(cam["location"], f"{what} location")
            r = cam["rotation"]
            if not isinstance(r, list) or len(r) != 3:
                raise InputError(f"{what} rotation must be 3 rows of 3 numbers (world-to-camera)")
            rot = np.array([_vector(row, f"{what} rotation row") for row in r])
            if np.abs(rot @ rot.T - np.eye(3)).max() > 1e-6 or np.linalg.det(rot) < 0:
                raise InputError(f"{what} rotation is not a proper rotation matrix")
        else:
            raise InputError(f"{what}: give location and look_at, location and rotation, or alpha and beta")
        out.append({"name": name, "rotation": np.asarray(rot, dtype=float), "center": np.asarray(c, dtype=float)})
    return out


def parse_targets(spec, base: Path, scene=None) -> Targets:
    """``{"csv": F}``, ``{"mesh": F.obj|F.ply, "source": ...}``, or scene objects/collection (in Blender)."""
    _check_keys(spec, TARGET_KEYS, "job \"targets\"")
    given = [k for k in ("csv", "mesh", "objects", "collection") if k in spec]
    if len(given) != 1:
        raise InputError("job \"targets\" needs exactly one of \"csv\" (x,y,z,nx,ny,nz), \"mesh\" (an OBJ or PLY "
                         "file), \"objects\" or \"collection\" (in a Blender scene)")
    kind = given[0]
    if kind in ("csv", "mesh") and not isinstance(spec[kind], str):
        raise InputError(f"job targets {kind} must be a file path, got {json.dumps(spec[kind])}")
    if kind == "csv":
        if "source" in spec:
            raise InputError("job targets: \"source\" applies to meshes and objects, not to a CSV")
        return Targets.from_csv(base / spec["csv"])
    source = spec.get("source", "vertices")
    if kind == "mesh":
        from core.meshes import read_mesh

        if not isinstance(source, str):
            raise InputError("job targets from a mesh file: source must be \"vertices\" or \"faces\"")
        return read_mesh(base / spec["mesh"]).targets(source, name=f"mesh {spec['mesh']}")
    if scene is None:
        raise InputError(f"job targets from {kind} {NEEDS_BLENDER}")
    return scene.targets(spec)


def load_job(path, require: str | None = None, scene=None) -> Job:
    """Read and validate a job file; ``require`` is "evaluate" or "optimise" (which keys must be there).

    ``scene`` resolves keys that name Blender objects (targets objects/collection, template_camera, cameras
    collection); batch/run.py passes one built on the add-on's scene_io.  Without it such keys are an error.
    """
    path = Path(path)
    return load_job_dict(load_json(path), path, require, scene)


def load_job_dict(raw: dict, path: Path, require: str | None = None, scene=None) -> Job:
    """Validate a job given as a dict; relative file paths are relative to ``path``'s folder."""
    path = Path(path)
    _check_keys(raw, TOP_KEYS, f"job file {path}")
    method = raw.get("method", "accuracy")
    if method != "accuracy":
        raise InputError(f"job method must be one of {', '.join(METHODS)}, got {json.dumps(method)}"
                         if method not in METHODS else f"job method {method!r} is not an accuracy job")
    tspec = raw.get("targets")
    if tspec is None:
        raise InputError(f"job file {path}: \"targets\" is missing")
    targets = parse_targets(tspec, path.parent, scene)
    if "template_camera" in raw:
        if "camera" in raw:
            raise InputError("job: give either \"camera\" (intrinsics) or \"template_camera\", not both")
        if scene is None:
            raise InputError(f"job template_camera {NEEDS_BLENDER}")
        intrinsics = scene.intrinsics(raw["template_camera"])
    else:
        intrinsics = parse_intrinsics(raw.get("camera", {}))

    model = AccuracyModel(
        targets,
        max_incidence=_number(raw.get("max_incidence", 80.0), "max_incidence"),
        noise=parse_noise(raw.get("noise", "anisotropic")),
        propagation=raw.get("propagation", "gauss-markov"),
        criterion=raw.get("criterion", "max_variance"),
    )
    sphere = parse_sphere(raw["sphere"], targets) if "sphere" in raw else None
    count = None
    if "count" in raw:
        count = _number(raw["count"], "count", integer=True)
        if count < 1:
            raise InputError(f"count (number of cameras) must be at least 1, got {count}")
    cameras = []
    if isinstance(raw.get("cameras"), dict):
        _check_keys(raw["cameras"], {"collection", "objects"}, "job \"cameras\"")
        if scene is None:
            raise InputError(f"job cameras from a collection or objects {NEEDS_BLENDER}")
        cameras = scene.cameras(raw["cameras"])
    elif "cameras" in raw:
        cameras = parse_cameras(raw["cameras"], sphere)
    opt = raw.get("optimiser", {})
    if not isinstance(opt, dict):
        raise InputError(f"job \"optimiser\" must be a JSON object, got {json.dumps(opt)}")
    ell = raw.get("ellipsoids", {})
    _check_keys(ell, ELLIPSOID_KEYS, "job \"ellipsoids\"")
    k = _number(ell.get("k", 1.0), "ellipsoids k")
    if k <= 0:
        raise InputError(f"ellipsoids k must be positive, got {k}")
    exag = ell.get("exaggeration", "auto")
    exag = None if exag == "auto" else _number(exag, "ellipsoids exaggeration")
    if exag is not None and exag <= 0:
        raise InputError(f"ellipsoids exaggeration must be positive or \"auto\", got {exag}")
    job = Job(path, raw, targets, intrinsics, model, sphere, count, cameras, opt, k, exag)
    if require == "evaluate" and not cameras:
        raise InputError(f"job file {path}: evaluate needs \"cameras\", the network to judge")
    if require == "optimise":
        job.problem()
    return job
