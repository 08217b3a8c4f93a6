"""The add-on's checks, written once and run two ways (Molecular Nodes' habit):

* under pytest with the ``bpy`` 5.0 wheel (tests/addon/test_addon.py: one test per check), and
* inside a real Blender binary (tests/blender/run_checks.py, e.g. Debian's Blender 3.4).

Each check takes a :class:`Ctx` (the enabled add-on's module name and module), starts from an empty scene
(``read_homefile(use_empty=True)``, which keeps add-ons enabled) and raises AssertionError on failure.  A
check may return a dict of numbers; the Blender-binary run writes them out so pytest can compare them with
the wheel's.  No pytest import here: Blender's Python has none.
"""
from __future__ import annotations

import importlib
import math
import os
import sys
import tempfile
import time

import bpy
import numpy as np

WORKED_CLASSIC = [(54.7356, 45.0), (54.7356, 135.0), (54.7356, 225.0), (54.7356, 315.0)]


class Ctx:
    def __init__(self, addon: str):
        self.addon = addon                      # module name: "camnet" or "bl_ext.user_default.camnet"
        self.module = importlib.import_module(addon)
        self.core = importlib.import_module(addon + ".core")
        self.scene_io = importlib.import_module(addon + ".scene_io")
        self.figures: dict = {}


# ------------------------------------------------------------------------------------------- helpers
def reset():
    bpy.ops.wm.read_homefile(use_empty=True)


def scene():
    return bpy.context.scene


def grid_arrays(n=5, half=0.5):
    g = np.linspace(-half, half, n)
    X, Y = np.meshgrid(g, g)
    verts = np.c_[X.ravel(), Y.ravel(), np.zeros(n * n)]
    faces = [(r * n + c, r * n + c + 1, (r + 1) * n + c + 1, (r + 1) * n + c) for r in range(n - 1) for c in range(n - 1)]
    return verts, faces


def add_grid(name="grid", n=5, half=0.5, select=True):
    """A plane of n x n vertices on z = 0 (normals +Z), like core's worked example."""
    verts, faces = grid_arrays(n, half)
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts.tolist(), [], faces)
    me.update()
    obj = bpy.data.objects.new(name, me)
    scene().collection.objects.link(obj)
    if select:
        obj.select_set(True)
    return obj


def add_camera(name="Camera", lens=35.0, fit="HORIZONTAL", location=(7.0, -6.0, 5.0)):
    data = bpy.data.cameras.new(name)
    data.lens, data.sensor_width, data.sensor_height, data.sensor_fit = lens, 36.0, 24.0, fit
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    scene().collection.objects.link(obj)
    return obj


def worked_scene(n=5):
    """The spec's worked check in Blender: a 5x5 plane, a 35 mm / 36 mm HORIZONTAL template, 1920x1080."""
    reset()
    sc = scene()
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 1920, 1080, 100
    plane = add_grid(n=n)
    cam = add_camera()
    s = sc.camnet
    s.template_camera = cam
    s.count = 4
    s.radius = 2.0
    s.max_evaluations = 2500
    bpy.context.view_layer.update()
    return plane, cam


def result(ctx):
    return ctx.scene_io.current_result(scene())


def numbers(ctx):
    return ctx.scene_io.result_numbers(result(ctx))


def result_parts(coll):
    cams = [o for o in coll.objects if o.type == "CAMERA"]
    ells = [o for o in coll.objects if o.type == "MESH"]
    return cams, ells


def snapshot():
    """Everything a failed or cancelled run must leave as it was."""
    view_layer = bpy.context.view_layer
    return {
        "objects": sorted((o.name, o.type, tuple(v for row in o.matrix_world for v in row),
                           o.data.name if o.data is not None else None,
                           tuple(sorted(c.name for c in o.users_collection))) for o in bpy.data.objects),
        "collections": sorted((c.name, tuple(sorted(o.name for o in c.objects))) for c in bpy.data.collections),
        "data": {kind: sorted(i.name for i in getattr(bpy.data, kind))
                 for kind in ("meshes", "cameras", "materials", "collections", "objects")},
        "selection": sorted(o.name for o in view_layer.objects if o.select_get()),
        "numbers": {c.name: (c["camnet"].to_dict() if c.get("camnet") is not None else None)
                    for c in bpy.data.collections},
    }


