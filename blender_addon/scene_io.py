"""The one place that translates between Blender and camnet's core.

Blender scene → core types (targets, intrinsics, camera networks, the model and the viewing sphere), and core
results → Blender data (a result collection holding cameras and ellipsoids, with the numbers stored on it).
Nothing here draws UI or runs an optimiser: the operators do that, and batch mode inside Blender (``blender -b
scene.blend --python batch/run.py``) calls these same functions, so the panel and ``blender -b`` cannot
disagree.

Conventions
-----------
* Every user mistake raises :class:`core.errors.InputError` whose message starts with the section of the panel
  it belongs to ("Targets: ...", "Cameras: ...") and names the object or value at fault.
* Targets are the mesh data as stored (modifiers are not applied), with the object's world transform applied
  to positions and its inverse transpose to normals.  Intrinsics use the scene's render resolution
  ``resolution_x`` x ``resolution_y`` (the sensor's pixel count; the preview percentage is ignored).
* A result is a collection flagged ``camnet_result.is_result`` that lists (by pointer, so renames do not
  matter) every object and datablock camnet created for it.  Replacing or clearing a result removes exactly
  those; a user object found inside the collection is only unlinked from it (and kept in the scene).
* The numbers of a result are double-precision ID properties in ``collection["camnet"]`` (``bpy.props``
  floats are single precision), so a saved .blend keeps them exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import bpy
import numpy as np
from mathutils import Matrix

from . import core
from .core.camera import blender_rotation_to_world_to_camera, world_to_camera_to_blender_rotation
from .core.errors import InputError

RESULT_NAME = "camnet result"
NUMBERS_KEY = "camnet"          # collection[NUMBERS_KEY]: the result's numbers (ID properties, doubles)
COLOUR_BINS = 16                # materials of the sigma colour scale
SPHERE_SEGMENTS, SPHERE_RINGS = 16, 8
# blue (best) → cyan → green → yellow → red (worst), linear RGB
COLOUR_STOPS = ((0.0, (0.02, 0.10, 0.85)), (0.25, (0.00, 0.55, 0.80)), (0.5, (0.10, 0.70, 0.10)),
                (0.75, (0.95, 0.75, 0.00)), (1.0, (0.85, 0.05, 0.02)))


# ------------------------------------------------------------------------------------------- settings
@dataclass
class Settings:
    """Everything a run needs, as plain values (objects and collections by name).

    The add-on's property group (``scene.camnet``) mirrors these fields one to one, and an operator's keyword
    arguments override them for one call; batch mode can build one from a job.
    """

    # targets
    target_source: str = "SELECTED"          # SELECTED | COLLECTION
    target_collection: str = ""
    target_points: str = "VERTICES"          # VERTICES | FACES | VERTEX_GROUP
    vertex_group: str = ""
    # cameras
    count: int = 4
    intrinsics_source: str = "TEMPLATE"      # TEMPLATE | CUSTOM
    template_camera: str = ""
    lens: float = 35.0
    sensor_width: float = 36.0
    sensor_height: float = 24.0
    sensor_fit: str = "AUTO"
    shift_x: float = 0.0
    shift_y: float = 0.0
    resolution_x: int = 1920
    resolution_y: int = 1080
    camera_source: str = "SELECTED"          # Evaluate's network: SELECTED | COLLECTION
    camera_collection: str = ""
    # viewing sphere
    center_source: str = "AUTO"              # AUTO | OBJECT
    center_object: str = ""
    radius: float = 2.0
    alpha_min: float = 0.0
    alpha_max: float = 80.0
    # model
    max_incidence: float = 80.0
    noise: str = "anisotropic"               # anisotropic | isotropic | constant
    sigma0: float = 0.1
    propagation: str = "gauss-markov"
    criterion: str = "max_variance"
    # optimiser
    optimiser: str = "de-minimax"
    seed: int = 0
    max_evaluations: int = 0                 # 0: the optimiser's own default
    max_seconds: float = 0.0                 # 0: no time limit
    # ellipsoids
    ellipsoid_k: float = 1.0
    exaggeration_auto: bool = True
    exaggeration: float = 1000.0

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


@dataclass
class OptimiseInputs:
    targets: core.Targets
    target_objects: list
    intrinsics: core.Intrinsics
    template: object | None              # the template camera object (None for typed-in intrinsics)
    model: core.AccuracyModel
    sphere: core.ViewingSphere
    problem: core.AccuracyProblem


@dataclass
class EvaluateInputs:
    targets: core.Targets
    target_objects: list
    model: core.AccuracyModel
    cameras: list                        # the user's camera objects
    rotation: np.ndarray                 # (M, 3, 3) world-to-camera rows
    center: np.ndarray                   # (M, 3)
    intrinsics: list                     # one core.Intrinsics per camera


@dataclass
class PlacedCamera:
    name: str
    rotation: np.ndarray
    center: np.ndarray
    alpha: float | None = None
    beta: float | None = None


@dataclass
class Run:
    """What write_result needs besides the core result."""

    command: str                          # "optimise" | "evaluate"
    settings: Settings
    targets: core.Targets
    model: core.AccuracyModel
    result: core.NetworkResult
    intrinsics: core.Intrinsics | None = None      # optimise: of the placed cameras
    template: object | None = None
    cameras: list = field(default_factory=list)    # optimise: [PlacedCamera]
    user_cameras: list = field(default_factory=list)  # evaluate: the judged camera objects
    sphere: core.ViewingSphere | None = None
    record: dict = field(default_factory=dict)     # optimiser record
    target_objects: list = field(default_factory=list)


# ------------------------------------------------------------------------------------------- results (lookup)
def result_collections(scene) -> list:
    """The camnet result collections linked (anywhere) under ``scene``'s collection tree."""
    return [c for c in scene.collection.children_recursive if c.camnet_result.is_result]


