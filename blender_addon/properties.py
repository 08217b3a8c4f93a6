"""camnet's settings (one PropertyGroup on the scene) and the bookkeeping of a result (one on collections).

The settings mirror :class:`scene_io.Settings` field for field (its defaults are the defaults here);
:func:`settings_from` turns them, plus an operator's keyword overrides, into that plain object.
"""

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty,
                       PointerProperty, StringProperty)
from bpy.types import PropertyGroup

from . import scene_io

_D = scene_io.Settings()


def _is_camera(self, obj):
    return obj.type == "CAMERA"


def _is_not_result(self, coll):
    return not coll.camnet_result.is_result


class CAMNET_PG_settings(PropertyGroup):
    """Everything a camnet run reads (Scene.camnet)."""

    # targets
    target_source: EnumProperty(
        name="Targets", default=_D.target_source,
        items=[("SELECTED", "Selected meshes", "The selected mesh objects"),
               ("COLLECTION", "Collection", "Every mesh object in a collection (and its children)")])
    target_collection: PointerProperty(name="Target collection", type=bpy.types.Collection, poll=_is_not_result,
                                       description="The collection whose meshes hold the targets")
    target_points: EnumProperty(
        name="Points", default=_D.target_points,
        items=[("VERTICES", "Every vertex", "A target at each vertex, normal = vertex normal"),
               ("FACES", "Face centres", "A target at each face centre, normal = face normal"),
               ("VERTEX_GROUP", "Vertex group", "The vertices (weight > 0) of a vertex group")])
    vertex_group: StringProperty(name="Vertex group", default=_D.vertex_group,
                                 description="Name of the vertex group that holds the targets (on every target mesh)")
    # cameras
    count: IntProperty(name="Cameras", default=_D.count, min=1, soft_max=32,
                       description="Number of cameras Optimise places")
    intrinsics_source: EnumProperty(
        name="Intrinsics", default=_D.intrinsics_source,
        items=[("TEMPLATE", "Template camera", "Lens, sensor, fit and shift of a camera; the scene's render resolution"),
               ("CUSTOM", "Typed in", "Lens, sensor, fit, shift and resolution typed in here")])
    template_camera: PointerProperty(name="Template", type=bpy.types.Object, poll=_is_camera,
                                     description="The camera whose intrinsics the placed cameras get")
    lens: FloatProperty(name="Focal length (mm)", default=_D.lens, min=0.0, soft_min=1.0, soft_max=500.0)
    sensor_width: FloatProperty(name="Sensor width (mm)", default=_D.sensor_width, min=0.0, soft_min=1.0)
    sensor_height: FloatProperty(name="Sensor height (mm)", default=_D.sensor_height, min=0.0, soft_min=1.0)
    sensor_fit: EnumProperty(name="Sensor fit", default=_D.sensor_fit,
                             items=[("AUTO", "Auto", "Fit to the larger image side"),
                                    ("HORIZONTAL", "Horizontal", "Fit to the image width"),
                                    ("VERTICAL", "Vertical", "Fit to the image height")])
    shift_x: FloatProperty(name="Shift X", default=_D.shift_x, soft_min=-1.0, soft_max=1.0)
    shift_y: FloatProperty(name="Shift Y", default=_D.shift_y, soft_min=-1.0, soft_max=1.0)
    resolution_x: IntProperty(name="Resolution X (px)", default=_D.resolution_x, min=1, soft_max=16384)
    resolution_y: IntProperty(name="Resolution Y (px)", default=_D.resolution_y, min=1, soft_max=16384)
    camera_source: EnumProperty(
        name="Evaluate", default=_D.camera_source,
        items=[("SELECTED", "Selected cameras", "Evaluate judges the selected camera objects"),
               ("COLLECTION", "Collection", "Evaluate judges every camera in a collection")])
    camera_collection: PointerProperty(name="Camera collection", type=bpy.types.Collection,
                                       description="The collection whose cameras Evaluate judges")
    # viewing sphere
    center_source: EnumProperty(
        name="Centre", default=_D.center_source,
        items=[("AUTO", "Auto", "The centroid of the targets"),
               ("OBJECT", "Object", "The location of an object (an empty)")])
    center_object: PointerProperty(name="Centre object", type=bpy.types.Object,
                                   description="The object (an empty) that marks the sphere's centre")
    radius: FloatProperty(name="Radius", default=_D.radius, min=0.0, soft_min=0.01, subtype="DISTANCE",
                          description="Distance of the cameras from the centre")
    alpha_min: FloatProperty(name="α min (°)", default=_D.alpha_min, soft_min=0.0, soft_max=180.0,
                             description="Smallest polar angle from the vertical (0 = straight above)")
    alpha_max: FloatProperty(name="α max (°)", default=_D.alpha_max, soft_min=0.0, soft_max=180.0,
                             description="Largest polar angle from the vertical (90 = horizon)")
    # model
    max_incidence: FloatProperty(name="Max incidence (°)", default=_D.max_incidence, soft_min=1.0, soft_max=89.0,
                                 description="A target is seen only under an incidence angle below this")
    noise: EnumProperty(
        name="Noise", default=_D.noise,
        items=[("anisotropic", "Anisotropic", "The paper's incidence model, stretched along the imaged normal (eq. 10)"),
               ("isotropic", "Isotropic", "The incidence model's sigma in every direction"),
               ("constant", "Constant", "A constant sigma in pixels")])
    sigma0: FloatProperty(name="σ₀ (px)", default=_D.sigma0, min=0.0, soft_min=0.001, soft_max=5.0,
                          description="Image noise of the constant model, in pixels")
    propagation: EnumProperty(
        name="Propagation", default=_D.propagation,
        items=[("gauss-markov", "Gauss-Markov", "Optimal triangulation"),
               ("dlt", "DLT", "The paper's linear least squares")])
    criterion: EnumProperty(
        name="Criterion", default=_D.criterion,
        items=[("max_variance", "Max variance", "The largest diagonal element of the covariance (eq. 15)"),
               ("trace", "Trace", "The trace of the covariance (eq. 14)"),
               ("max_eigenvalue", "Max eigenvalue", "The largest eigenvalue of the covariance (eq. 12)")])
    # optimiser
    optimiser: EnumProperty(
        name="Optimiser", default=_D.optimiser,
        items=[("de-minimax", "DE + minimax", "Differential evolution and a minimax polish (camnet's default)"),
               ("mga", "Multicellular GA", "The paper's genetic algorithm"),
               ("random", "Random search", "Uniformly random networks")])
    seed: IntProperty(name="Seed", default=_D.seed, min=0, description="Same seed, same result")
    max_evaluations: IntProperty(name="Max evaluations", default=_D.max_evaluations, min=0,
                                 description="Budget in networks evaluated (0: the optimiser's default)")
    max_seconds: FloatProperty(name="Max seconds", default=_D.max_seconds, min=0.0,
                               description="Time budget (0: none)")
    # ellipsoids
    ellipsoid_k: FloatProperty(name="k", default=_D.ellipsoid_k, min=0.0, soft_min=0.1, soft_max=5.0,
                               description="Confidence scale of the ellipsoids (1 = 1σ; 2.796 = 95% in 3D)")
    exaggeration_auto: BoolProperty(name="Auto exaggeration", default=_D.exaggeration_auto,
                                    description="Largest ellipsoid drawn at 5% of the typical target spacing")
    exaggeration: FloatProperty(name="Exaggeration", default=_D.exaggeration, min=0.0, soft_min=1.0,
                                description="Display scale of the ellipsoids (they are microns against metres)")