def expect_error(op, fragment: str, **kw):
    """``op(**kw)`` must report an ERROR containing ``fragment`` and change nothing."""
    before = snapshot()
    try:
        op(**kw)
    except RuntimeError as exc:
        message = str(exc)
    else:
        raise AssertionError(f"expected an error containing {fragment!r}, the operator succeeded")
    assert message.startswith("Error"), message
    assert fragment in message, f"{fragment!r} not in {message!r}"
    assert snapshot() == before, f"the scene changed after the error {message!r}"
    return message


def core_model(ctx, n=5, half=0.5, **kw):
    verts, _ = grid_arrays(n, half)
    targets = ctx.core.Targets.from_arrays(verts, np.tile([0.0, 0.0, 1.0], (len(verts), 1)))
    return targets, ctx.core.AccuracyModel(targets, **kw)


WORKED_INTRINSICS = dict(lens=35.0, sensor_width=36.0, sensor_height=24.0, sensor_fit="HORIZONTAL",
                         resolution=(1920, 1080))


def rel(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def place_user_cameras(ctx, angles, radius=2.0, center=(0.0, 0.0, 0.0), prefix="user cam"):
    """User cameras at sphere angles, aimed at the centre with core's look-at (the user's own objects)."""
    sphere = ctx.core.ViewingSphere(center=center, radius=radius)
    rot, c = sphere.poses(np.array([a for a, _ in angles]), np.array([b for _, b in angles]))
    objs = []
    for i in range(len(angles)):
        obj = add_camera(f"{prefix} {i + 1}")
        obj.matrix_world = ctx.scene_io.camera_matrix(rot[i], c[i])
        objs.append(obj)
    bpy.context.view_layer.update()
    return objs


# ------------------------------------------------------------------------------------------- checks
def check_register_twice(ctx):
    """Disable and enable the add-on twice: everything it registers comes and goes cleanly."""
    import addon_utils

    for _ in range(2):
        addon_utils.disable(ctx.addon, default_set=True)
        assert not hasattr(bpy.types.Scene, "camnet")
        assert not hasattr(bpy.types.Collection, "camnet_result")
        for name in ("CAMNET_OT_optimise", "CAMNET_OT_evaluate", "CAMNET_OT_clear", "VIEW3D_PT_camnet",
                     "CAMNET_PG_settings"):
            assert not hasattr(bpy.types, name), f"{name} still registered"
        mod = addon_utils.enable(ctx.addon, default_set=True, handle_error=None)
        assert mod is not None
        assert hasattr(bpy.types.Scene, "camnet") and hasattr(bpy.types, "VIEW3D_PT_camnet")
        assert bpy.ops.camnet.optimise.idname() == "CAMNET_OT_optimise"
    ctx.module = sys.modules[ctx.addon]
    ctx.scene_io = importlib.import_module(ctx.addon + ".scene_io")
    ctx.core = importlib.import_module(ctx.addon + ".core")
    reset()
    assert scene().camnet.count == 4


def check_optimise_plane(ctx):
    """Optimise on a plane: `count` cameras, one ellipsoid per target, numbers equal core's for those cameras."""
    plane, cam = worked_scene()
    user_before = (plane.name, [list(r) for r in plane.matrix_world], cam.name, [list(r) for r in cam.matrix_world],
                   cam.data.lens)
    t0 = time.perf_counter()
    assert bpy.ops.camnet.optimise() == {"FINISHED"}
    ctx.figures["optimise_plane_seconds"] = time.perf_counter() - t0
    coll = result(ctx)
    assert coll is not None and coll.name == "camnet result"
    cams, ells = result_parts(coll)
    assert len(cams) == 4, [o.name for o in cams]
    assert len(ells) == 25
    assert {o.data for o in ells} == {ells[0].data}, "ellipsoids must share one sphere mesh"
    assert (plane.name, [list(r) for r in plane.matrix_world], cam.name, [list(r) for r in cam.matrix_world],
            cam.data.lens) == user_before, "the user's objects changed"
    assert plane.users_collection[0] != coll and cam.users_collection[0] != coll
    d = numbers(ctx)
    # the same network in core, built without the add-on's scene reading
    targets, model = core_model(ctx)
    k = ctx.core.Intrinsics(**WORKED_INTRINSICS)
    sphere = ctx.core.ViewingSphere(center=(0.0, 0.0, 0.0), radius=2.0)
    problem = ctx.core.AccuracyProblem(model, sphere, 4, k)
    x = np.ravel(np.c_[d["alpha"], d["beta"]])
    ref = problem.result(x)
    assert d["command"] == "optimise" and d["feasible"] and d["unobservable"] == 0
    assert rel(d["value"], ref.value) < 1e-12, (d["value"], ref.value)
    assert rel(d["sigma_max"], ref.sigma_max) < 1e-12
    assert list(d["views"]) == ref.views.tolist()
    assert rel(d["sigma_max_worst"], ref.sigma_max.max()) < 1e-12
    assert rel(d["sigma_max_median"], np.median(ref.sigma_max)) < 1e-12
    assert d["value"] < 2.278e-10, d["value"]            # beats the classic network (spec's worked check)
    assert d["optimiser"]["evaluations"] <= 2500
    # cameras: aimed as the optimiser placed them, with the template's intrinsics
    rot, center = problem.network(x)
    by_name = {o.name: o for o in cams}
    for i, name in enumerate(d["cameras"]):
        obj = by_name[name]
        m = np.array(obj.matrix_world)
        assert np.allclose(m[:3, 3], center[i], atol=1e-6)
        r = ctx.core.camera.blender_rotation_to_world_to_camera(m[:3, :3])
        assert np.allclose(r, rot[i], atol=1e-6)
        assert obj.data.lens == 35.0 and obj.data.sensor_fit == "HORIZONTAL" and obj.data.sensor_width == 36.0
        assert obj.data is not cam.data
    # Evaluate of the placed cameras (their float32 Blender poses) agrees closely
    ev = model.evaluate_network(*ctx.scene_io.camera_network(cams, scene())[:2], k)
    ctx.figures["optimise_vs_blender_poses_rel"] = rel(ev.value, d["value"]) if np.isfinite(ev.value) else math.inf
    # ellipsoids: M Mᵀ = (k e)² Σ for every target
    e, kk = d["exaggeration"], d["k"]
    assert kk == 1.0 and e > 0 and d["exaggeration_auto"]
    for obj in ells:
        j = obj["camnet_target"] - 1
        m = np.array(obj.matrix_world)
        assert np.allclose(m[:3, 3], targets.positions[j], atol=1e-7)
        mm = m[:3, :3] @ m[:3, :3].T
        want = (kk * e) ** 2 * ref.covariance[j]
        assert np.abs(mm - want).max() < 1e-5 * np.abs(want).max(), (mm, want)
        assert np.linalg.det(m[:3, :3]) > 0
        assert rel(obj["camnet_sigma_max"], ref.sigma_max[j]) < 1e-12
        assert obj.active_material is not None and obj.active_material.name.startswith("camnet sigma")
    # the auto exaggeration is core's rule: largest displayed semi-axis = 5% of the target spacing (0.25)
    ell = ctx.core.ellipsoids(targets, ref, k=1.0)
    assert rel(e, ell.exaggeration) < 1e-12
    assert coll.camnet_result.is_result and coll.camnet_result.command == "optimise"
    return {"optimise_value": d["value"]}


def check_same_seed_same_result(ctx):
    """The same seed gives the same network (to the last few ulps: numpy's SIMD sums depend on alignment)."""
    worked_scene()
    bpy.ops.camnet.optimise(max_evaluations=1500)
    first = numbers(ctx)
    bpy.ops.camnet.optimise(max_evaluations=1500)
    again = numbers(ctx)
    assert rel(again["value"], first["value"]) < 1e-12, (again["value"], first["value"])
    assert again["optimiser"]["evaluations"] == first["optimiser"]["evaluations"]
    assert rel(again["alpha"] + again["beta"], first["alpha"] + first["beta"]) < 1e-9
    bpy.ops.camnet.optimise(max_evaluations=1500, seed=7)
    assert numbers(ctx)["optimiser"]["seed"] == 7


def check_rerun_replaces(ctx):
    """A second run replaces only the previous result: no second collection, no leftovers."""
    worked_scene()
    base = snapshot()["data"]
    bpy.ops.camnet.optimise()
    first = {o.name for o in result(ctx).objects}
    assert bpy.ops.camnet.optimise(count=3, max_evaluations=1500) == {"FINISHED"}
    results = ctx.scene_io.result_collections(scene())
    assert len(results) == 1 and results[0].name == "camnet result"
    cams, ells = result_parts(results[0])
    assert len(cams) == 3 and len(ells) == 25
    data = snapshot()["data"]
    # exactly one camera datablock, one sphere mesh, 16 materials more than before any run
    assert len(data["cameras"]) == len(base["cameras"]) + 1
    assert len(data["meshes"]) == len(base["meshes"]) + 1
    assert len(data["materials"]) == len(base["materials"]) + 16
    assert len(data["objects"]) == len(base["objects"]) + 3 + 25
    assert first  # the first result existed
    assert bpy.ops.camnet.clear() == {"FINISHED"}
    assert snapshot()["data"] == base, "Clear results left something behind"
    assert ctx.scene_io.current_result(scene()) is None


def check_user_objects_untouched(ctx):
    """The user's cameras and objects are never moved, renamed or deleted, even inside the result collection."""
    plane, cam = worked_scene()
    mine = place_user_cameras(ctx, WORKED_CLASSIC[:2], prefix="my cam")
    lamp = bpy.data.objects.new("my empty", None)
    scene().collection.objects.link(lamp)
    before = [(o.name, [list(r) for r in o.matrix_world], o.data.name if o.data else None) for o in (plane, cam, lamp, *mine)]
    bpy.ops.camnet.optimise()
    # the user drops one of their objects into the result collection, then runs again and clears
    result(ctx).objects.link(lamp)
    scene().collection.objects.unlink(lamp)
    bpy.ops.camnet.optimise(count=3, max_evaluations=1000)
    assert lamp.name in scene().collection.objects or any(lamp.name in c.objects for c in bpy.data.collections)
    # the user likes one of camnet's colour materials and gives it to their own mesh: it must survive
    borrowed = result_parts(result(ctx))[1][0].active_material
    plane.data.materials.append(borrowed)
    bpy.ops.camnet.clear()
    assert plane.data.materials[0] == borrowed and borrowed.name in bpy.data.materials
    after = [(o.name, [list(r) for r in o.matrix_world], o.data.name if o.data else None) for o in (plane, cam, lamp, *mine)]
    assert after == before
    assert lamp.users_collection, "a user object was left in no collection"


def check_evaluate_numbers(ctx):
    """Evaluate the user's classic network: the stored numbers are core's for those Blender cameras."""
    plane, cam = worked_scene()
    users = place_user_cameras(ctx, WORKED_CLASSIC)
    for o in users:
        o.select_set(True)
    before = [[list(r) for r in o.matrix_world] for o in users]
    assert bpy.ops.camnet.evaluate() == {"FINISHED"}
    coll = result(ctx)
    cams, ells = result_parts(coll)
    assert cams == [] and len(ells) == 25
    assert [[list(r) for r in o.matrix_world] for o in users] == before
    d = numbers(ctx)
    assert d["command"] == "evaluate" and sorted(d["cameras"]) == sorted(o.name for o in users)
    rot, center, intr = ctx.scene_io.camera_network(users, scene())
    targets, model = core_model(ctx)
    ref = model.evaluate_network(rot, center, ctx.core.Intrinsics(**WORKED_INTRINSICS))
    assert rel(d["value"], ref.value) < 1e-12
    assert rel(d["sigma_max"], ref.sigma_max) < 1e-12
    assert rel(d["value"], 2.278e-10) < 1e-3, d["value"]      # the spec's classic value
    assert all(k == ctx.core.Intrinsics(**WORKED_INTRINSICS) for k in intr)
    return {"evaluate_value": d["value"], "evaluate_sigma_max": list(d["sigma_max"]),
            "evaluate_exaggeration": d["exaggeration"]}


def check_evaluate_keeps_result_cameras(ctx):
    """Evaluate of camnet's own placed cameras keeps them (carried into the new result), redraws ellipsoids."""
    plane, _ = worked_scene()
    bpy.ops.camnet.optimise()
    cams, _ = result_parts(result(ctx))
    names = sorted(o.name for o in cams)
    cams[0].location.x += 0.05                     # the user nudges one camera
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    plane.select_set(True)
    for o in cams:
        o.select_set(True)
    assert bpy.ops.camnet.evaluate() == {"FINISHED"}
    coll = result(ctx)
    cams2, ells = result_parts(coll)
    assert sorted(o.name for o in cams2) == names and len(ells) == 25
    assert numbers(ctx)["command"] == "evaluate"
    assert len(ctx.scene_io.result_collections(scene())) == 1
    bpy.ops.camnet.clear()
    assert not [o for o in bpy.data.objects if o.name in names]


def check_undo_one_step(ctx):
    """One undo step undoes a whole run (and brings the previous result back).

    Called as the UI calls it: ``('EXEC_DEFAULT', True)`` asks for the undo push that a button gets (a plain
    script call leaves undo to the script)."""
    worked_scene()
    bpy.ops.ed.undo_push(message="before camnet")
    assert bpy.ops.camnet.optimise("EXEC_DEFAULT", True) == {"FINISHED"}
    first = numbers(ctx)["value"]
    assert bpy.ops.camnet.optimise("EXEC_DEFAULT", True, count=3, max_evaluations=1000) == {"FINISHED"}
    assert len(result_parts(result(ctx))[0]) == 3
    bpy.ops.ed.undo()
    coll = ctx.scene_io.current_result(bpy.context.scene)
    assert coll is not None and len(result_parts(coll)[0]) == 4
    assert ctx.scene_io.result_numbers(coll)["value"] == first
    bpy.ops.ed.undo()
    assert ctx.scene_io.current_result(bpy.context.scene) is None
    assert not [o for o in bpy.data.objects if o.name.startswith("camnet")]


def check_saved_blend_keeps_numbers(ctx):
    worked_scene()
    bpy.ops.camnet.optimise(max_evaluations=1000)
    d = numbers(ctx)
    path = os.path.join(tempfile.mkdtemp(prefix="camnet-blend-"), "result.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    coll = bpy.data.collections["camnet result"]
    assert coll.camnet_result.is_result
    assert ctx.scene_io.result_numbers(coll) == d
    assert bpy.ops.camnet.clear() == {"FINISHED"}
    os.remove(path)


def check_targets_from_mesh(ctx):
    """Vertices, face centres and vertex groups, with object transforms applied (normals inverse-transposed)."""
    reset()
    obj = add_grid(n=3)
    obj.location = (1.0, 2.0, 3.0)
    obj.rotation_euler = (math.radians(30), 0.0, math.radians(45))
    obj.scale = (1.0, 2.0, 0.5)
    bpy.context.view_layer.update()
    sio = ctx.scene_io
    m = np.array(obj.matrix_world)
    verts, _ = grid_arrays(3)
    t = sio.targets_from_objects([obj], sio.Settings(target_points="VERTICES"))
    assert np.allclose(t.positions, verts @ m[:3, :3].T + m[:3, 3], atol=1e-6)
    n = np.linalg.inv(m[:3, :3]).T @ np.array([0.0, 0.0, 1.0])
    assert np.allclose(t.normals, n / np.linalg.norm(n), atol=1e-6)
    f = sio.targets_from_objects([obj], sio.Settings(target_points="FACES"))
    assert len(f) == 4 and np.allclose(f.positions.mean(axis=0), m[:3, 3], atol=1e-6)
    g = obj.vertex_groups.new(name="top")
    g.add([0, 4, 8], 1.0, "REPLACE")
    g.add([1], 0.0, "REPLACE")               # weight 0: not a target
    vg = sio.targets_from_objects([obj], sio.Settings(target_points="VERTEX_GROUP", vertex_group="top"))
    assert np.allclose(vg.positions, t.positions[[0, 4, 8]])
    s = scene().camnet
    assert sio.count_targets(scene(), bpy.context.view_layer, sio.Settings(target_points="VERTICES")) == (9, 1, 0)
    assert sio.count_targets(scene(), bpy.context.view_layer, sio.Settings(target_points="FACES")) == (4, 1, 0)
    assert sio.count_targets(scene(), bpy.context.view_layer,
                             sio.Settings(target_points="VERTEX_GROUP", vertex_group="top")) == (3, 1, 0)
    # a collection as the source (non-mesh objects in it are ignored)
    coll = bpy.data.collections.new("targets")
    scene().collection.children.link(coll)
    coll.objects.link(obj)
    coll.objects.link(bpy.data.objects.new("an empty", None))
    s.target_source, s.target_collection = "COLLECTION", coll
    assert ctx.module.properties.settings_from(scene()).target_collection == "targets"
    obj.select_set(False)
    assert sio.count_targets(scene(), bpy.context.view_layer, ctx.module.properties.settings_from(scene())) == (9, 1, 0)
    # selected cameras are counted (Evaluate judges them), anything else selected is reported
    s.target_source = "SELECTED"
    obj.select_set(True)
    add_camera("a cam").select_set(True)
    assert sio.count_targets(scene(), bpy.context.view_layer, ctx.module.properties.settings_from(scene())) == (9, 1, 1)


def check_operator_keywords(ctx):
    """bpy.ops.camnet.optimise(...) takes the panel's settings as keywords; they do not stick to the scene."""
    plane, cam = worked_scene()
    scene().camnet.template_camera = None
    assert bpy.ops.camnet.optimise(template_camera=cam.name, count=2, radius=2.5, alpha_max=60.0,
                                   optimiser="random", max_evaluations=300, seed=3,
                                   ellipsoid_k=2.796, exaggeration_auto=False, exaggeration=500.0) == {"FINISHED"}
    d = numbers(ctx)
    assert len(d["cameras"]) == 2 and d["sphere"]["radius"] == 2.5 and d["sphere"]["alpha_max"] == 60.0
    assert d["optimiser"]["name"] == "random" and d["optimiser"]["evaluations"] == 300
    assert abs(d["k"] - 2.796) < 1e-6 and d["exaggeration"] == 500.0 and not d["exaggeration_auto"]  # float32 props
    assert np.all(np.array(d["alpha"]) <= 60.0)
    s = scene().camnet
    assert s.count == 4 and s.radius == 2.0 and s.template_camera is None   # scene settings unchanged
    assert bpy.ops.camnet.optimise(intrinsics_source="CUSTOM", lens=28.0, resolution_x=1280, resolution_y=960,
                                   count=3, max_evaluations=800) == {"FINISHED"}
    d = numbers(ctx)
    assert d["intrinsics"]["lens"] == 28.0 and d["intrinsics"]["resolution"] == [1280, 960]
    cams, _ = result_parts(result(ctx))
    assert all(o.data.lens == 28.0 for o in cams)


def check_bad_inputs(ctx):
    """Every user mistake: an ERROR report naming the input, CANCELLED, and the scene unchanged."""
    plane, cam = worked_scene()
    opt, ev = bpy.ops.camnet.optimise, bpy.ops.camnet.evaluate
    bpy.ops.camnet.optimise(max_evaluations=800)           # a previous result must survive every failure
    plane.select_set(False)
    expect_error(opt, "no mesh selected")
    lamp = bpy.data.objects.new("a lamp", bpy.data.lights.new("a lamp", "POINT"))
    scene().collection.objects.link(lamp)
    lamp.select_set(True)
    plane.select_set(True)
    expect_error(opt, "'a lamp' is a light, not a mesh")
    lamp.select_set(False)
    empty_mesh = bpy.data.objects.new("no verts", bpy.data.meshes.new("no verts"))
    scene().collection.objects.link(empty_mesh)
    empty_mesh.select_set(True)
    expect_error(opt, "'no verts' has no vertices")
    empty_mesh.select_set(False)
    expect_error(opt, "no vertex group 'top'", target_points="VERTEX_GROUP", vertex_group="top")
    plane.vertex_groups.new(name="top")
    expect_error(opt, "vertex group 'top' of mesh 'grid' holds no vertices", target_points="VERTEX_GROUP",
                 vertex_group="top")
    expect_error(opt, "choose the vertex group", target_points="VERTEX_GROUP", vertex_group="")
    expect_error(opt, "template 'grid' is a mesh, not a camera", template_camera="grid")
    scene().camnet.template_camera = plane            # the pointer's poll is a UI filter only
    expect_error(opt, "template 'grid' is a mesh, not a camera")
    scene().camnet.template_camera = cam
    expect_error(opt, "choose a template camera", template_camera="")
    cam.data.type = "ORTHO"
    expect_error(opt, "perspective")
    cam.data.type = "PERSP"
    expect_error(opt, "count (number of cameras) must be a whole number ≥ 1, got 0", count=0)
    expect_error(opt, "count (number of cameras) must be a whole number ≥ 1, got -2", count=-2)
    expect_error(opt, "sphere radius must be a positive number, got 0", radius=0.0)
    expect_error(opt, "sphere radius must be a positive number, got -1", radius=-1.0)
    scene().camnet.radius = 0.0
    expect_error(opt, "sphere radius must be a positive number")
    scene().camnet.radius = 2.0
    expect_error(opt, "sphere alpha range is empty", alpha_min=50.0, alpha_max=10.0)
    expect_error(opt, "max_incidence", max_incidence=95.0)
    expect_error(opt, "the centre", center_source="OBJECT")
    # targets that face away from every camera position of the search space
    plane.rotation_euler.x = math.pi
    bpy.context.view_layer.update()
    expect_error(opt, "cannot be seen from two positions of the viewing sphere")
    plane.rotation_euler.x = 0.0
    bpy.context.view_layer.update()
    expect_error(opt, "there is no collection named 'nope'", target_source="COLLECTION", target_collection="nope")
    # Evaluate: no camera, a camera that sees nothing
    expect_error(ev, "no camera selected")
    away = add_camera("looks away", location=(0.0, 0.0, 5.0))
    away.rotation_euler = (math.pi, 0.0, 0.0)               # looks up, away from the plane
    bpy.context.view_layer.update()
    away.select_set(True)
    expect_error(ev, "'looks away' sees none of the 25 targets")


def check_format_length(ctx):
    f = ctx.scene_io.format_length
    assert f(1.4123e-05) == "14.1 µm"
    assert f(2.5e-3) == "2.5 mm"
    assert f(1.5) == "1.5 m"
    assert f(2e-5, "METRIC", 0.001) == "0.02 µm"
    assert f(0.0254e-3, "IMPERIAL") == "1 thou"
    assert f(float("inf")) == "∞"


def check_thousand_ellipsoids(ctx):
    """1,024 targets: the ellipsoids must be drawn in a couple of seconds (Evaluate and replace, timed)."""
    worked_scene(n=32)
    users = place_user_cameras(ctx, WORKED_CLASSIC)
    for o in users:
        o.select_set(True)
    t0 = time.perf_counter()
    assert bpy.ops.camnet.evaluate() == {"FINISHED"}
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    assert bpy.ops.camnet.evaluate() == {"FINISHED"}          # replaces 1,024 ellipsoids with 1,024 new ones
    again = time.perf_counter() - t0
    _, ells = result_parts(result(ctx))
    assert len(ells) == 1024
    t0 = time.perf_counter()
    bpy.ops.camnet.clear()
    clear = time.perf_counter() - t0
    ctx.figures.update(evaluate_1024_seconds=first, reevaluate_1024_seconds=again, clear_1024_seconds=clear)
    assert first < 2.0 and again < 3.0, (first, again)


def check_unobservable_markers(ctx):
    """Infeasible networks are drawn too: targets seen by < 2 cameras get a marker, not an ellipsoid."""
    plane, _ = worked_scene()
    users = place_user_cameras(ctx, WORKED_CLASSIC[:1])
    users[0].select_set(True)
    assert bpy.ops.camnet.evaluate() == {"FINISHED"}
    d = numbers(ctx)
    assert not d["feasible"] and d["unobservable"] == 25 and math.isinf(d["value"])
    coll = result(ctx)
    assert len([o for o in coll.objects if o.type == "EMPTY"]) == 25
    assert not [o for o in coll.objects if o.type == "MESH"]


def check_without_scipy(ctx):
    """Only where scipy is hidden (--block-scipy): the message says what to install; Evaluate still works."""
    dep = importlib.import_module(ctx.addon + ".dependencies")
    assert not dep.scipy_available()
    msg = dep.missing_message()
    assert "scipy" in msg and "install" in msg.lower() and "Evaluate" in msg
    plane, cam = worked_scene()
    expect_error(bpy.ops.camnet.optimise, "Optimise needs scipy")
    users = place_user_cameras(ctx, WORKED_CLASSIC)
    for o in users:
        o.select_set(True)
    assert bpy.ops.camnet.evaluate() == {"FINISHED"}
    d = numbers(ctx)
    assert rel(d["value"], 2.278e-10) < 1e-3
    assert bpy.ops.camnet.clear() == {"FINISHED"}
    return {"no_scipy_message": msg, "no_scipy_evaluate_value": d["value"], "no_scipy_exaggeration": d["exaggeration"]}


def check_core_is_bundled(ctx):
    """The add-on imports the core inside it (<add-on>/core), relatively; no top-level core is needed."""
    assert os.path.dirname(os.path.dirname(ctx.core.__file__)) == os.path.dirname(ctx.module.__file__)
    assert ctx.core.__name__ == ctx.addon + ".core"
    top = sys.modules.get("core")
    assert top is None or top.__file__ != ctx.core.__file__


CHECKS = [check_register_twice, check_core_is_bundled, check_optimise_plane, check_same_seed_same_result,
          check_rerun_replaces, check_user_objects_untouched, check_evaluate_numbers, check_evaluate_keeps_result_cameras,
          check_undo_one_step, check_saved_blend_keeps_numbers, check_targets_from_mesh, check_operator_keywords,
          check_bad_inputs, check_format_length, check_thousand_ellipsoids, check_unobservable_markers]
NO_SCIPY_CHECKS = [check_register_twice, check_core_is_bundled, check_without_scipy]