def current_result(scene):
    results = result_collections(scene)
    return results[0] if results else None


def result_objects(scene) -> set:
    """Objects camnet created for the scene's results (never targets, never a user's network)."""
    owned = set()
    for coll in result_collections(scene):
        owned.update(ref.object for ref in coll.camnet_result.objects if ref.object is not None)
    return owned


# ------------------------------------------------------------------------------------------- targets
def selected_objects(view_layer) -> list:
    # (a just-removed object can show up as None until the view layer resyncs)
    return [o for o in view_layer.objects if o is not None and o.select_get(view_layer=view_layer)]


def _collection(name: str, what: str):
    if not name:
        raise InputError(f"{what}: choose a collection")
    coll = bpy.data.collections.get(name)
    if coll is None:
        raise InputError(f"{what}: there is no collection named '{name}'")
    return coll


def gather_objects(scene, view_layer, settings: Settings, with_cameras: bool = False) -> tuple[list, list]:
    """(target meshes, cameras) chosen by the settings; camnet's own result objects are left out.

    Selected objects must all be meshes (or, when ``with_cameras`` — Evaluate with selected cameras — cameras);
    a collection contributes its meshes (and cameras) and ignores other kinds of object.
    """
    own = result_objects(scene)
    cameras_selected = with_cameras and settings.camera_source == "SELECTED"
    if settings.target_source == "COLLECTION":
        coll = _collection(settings.target_collection, "Targets")
        meshes = [o for o in coll.all_objects if o.type == "MESH" and o not in own]
        if not meshes:
            raise InputError(f"Targets: collection '{coll.name}' holds no mesh object")
        cameras = [o for o in selected_objects(view_layer) if o.type == "CAMERA"] if cameras_selected else []
    elif settings.target_source == "SELECTED":
        meshes, cameras = [], []
        for obj in selected_objects(view_layer):
            if obj.type == "CAMERA" and cameras_selected:
                cameras.append(obj)          # camnet's own placed cameras may be judged too
            elif obj in own:
                continue
            elif obj.type == "MESH":
                meshes.append(obj)
            else:
                hint = "" if not with_cameras else " or camera"
                raise InputError(f"Targets: selected object '{obj.name}' is a {obj.type.lower()}, not a mesh{hint}; "
                                 "deselect it, or take the targets from a collection")
        if not meshes:
            raise InputError("Targets: no mesh selected; select the target meshes (or take them from a collection)")
    else:
        raise InputError(f"Targets: target_source must be SELECTED or COLLECTION, got {settings.target_source!r}")
    if with_cameras and settings.camera_source == "COLLECTION":
        coll = _collection(settings.camera_collection, "Evaluate cameras")
        cameras = [o for o in coll.all_objects if o.type == "CAMERA"]
        if not cameras:
            raise InputError(f"Evaluate cameras: collection '{coll.name}' holds no camera")
    elif with_cameras and settings.camera_source != "SELECTED":
        raise InputError(f"Evaluate cameras: camera_source must be SELECTED or COLLECTION, got {settings.camera_source!r}")
    return meshes, cameras


