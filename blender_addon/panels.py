"""The sidebar (3D Viewport > N > camnet) and the add-on's preferences (which say whether scipy is there)."""
from __future__ import annotations

import math

import bpy
from bpy.types import AddonPreferences, Panel

from . import dependencies, properties, scene_io
from .core.errors import InputError
from .operators import Progress


def _chars(context, reserve: int = 60) -> int:
    """About how many characters of UI text fit across the region (labels do not wrap by themselves)."""
    region = getattr(context, "region", None)
    if region is None:
        return 40
    scale = context.preferences.system.ui_scale or 1.0
    return max(16, int((region.width - reserve * scale) / (6.5 * scale)))


def _wrapped(layout, text: str, width: int = 40, icon: str = "NONE"):
    """Blender's labels do not wrap: split a message into lines of about ``width`` characters."""
    col = layout.column(align=True)
    line, first = "", True
    rest = "BLANK1" if icon != "NONE" else "NONE"        # continuation lines line up with the first's text
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            col.label(text=line, icon=icon if first else rest)
            line, first = word, False
        else:
            line = f"{line} {word}" if line else word
    if line:
        col.label(text=line, icon=icon if first else rest)
    return col


class _CamnetPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "camnet"


class VIEW3D_PT_camnet(_CamnetPanel, Panel):
    """camnet: design camera networks"""

    bl_label = "camnet"

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        width = _chars(context)
        if not dependencies.scipy_available():
            box = layout.box()
            box.alert = True
            _wrapped(box, "scipy is missing: Optimise needs it. Install it with: " + dependencies.install_hint(short=True),
                     width, icon="ERROR")
            _wrapped(box, "Evaluate, the ellipsoids and Clear results work without it.", width)
        try:
            count, meshes, cameras = scene_io.count_targets(scene, context.view_layer, properties.settings_from(scene))
            layout.label(text=f"{count} targets on {meshes} mesh{'es' if meshes != 1 else ''}", icon="PIVOT_INDIVIDUAL")
            if cameras:
                _wrapped(layout, f"{cameras} camera{'s' if cameras != 1 else ''} selected: Evaluate judges "
                                 f"{'them' if cameras != 1 else 'it'}; Optimise wants only meshes selected", width,
                         icon="INFO")
        except InputError as exc:
            row = layout.column()
            row.alert = True
            _wrapped(row, str(exc), width, icon="ERROR")

        if Progress.running:
            box = layout.box()
            box.label(text="Optimising…", icon="TIME")
            col = box.column(align=True)
            for label, value in Progress.rows():
                split = col.split(factor=0.5, align=True)
                split.label(text=label)
                split.label(text=value)
            box.operator("camnet.cancel", icon="CANCEL")
            box.label(text="or press Esc")
        else:
            row = layout.row(align=True)
            row.scale_y = 1.4
            sub = row.row(align=True)
            sub.enabled = dependencies.scipy_available()
            sub.operator("camnet.optimise", icon="OUTLINER_OB_CAMERA")
            row.operator("camnet.evaluate", icon="VIEWZOOM")
            layout.operator("camnet.clear", icon="TRASH")
        _draw_result(layout, scene)


def _draw_result(layout, scene):
    """The current result's numbers, as short label | value rows (the sidebar is narrow by default)."""
    coll = scene_io.current_result(scene)
    if coll is None:
        return
    d = scene_io.result_numbers(coll)
    if not d:
        return
    box = layout.box()
    box.label(text=f"{coll.name} ({d.get('command', '')})", icon="OUTLINER_COLLECTION")
    col = box.column(align=True)

    def row(label, value, alert=False):
        split = col.split(factor=0.5, align=True)
        split.alert = alert
        split.label(text=label)
        split.label(text=value)

    length = lambda v: scene_io.scene_length(v, scene)  # noqa: E731
    crit = {"max_variance": "max variance", "trace": "trace", "max_eigenvalue": "max eigenvalue"}.get(
        d.get("criterion", ""), d.get("criterion", ""))
    if d.get("feasible"):
        row(crit, f"{d.get('value', math.inf):.4g}")
    else:
        row(crit, "infeasible", alert=True)
    row("σ worst", length(d.get("sigma_max_worst")))
    row("σ median", length(d.get("sigma_max_median")))
    row("unobservable", f"{d.get('unobservable', 0)} of {d.get('targets', 0)}", alert=bool(d.get("unobservable")))
    row("views", f"{d.get('views_min', 0)}–{d.get('views_max', 0)}, median {d.get('views_median', 0):g}")
    cams = d.get("cameras", [])
    if d.get("command") == "optimise":
        o = d.get("optimiser", {})
        row("cameras", f"{len(cams)} placed")
        row("evaluations", f"{o.get('evaluations', 0)}")
        row("time", f"{o.get('wall_seconds', 0):.1f} s")
    else:
        row("cameras", f"{len(cams)} judged")
    col.separator()
    row("ellipsoid k", f"{d.get('k', 1):g}")
    row("exaggeration", f"×{d.get('exaggeration', 1):.4g}{' (auto)' if d.get('exaggeration_auto') else ''}")
    row("blue", length(d.get("colour_low")))
    row("red", length(d.get("colour_high")))