class CAMNET_PG_object_ref(PropertyGroup):
    object: PointerProperty(type=bpy.types.Object)


class CAMNET_PG_camera_ref(PropertyGroup):
    camera: PointerProperty(type=bpy.types.Camera)


class CAMNET_PG_mesh_ref(PropertyGroup):
    mesh: PointerProperty(type=bpy.types.Mesh)


class CAMNET_PG_material_ref(PropertyGroup):
    material: PointerProperty(type=bpy.types.Material)


class CAMNET_PG_result(PropertyGroup):
    """Marks a collection as a camnet result and lists what camnet created for it (Collection.camnet_result).

    The result's numbers are in the collection's custom property ``camnet`` (double precision).
    """

    is_result: BoolProperty(name="camnet result", default=False)
    command: StringProperty(name="Command")
    k: FloatProperty(name="k", description="Confidence scale of the ellipsoids")
    exaggeration: FloatProperty(name="Exaggeration", description="Display scale of the ellipsoids")
    objects: CollectionProperty(type=CAMNET_PG_object_ref)
    camera_data: CollectionProperty(type=CAMNET_PG_camera_ref)
    meshes: CollectionProperty(type=CAMNET_PG_mesh_ref)
    materials: CollectionProperty(type=CAMNET_PG_material_ref)


# ----------------------------------------------------------------------------------------- settings ↔ operators
_ID_POINTERS = {"target_collection", "template_camera", "camera_collection", "center_object"}
_LIMITS = {"min", "max", "update", "poll", "get", "set", "type"}


def operator_annotations() -> dict:
    """The settings as operator properties (same names), for ``bpy.ops.camnet.optimise(count=6, ...)``.

    ID pointers become object/collection names; hard limits are dropped so that a script's bad value is
    reported by the checks instead of clamped silently.  They are hidden and never remembered: a call
    without them uses the scene's settings.
    """
    out = {}
    for name, deferred in CAMNET_PG_settings.__annotations__.items():
        kw = {k: v for k, v in deferred.keywords.items() if k not in _LIMITS}
        kw["options"] = {"HIDDEN", "SKIP_SAVE"}
        if name in _ID_POINTERS:
            out[name] = StringProperty(name=kw.get("name", name), description=kw.get("description", "") +
                                       " (by name)", options=kw["options"])
        else:
            out[name] = deferred.function(**kw)
    return out


def settings_from(scene, operator=None) -> scene_io.Settings:
    """The scene's settings with the operator's explicitly given keyword arguments on top."""
    props = scene.camnet
    values = {}
    for name in scene_io.Settings.names():
        if operator is not None and operator.properties.is_property_set(name):
            values[name] = getattr(operator, name)
        else:
            value = getattr(props, name)
            values[name] = value.name if name in _ID_POINTERS and value is not None else ("" if value is None else value)
    return scene_io.Settings(**values)


classes = (CAMNET_PG_settings, CAMNET_PG_object_ref, CAMNET_PG_camera_ref, CAMNET_PG_mesh_ref,
           CAMNET_PG_material_ref, CAMNET_PG_result)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.camnet = PointerProperty(type=CAMNET_PG_settings)
    bpy.types.Collection.camnet_result = PointerProperty(type=CAMNET_PG_result)


def unregister():
    del bpy.types.Collection.camnet_result
    del bpy.types.Scene.camnet
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