def _group_mask(obj, name: str) -> np.ndarray:
    group = obj.vertex_groups.get(name)
    if group is None:
        raise InputError(f"Targets: mesh '{obj.name}' has no vertex group '{name}'")
    gi = group.index
    mask = np.zeros(len(obj.data.vertices), dtype=bool)
    for v in obj.data.vertices:
        for g in v.groups:
            if g.group == gi and g.weight > 0.0:
                mask[v.index] = True
                break
    if not mask.any():
        raise InputError(f"Targets: vertex group '{name}' of mesh '{obj.name}' holds no vertices (weight > 0)")
    return mask


def _check_points(settings: Settings) -> None:
    if settings.target_points not in ("VERTICES", "FACES", "VERTEX_GROUP"):
        raise InputError(f"Targets: target_points must be VERTICES, FACES or VERTEX_GROUP, got {settings.target_points!r}")
    if settings.target_points == "VERTEX_GROUP" and not settings.vertex_group:
        raise InputError("Targets: choose the vertex group that holds the targets")


def _local_points(obj, settings: Settings) -> tuple[np.ndarray, np.ndarray, str]:
    """Positions and normals (object space) of the targets on one mesh, and what they are ("vertex"/"face")."""
    mesh = obj.data
    if settings.target_points == "FACES":
        n = len(mesh.polygons)
        if n == 0:
            raise InputError(f"Targets: mesh '{obj.name}' has no faces (targets on face centres need faces)")
        p, nn = np.empty(3 * n), np.empty(3 * n)
        mesh.polygons.foreach_get("center", p)
        mesh.polygons.foreach_get("normal", nn)
        return p.reshape(n, 3), nn.reshape(n, 3), "face"
    n = len(mesh.vertices)
    if n == 0:
        raise InputError(f"Targets: mesh '{obj.name}' has no vertices")
    p, nn = np.empty(3 * n), np.empty(3 * n)
    mesh.vertices.foreach_get("co", p)
    mesh.vertices.foreach_get("normal", nn)
    p, nn = p.reshape(n, 3), nn.reshape(n, 3)
    if settings.target_points == "VERTEX_GROUP":
        mask = _group_mask(obj, settings.vertex_group)
        return p[mask], nn[mask], "vertex"
    return p, nn, "vertex"


def targets_from_objects(objects, settings: Settings) -> core.Targets:
    """World-space targets on the meshes: every vertex, every face centre, or a vertex group's vertices."""
    _check_points(settings)
    positions, normals = [], []
    for obj in objects:
        p, n, kind = _local_points(obj, settings)
        m = np.array(obj.matrix_world, dtype=float)
        lin = m[:3, :3]
        if abs(np.linalg.det(lin)) < 1e-30:
            raise InputError(f"Targets: mesh '{obj.name}' has a zero scale; its normals are undefined")
        p_world = p @ lin.T + m[:3, 3]
        n_world = n @ np.linalg.inv(lin)          # (lin⁻ᵀ n) for every row: normals transform inversely
        length = np.linalg.norm(n_world, axis=1)
        zero = length <= 1e-12
        if zero.any():
            raise InputError(f"Targets: {kind} {int(np.argmax(zero))} of mesh '{obj.name}' has no normal "
                             "(a loose vertex or a degenerate face)")
        positions.append(p_world)
        normals.append(n_world / length[:, None])
    return core.Targets.from_arrays(np.concatenate(positions), np.concatenate(normals), source="Targets")