class VIEW3D_PT_camnet_targets(_CamnetPanel, Panel):
    bl_label = "Targets"
    bl_parent_id = "VIEW3D_PT_camnet"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.camnet
        layout.prop(s, "target_source")
        if s.target_source == "COLLECTION":
            layout.prop(s, "target_collection", text="Collection")
        layout.prop(s, "target_points")
        if s.target_points == "VERTEX_GROUP":
            obj = context.active_object
            if obj is not None and obj.type == "MESH":
                layout.prop_search(s, "vertex_group", obj, "vertex_groups", text="Group")
            else:
                layout.prop(s, "vertex_group", text="Group")


class VIEW3D_PT_camnet_cameras(_CamnetPanel, Panel):
    bl_label = "Cameras"
    bl_parent_id = "VIEW3D_PT_camnet"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.camnet
        layout.prop(s, "count")
        layout.prop(s, "intrinsics_source")
        if s.intrinsics_source == "TEMPLATE":
            layout.prop(s, "template_camera")
            r = context.scene.render
            layout.label(text=f"render resolution {r.resolution_x} × {r.resolution_y}")
        else:
            col = layout.column(align=True)
            for name in ("lens", "sensor_width", "sensor_height", "sensor_fit", "shift_x", "shift_y",
                         "resolution_x", "resolution_y"):
                col.prop(s, name)
        layout.separator()
        layout.prop(s, "camera_source")
        if s.camera_source == "COLLECTION":
            layout.prop(s, "camera_collection", text="Collection")


class VIEW3D_PT_camnet_sphere(_CamnetPanel, Panel):
    bl_label = "Viewing sphere"
    bl_parent_id = "VIEW3D_PT_camnet"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.camnet
        layout.prop(s, "center_source")
        if s.center_source == "OBJECT":
            layout.prop(s, "center_object", text="Object")
        layout.prop(s, "radius")
        col = layout.column(align=True)
        col.prop(s, "alpha_min")
        col.prop(s, "alpha_max")


class VIEW3D_PT_camnet_model(_CamnetPanel, Panel):
    bl_label = "Model"
    bl_parent_id = "VIEW3D_PT_camnet"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.camnet
        layout.prop(s, "max_incidence")
        layout.prop(s, "noise")
        if s.noise == "constant":
            layout.prop(s, "sigma0")
        layout.prop(s, "propagation")
        layout.prop(s, "criterion")


class VIEW3D_PT_camnet_optimiser(_CamnetPanel, Panel):
    bl_label = "Optimiser"
    bl_parent_id = "VIEW3D_PT_camnet"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.camnet
        layout.prop(s, "optimiser")
        layout.prop(s, "seed")
        layout.prop(s, "max_evaluations")
        layout.prop(s, "max_seconds")


class VIEW3D_PT_camnet_ellipsoids(_CamnetPanel, Panel):
    bl_label = "Ellipsoids"
    bl_parent_id = "VIEW3D_PT_camnet"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.camnet
        layout.prop(s, "ellipsoid_k")
        layout.prop(s, "exaggeration_auto")
        row = layout.row()
        row.enabled = not s.exaggeration_auto
        row.prop(s, "exaggeration")


class CAMNET_addon_preferences(AddonPreferences):
    """Shown under the add-on in Preferences: whether scipy is there and how to install it."""

    bl_idname = __package__

    def draw(self, context):
        layout = self.layout
        if dependencies.scipy_available():
            import scipy

            layout.label(text=f"scipy {scipy.__version__} found: everything works.", icon="CHECKMARK")
        else:
            col = layout.column()
            col.alert = True
            _wrapped(col, "scipy is not installed for Blender's Python. Install it with: "
                     + dependencies.install_hint(), width=90, icon="ERROR")
            _wrapped(layout, dependencies.WORKS_WITHOUT + ".", width=90)


classes = (CAMNET_addon_preferences, VIEW3D_PT_camnet, VIEW3D_PT_camnet_targets, VIEW3D_PT_camnet_cameras,
           VIEW3D_PT_camnet_sphere, VIEW3D_PT_camnet_model, VIEW3D_PT_camnet_optimiser,
           VIEW3D_PT_camnet_ellipsoids)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