def count_targets(scene, view_layer, settings: Settings) -> tuple[int, int, int]:
    """(targets, meshes, selected cameras) the settings give, without building the targets (for the panel).

    Raises InputError as Optimise would, except that selected cameras are counted rather than refused
    (Evaluate judges them; the panel says that Optimise wants only meshes selected).
    """
    _check_points(settings)
    if settings.target_source == "SELECTED":
        meshes, cameras = gather_objects(scene, view_layer, replace(settings, camera_source="SELECTED"),
                                         with_cameras=True)
    else:
        meshes, cameras = gather_objects(scene, view_layer, settings)[0], []
    total = 0
    for obj in meshes:
        if settings.target_points == "FACES":
            n = len(obj.data.polygons)
            if n == 0:
                raise InputError(f"Targets: mesh '{obj.name}' has no faces")
        elif settings.target_points == "VERTICES":
            n = len(obj.data.vertices)
            if n == 0:
                raise InputError(f"Targets: mesh '{obj.name}' has no vertices")
        else:
            n = int(_group_mask(obj, settings.vertex_group).sum())
        total += n
    return total, len(meshes), len(cameras)


# ------------------------------------------------------------------------------------------- cameras
def render_resolution(scene) -> tuple[int, int]:
    r = scene.render
    if abs(r.pixel_aspect_x - r.pixel_aspect_y) > 1e-6 * max(r.pixel_aspect_x, r.pixel_aspect_y):
        raise InputError(f"Cameras: the scene's pixel aspect is {r.pixel_aspect_x:g}:{r.pixel_aspect_y:g}; "
                         "camnet models square pixels (set Output > Format > Aspect to 1:1)")
    return int(r.resolution_x), int(r.resolution_y)


def intrinsics_from_camera(obj, scene, what: str = "Cameras: camera") -> core.Intrinsics:
    """A Blender camera's lens, sensor, fit and shift with the scene's render resolution."""
    if obj.type != "CAMERA":
        raise InputError(f"{what} '{obj.name}' is a {obj.type.lower()}, not a camera")
    cam = obj.data
    if cam.type != "PERSP":
        raise InputError(f"{what} '{obj.name}' is {cam.type.lower()}; camnet models perspective (pinhole) cameras")
    return core.Intrinsics(lens=float(cam.lens), sensor_width=float(cam.sensor_width),
                           sensor_height=float(cam.sensor_height), sensor_fit=cam.sensor_fit,
                           resolution=render_resolution(scene), shift_x=float(cam.shift_x),
                           shift_y=float(cam.shift_y))


def intrinsics_from_settings(settings: Settings, scene) -> tuple[core.Intrinsics, object | None]:
    """(intrinsics, template camera object or None) for the cameras Optimise places."""
    if settings.intrinsics_source == "TEMPLATE":
        if not settings.template_camera:
            raise InputError("Cameras: choose a template camera (or type the intrinsics in)")
        obj = bpy.data.objects.get(settings.template_camera)
        if obj is None:
            raise InputError(f"Cameras: there is no object named '{settings.template_camera}' for the template camera")
        return intrinsics_from_camera(obj, scene, "Cameras: template"), obj
    if settings.intrinsics_source == "CUSTOM":
        return core.Intrinsics(lens=settings.lens, sensor_width=settings.sensor_width,
                               sensor_height=settings.sensor_height, sensor_fit=settings.sensor_fit,
                               resolution=(settings.resolution_x, settings.resolution_y),
                               shift_x=settings.shift_x, shift_y=settings.shift_y), None
    raise InputError(f"Cameras: intrinsics_source must be TEMPLATE or CUSTOM, got {settings.intrinsics_source!r}")


def camera_network(objects, scene) -> tuple[np.ndarray, np.ndarray, list]:
    """World-to-camera rotations (M, 3, 3), centres (M, 3) and intrinsics of Blender camera objects."""
    rotation, center, intrinsics = [], [], []
    for obj in objects:
        intrinsics.append(intrinsics_from_camera(obj, scene, "Evaluate cameras: camera"))
        m = np.array(obj.matrix_world, dtype=float)
        rotation.append(blender_rotation_to_world_to_camera(m[:3, :3]))
        center.append(m[:3, 3])
    return np.array(rotation).reshape(-1, 3, 3), np.array(center).reshape(-1, 3), intrinsics


def camera_matrix(rotation, center) -> Matrix:
    """The Blender matrix_world of a camera with world-to-camera ``rotation`` (rows) at ``center``."""
    m = np.eye(4)
    m[:3, :3] = world_to_camera_to_blender_rotation(rotation)
    m[:3, 3] = center
    return Matrix(m.tolist())


# ------------------------------------------------------------------------------------------- model and sphere
def model_from_settings(settings: Settings, targets: core.Targets) -> core.AccuracyModel:
    noise = core.NoiseModel(settings.noise, settings.sigma0 if settings.noise == "constant" else None)
    return core.AccuracyModel(targets, max_incidence=settings.max_incidence, noise=noise,
                              propagation=settings.propagation, criterion=settings.criterion)


def sphere_from_settings(settings: Settings, targets: core.Targets) -> core.ViewingSphere:
    if settings.center_source == "AUTO":
        center = targets.centroid
    elif settings.center_source == "OBJECT":
        if not settings.center_object:
            raise InputError("Viewing sphere: choose the object (an empty) that marks the centre, or use auto")
        obj = bpy.data.objects.get(settings.center_object)
        if obj is None:
            raise InputError(f"Viewing sphere: there is no object named '{settings.center_object}' for the centre")
        center = np.array(obj.matrix_world.translation, dtype=float)
    else:
        raise InputError(f"Viewing sphere: center_source must be AUTO or OBJECT, got {settings.center_source!r}")
    return core.ViewingSphere(center=tuple(float(v) for v in center), radius=settings.radius,
                              alpha_min=settings.alpha_min, alpha_max=settings.alpha_max)


def optimise_inputs(scene, view_layer, settings: Settings) -> OptimiseInputs:
    """Read and validate everything Optimise needs (raises InputError); the scene is not changed."""
    view_layer.update()  # matrix_world of objects moved by a script since the last depsgraph update
    meshes, _ = gather_objects(scene, view_layer, settings)
    targets = targets_from_objects(meshes, settings)
    intrinsics, template = intrinsics_from_settings(settings, scene)
    model = model_from_settings(settings, targets)
    sphere = sphere_from_settings(settings, targets)
    problem = core.AccuracyProblem(model, sphere, settings.count, intrinsics)
    problem.check_reachable()
    return OptimiseInputs(targets, meshes, intrinsics, template, model, sphere, problem)


def evaluate_inputs(scene, view_layer, settings: Settings) -> EvaluateInputs:
    """Read and validate the targets and the user's cameras for Evaluate (raises InputError)."""
    view_layer.update()
    meshes, cameras = gather_objects(scene, view_layer, settings, with_cameras=True)
    if not cameras:
        raise InputError("Evaluate cameras: no camera selected; select the cameras to judge "
                         "(or take them from a collection)")
    targets = targets_from_objects(meshes, settings)
    model = model_from_settings(settings, targets)
    rotation, center, intrinsics = camera_network(cameras, scene)
    return EvaluateInputs(targets, meshes, model, cameras, rotation, center, intrinsics)


def evaluate(inputs: EvaluateInputs) -> core.NetworkResult:
    result = inputs.model.evaluate_network(inputs.rotation, inputs.center, inputs.intrinsics)
    blind = [c.name for c, seen in zip(inputs.cameras, result.visible.any(axis=1)) if not seen]
    if blind:
        raise InputError(f"Evaluate cameras: camera{'s' if len(blind) > 1 else ''} {', '.join(repr(b) for b in blind)} "
                         f"see{'' if len(blind) > 1 else 's'} none of the {len(inputs.targets)} targets "
                         "(check where they look, their lens and clip, and the incidence limit)")
    return result


# ------------------------------------------------------------------------------------------- ellipsoid geometry
def typical_spacing(targets: core.Targets) -> float:
    """Median nearest-neighbour distance, as core's Targets.typical_spacing; without scipy, by mathutils."""
    try:
        return targets.typical_spacing()
    except ImportError:
        pass
    if len(targets) < 2:
        return targets.scene_size
    from mathutils.kdtree import KDTree

    tree = KDTree(len(targets))
    for i, p in enumerate(targets.positions):
        tree.insert(p, i)
    tree.balance()
    d = np.array([tree.find_n(p, 2)[1][2] for p in targets.positions])
    positive = d[d > 0]
    return float(np.median(positive)) if len(positive) else targets.scene_size


def ellipsoid_geometry(targets, result, settings: Settings) -> core.Ellipsoids:
    if settings.exaggeration_auto:
        probe = core.ellipsoids(targets, result, k=settings.ellipsoid_k, exaggeration=1.0)
        largest = float(probe.semi_axes.max()) if probe.semi_axes.size else 0.0
        # core's rule (5% of the typical spacing for the largest semi-axis), spacing computed without scipy too
        exaggeration = 0.05 * typical_spacing(targets) / largest if largest > 0 else 1.0
        return core.ellipsoids(targets, result, k=settings.ellipsoid_k, exaggeration=exaggeration)
    return core.ellipsoids(targets, result, k=settings.ellipsoid_k, exaggeration=settings.exaggeration)


def colour_ramp(t) -> np.ndarray:
    """Linear-RGB colours (..., 3) of the sigma scale at t in [0, 1] (0 = best)."""
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)
    xs = np.array([s[0] for s in COLOUR_STOPS])
    cs = np.array([s[1] for s in COLOUR_STOPS])
    return np.stack([np.interp(t, xs, cs[:, i]) for i in range(3)], axis=-1)


def colour_bins(sigma, low: float, high: float) -> np.ndarray:
    span = high - low
    t = (np.asarray(sigma) - low) / span if span > 0 else np.zeros(np.shape(sigma))
    return np.clip((t * COLOUR_BINS).astype(int), 0, COLOUR_BINS - 1)


# ------------------------------------------------------------------------------------------- results (writing)
class _Created:
    """What write_result made so far, so a failure can take it all back."""

    def __init__(self):
        self.ids = []

    def add(self, idb):
        self.ids.append(idb)
        return idb

    def remove_all(self):
        alive = [i for i in self.ids if _alive(i)]
        if alive:
            bpy.data.batch_remove(alive)


def _alive(idb) -> bool:
    try:
        idb.name
        return True
    except ReferenceError:
        return False


def _unit_sphere(name: str):
    import bmesh

    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=SPHERE_SEGMENTS, v_segments=SPHERE_RINGS, radius=1.0)
    bm.to_mesh(mesh)
    bm.free()
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    return mesh


def _colour_material(name: str, rgb):
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*rgb, 1.0)           # Workbench (Solid, colour: Material) and the viewport
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True                  # always on (and deprecated) from 5.0
    tree = mat.node_tree
    bsdf = next((n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"), None) if tree else None
    if bsdf is not None:                      # EEVEE and Cycles
        bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.6
    return mat


def _camera_data(run: Run, created: _Created, radius: float):
    k = run.intrinsics
    template = run.template if run.template is not None and _alive(run.template) else None
    if template is not None and template.type == "CAMERA":
        data = created.add(template.data.copy())
        data.name = "camnet camera"
    else:
        data = created.add(bpy.data.cameras.new("camnet camera"))
        data.display_size = 0.15 * radius
        data.clip_end = max(data.clip_end, 4.0 * radius)
    data.type = "PERSP"
    data.lens, data.sensor_width, data.sensor_height = k.lens, k.sensor_width, k.sensor_height
    data.sensor_fit, data.shift_x, data.shift_y = k.sensor_fit, k.shift_x, k.shift_y
    return data


def numbers(run: Run, ell: core.Ellipsoids, colour_range) -> dict:
    """The result's numbers as ID-property-friendly values (floats are doubles; inf stays inf)."""
    r, t = run.result, run.targets
    sig = r.sigma_max[r.observable]
    s = run.settings
    d = {
        "version": core.__version__, "command": run.command, "targets": len(t),
        "criterion": r.criterion, "value": float(r.value), "feasible": bool(r.unobservable == 0),
        "unobservable": int(r.unobservable),
        "sigma_max_worst": float(sig.max()) if len(sig) else float("inf"),
        "sigma_max_median": float(np.median(sig)) if len(sig) else float("inf"),
        "views_min": int(r.views.min()), "views_median": float(np.median(r.views)), "views_max": int(r.views.max()),
        "k": ell.k, "exaggeration": ell.exaggeration, "exaggeration_auto": bool(s.exaggeration_auto),
        "colour_low": float(colour_range[0]), "colour_high": float(colour_range[1]),
        "max_incidence": run.model.max_incidence, "noise": run.model.noise.kind,
        "sigma0": float(run.model.noise.sigma0 or 0.0), "propagation": run.model.propagation,
        "target_objects": [o.name for o in run.target_objects], "target_points": s.target_points,
        "sigma_max": r.sigma_max.tolist(), "views": r.views.astype(int).tolist(),
        "target_criterion": r.target_criterion.tolist(),
    }
    if run.command == "optimise":
        k = run.intrinsics
        d["cameras"] = [c.name for c in run.cameras]
        d["intrinsics"] = {"lens": k.lens, "sensor_width": k.sensor_width, "sensor_height": k.sensor_height,
                           "sensor_fit": k.sensor_fit, "resolution": list(k.resolution),
                           "shift_x": k.shift_x, "shift_y": k.shift_y, "focal_px": k.focal_px}
        sp = run.sphere
        d["sphere"] = {"center": [float(v) for v in sp.center], "radius": sp.radius,
                       "alpha_min": sp.alpha_min, "alpha_max": sp.alpha_max}
        d["alpha"] = [float(c.alpha) for c in run.cameras]
        d["beta"] = [float(c.beta) for c in run.cameras]
        d["optimiser"] = dict(run.record)
    else:
        d["cameras"] = [c.name for c in run.user_cameras]
    return d


def write_result(scene, run: Run):
    """Write a result into the scene and replace the previous one; returns the new collection.

    The new result is built completely first; only then is the old result removed, so a failure on the way
    leaves the scene as it was.  Evaluate may judge cameras that belong to the previous result: those are
    carried over into the new one instead of being removed.
    """
    created = _Created()
    old_results = result_collections(scene)
    carried = [c for c in run.user_cameras if any(_owns(old, c) for old in old_results)]
    coll = None
    try:
        coll = created.add(bpy.data.collections.new(RESULT_NAME))
        scene.collection.children.link(coll)
        owned = coll.camnet_result
        owned.is_result = True
        owned.command = run.command
        result, targets = run.result, run.targets

        # cameras (optimise) placed as the optimiser placed them
        if run.command == "optimise":
            data = _camera_data(run, created, run.sphere.radius)
            owned.camera_data.add().camera = data
            for cam in run.cameras:
                obj = created.add(bpy.data.objects.new(cam.name, data))
                obj.matrix_world = camera_matrix(cam.rotation, cam.center)
                obj["camnet_alpha"] = float(cam.alpha)
                obj["camnet_beta"] = float(cam.beta)
                coll.objects.link(obj)
                owned.objects.add().object = obj
        carried_data = []
        for obj in carried:
            coll.objects.link(obj)
            owned.objects.add().object = obj
            if obj.data is not None and obj.data not in carried_data:
                carried_data.append(obj.data)
                owned.camera_data.add().camera = obj.data

        # ellipsoids: one object per observable target, all sharing one unit-sphere mesh
        ell = ellipsoid_geometry(targets, result, run.settings)
        sig = result.sigma_max[ell.target_index]
        low, high = (float(sig.min()), float(sig.max())) if len(sig) else (0.0, 0.0)
        mats = []
        for b in range(COLOUR_BINS):
            mat = created.add(_colour_material(f"camnet sigma {b + 1:02d}", colour_ramp((b + 0.5) / COLOUR_BINS)))
            owned.materials.add().material = mat
            mats.append(mat)
        sphere = created.add(_unit_sphere("camnet ellipsoid"))
        owned.meshes.add().mesh = sphere
        sphere.materials.append(mats[0])
        bins = colour_bins(sig, low, high)
        colours = colour_ramp((sig - low) / (high - low) if high > low else np.zeros(len(sig)))
        m = np.zeros((len(ell.centers), 4, 4))
        m[:, :3, :3] = ell.axes * ell.display_semi_axes[:, None, :]
        flip = np.linalg.det(ell.axes) < 0          # eigenvector signs are arbitrary: keep a proper rotation
        m[flip, :3, 2] *= -1.0
        m[:, :3, 3] = ell.centers
        m[:, 3, 3] = 1.0
        obj_refs = owned.objects
        for i, j in enumerate(ell.target_index):
            obj = created.add(bpy.data.objects.new(f"camnet ellipsoid {j + 1:04d}", sphere))
            obj.matrix_world = Matrix(m[i].tolist())
            slot = obj.material_slots[0]
            slot.link = "OBJECT"
            slot.material = mats[bins[i]]
            obj.color = (*colours[i], 1.0)        # Workbench with colour: Object
            obj["camnet_target"] = int(j + 1)
            obj["camnet_sigma_max"] = float(result.sigma_max[j])
            obj["camnet_views"] = int(result.views[j])
            obj["camnet_semi_axes"] = [float(v) for v in ell.semi_axes[i]]
            coll.objects.link(obj)
            obj_refs.add().object = obj
        # unobservable targets: a marker each, no ellipsoid (their covariance is infinite)
        size = 0.1 * typical_spacing(targets)
        for j in np.flatnonzero(~result.observable):
            obj = created.add(bpy.data.objects.new(f"camnet unobservable {j + 1:04d}", None))
            obj.empty_display_type = "SPHERE"
            obj.empty_display_size = size
            obj.location = targets.positions[j].tolist()
            obj["camnet_target"] = int(j + 1)
            obj["camnet_views"] = int(result.views[j])
            coll.objects.link(obj)
            obj_refs.add().object = obj
        coll[NUMBERS_KEY] = numbers(run, ell, (low, high))
        owned.k = ell.k
        owned.exaggeration = ell.exaggeration
    except BaseException:
        if coll is not None and _alive(coll):
            for obj in carried:                   # carried cameras belong to the old result: unlink only
                if obj.name in coll.objects:
                    coll.objects.unlink(obj)
        created.remove_all()
        raise
    for old in old_results:
        remove_result(scene, old, keep=carried)
    coll.name = RESULT_NAME                       # the old one is gone: take the plain name back
    return coll


def _owns(coll, obj) -> bool:
    return any(ref.object == obj for ref in coll.camnet_result.objects)


def remove_result(scene, coll, keep=()) -> None:
    """Remove one result: the objects and data camnet made for it, then the collection.

    Objects in ``keep`` and any object camnet did not make are left alone (a user object that was put in
    the collection is unlinked from it and linked to the scene's collection if it was in no other).  Data
    (camera data, the sphere mesh, the colour materials) goes only when nothing outside the result uses it.
    """
    keep = set(keep)
    owned = coll.camnet_result
    mine = [ref.object for ref in owned.objects if ref.object is not None and ref.object not in keep]
    mine_set = set(mine)
    for obj in list(coll.objects):
        if obj not in mine_set:
            coll.objects.unlink(obj)
            if not obj.users_collection and obj not in keep:
                scene.collection.objects.link(obj)
    kept_data = {o.data for o in keep if o.data is not None}
    data = [r.camera for r in owned.camera_data if r.camera is not None and r.camera not in kept_data]
    data += [r.mesh for r in owned.meshes if r.mesh is not None]
    data += [r.material for r in owned.materials if r.material is not None]
    if mine:
        bpy.data.batch_remove(mine)
    if data:
        inside = {coll, *(r.mesh for r in owned.meshes if r.mesh is not None)}
        users = bpy.data.user_map(subset=data)
        free = [d for d in dict.fromkeys(data) if users.get(d, set()) <= inside]
        if free:
            bpy.data.batch_remove(free)
    bpy.data.collections.remove(coll)


def clear_results(scene) -> int:
    results = result_collections(scene)
    for coll in results:
        remove_result(scene, coll)
    return len(results)


# ------------------------------------------------------------------------------------------- display helpers
def format_length(value: float, system: str = "METRIC", scale_length: float = 1.0) -> str:
    """A small length in scene units, as the panel shows it: µm / mm / m (metric or none), in / thou (imperial)."""
    if value is None or not math.isfinite(value):
        return "∞"
    metres = value * (scale_length if scale_length > 0 else 1.0)
    if system == "IMPERIAL":
        inches = metres / 0.0254
        return f"{inches * 1000:.3g} thou" if abs(inches) < 0.1 else f"{inches:.4g} in"
    a = abs(metres)
    if a == 0:
        return "0 m"
    if a < 1e-3:
        return f"{metres * 1e6:.3g} µm"
    if a < 1.0:
        return f"{metres * 1e3:.3g} mm"
    return f"{metres:.4g} m"


def scene_length(value: float, scene) -> str:
    u = scene.unit_settings
    return format_length(value, u.system, u.scale_length)


def result_numbers(coll) -> dict:
    """The numbers stored on a result collection (plain Python values)."""
    group = coll.get(NUMBERS_KEY)
    return group.to_dict() if group is not None else {}
