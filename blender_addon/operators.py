"""Optimise, Evaluate, Clear results (and Cancel for a running Optimise).

Thin: read the settings (the scene's, with the call's keyword arguments on top), let scene_io turn the scene
into core objects, run core, let scene_io write the result.  A user mistake is an InputError from either:
it is reported with ``self.report({'ERROR'}, ...)`` and the operator returns CANCELLED with the scene
untouched (nothing is written before the run has succeeded).

Optimise invoked from the UI is modal: a window timer, one optimiser step per TIMER event, progress in the
status bar and the panel, ESC (or the panel's Cancel) stops it and leaves the scene as it was; the timer is
removed on every way out.  In background mode, or called from a script (EXEC_DEFAULT), it runs to the end.
"""
from __future__ import annotations

import time

import bpy
import numpy as np
from bpy.types import Operator

from . import dependencies, properties, scene_io
from .core.errors import InputError

TICK_SECONDS = 0.01
PROGRESS_SECONDS = 0.25


class Progress:
    """The running modal Optimise, for the panel and the Cancel operator (one at a time)."""

    running = False
    cancel_requested = False
    generation = 0
    evaluations = 0
    best = float("inf")
    unobservable = 0
    started = 0.0
    method = ""

    @classmethod
    def start(cls, method: str):
        cls.running, cls.cancel_requested = True, False
        cls.generation = cls.evaluations = cls.unobservable = 0
        cls.best, cls.started, cls.method = float("inf"), time.perf_counter(), method

    @classmethod
    def update(cls, opt):
        cls.generation, cls.evaluations = opt.nit, opt.nfev
        cls.best, cls.unobservable = opt.best_value, (opt.best_unobs if opt.best_x is not None else 0)

    @classmethod
    def stop(cls):
        cls.running = cls.cancel_requested = False

    @classmethod
    def rows(cls) -> list[tuple[str, str]]:
        best = f"{cls.best:.4g}" if np.isfinite(cls.best) else ("infeasible" if cls.generation else "…")
        return [("optimiser", cls.method), ("generation", f"{cls.generation}"), ("best", best),
                ("evaluations", f"{cls.evaluations}"),
                ("time", f"{time.perf_counter() - cls.started:.1f} s")]

    @classmethod
    def text(cls) -> str:
        best = f"{cls.best:.4g}" if np.isfinite(cls.best) else (
            f"infeasible ({cls.unobservable} unobservable)" if cls.generation else "…")
        return (f"camnet {cls.method}: generation {cls.generation}, best {best}, {cls.evaluations} evaluations, "
                f"{time.perf_counter() - cls.started:.1f} s")


def _optimiser_factory():
    """core.optimise.make_optimiser, or an InputError saying what to install when scipy is missing."""
    try:
        from .core.optimise import make_optimiser
    except ImportError as exc:
        if dependencies.scipy_available():
            raise
        raise InputError(f"Optimise needs scipy ({exc}); install it with: {dependencies.install_hint()}") from None
    return make_optimiser


class _SettingsOperator:
    """Shared by Optimise and Evaluate: the settings as (hidden, never remembered) keyword arguments."""

    def settings(self, context) -> scene_io.Settings:
        return properties.settings_from(context.scene, self)


class CAMNET_OT_optimise(_SettingsOperator, Operator):
    """Place the chosen number of cameras on the viewing sphere so that the targets are measured most
    accurately, and draw the uncertainty ellipsoid of every target (replaces the previous camnet result)"""

    bl_idname = "camnet.optimise"
    bl_label = "Optimise"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if Progress.running:
            cls.poll_message_set("A camnet optimisation is running (Esc cancels it)")
            return False
        return context.scene is not None

    # ---------------------------------------------------------------- the run
    def _prepare(self, context):
        """(settings, inputs, optimiser) or None after reporting the user's mistake."""
        try:
            make_optimiser = _optimiser_factory()
            s = self.settings(context)
            inputs = scene_io.optimise_inputs(context.scene, context.view_layer, s)
            opt = make_optimiser(inputs.problem, s.optimiser, seed=s.seed, max_evaluations=s.max_evaluations or None,
                                 max_seconds=s.max_seconds or None)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return None
        return s, inputs, opt

    def _finish(self, context, s, inputs, opt, wall_start: float):
        res = opt.result()
        if res.x is None:
            self.report({"ERROR"}, "Optimiser: it evaluated no network (raise max evaluations or max seconds)")
            return {"CANCELLED"}
        problem = inputs.problem
        result = problem.result(res.x)
        rotation, center = problem.network(res.x)
        xs = np.asarray(res.x).reshape(problem.count, 2)
        cameras = [scene_io.PlacedCamera(f"camnet camera {i + 1}", rotation[i], center[i], xs[i, 0], xs[i, 1])
                   for i in range(problem.count)]
        record = {"name": res.method, "seed": s.seed, "evaluations": int(res.nfev), "generations": int(res.nit),
                  "seconds": float(res.seconds), "wall_seconds": time.perf_counter() - wall_start,
                  "success": bool(res.success), "message": res.message}
        run = scene_io.Run("optimise", s, inputs.targets, inputs.model, result, intrinsics=inputs.intrinsics,
                           template=inputs.template, cameras=cameras, sphere=inputs.sphere, record=record,
                           target_objects=inputs.target_objects)
        try:
            scene_io.write_result(context.scene, run)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if result.unobservable:
            self.report({"WARNING"}, f"camnet: no feasible network found: {result.unobservable} of "
                                     f"{len(inputs.targets)} targets unobservable ({res.message})")
        else:
            self.report({"INFO"}, f"camnet: {result.criterion} = {result.value:.4g} with {problem.count} cameras "
                                  f"({res.nfev} evaluations, {res.seconds:.1f} s)")
        return {"FINISHED"}

    def execute(self, context):
        wall = time.perf_counter()
        prepared = self._prepare(context)
        if prepared is None:
            return {"CANCELLED"}
        s, inputs, opt = prepared
        try:
            while not opt.done:
                opt.step()
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return self._finish(context, s, inputs, opt, wall)

    # ---------------------------------------------------------------- modal, from the UI
    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        wall = time.perf_counter()
        prepared = self._prepare(context)
        if prepared is None:
            return {"CANCELLED"}
        self._prepared, self._wall = prepared, wall
        wm = context.window_manager
        self._timer = wm.event_timer_add(TICK_SECONDS, window=context.window)
        self._workspace = context.workspace
        wm.modal_handler_add(self)
        Progress.start(prepared[2].name)
        self._show_progress(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if (event.type == "ESC" and event.value == "PRESS") or Progress.cancel_requested:
            self._cleanup(context)
            self.report({"INFO"}, "camnet: optimisation cancelled; the scene is unchanged")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        s, inputs, opt = self._prepared
        try:
            opt.step()
        except InputError as exc:
            self._cleanup(context)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except BaseException:
            self._cleanup(context)
            raise
        Progress.update(opt)
        if not opt.done:
            self._show_progress(context)
            return {"RUNNING_MODAL"}
        self._cleanup(context)
        return self._finish(context, s, inputs, opt, self._wall)

    def cancel(self, context):
        """Blender ends the modal run (file loaded, window closed): remove the timer, write nothing."""
        self._cleanup(context)

    def _show_progress(self, context):
        """Status bar and sidebar, at most every PROGRESS_SECONDS (redraws cost more than a step)."""
        now = time.perf_counter()
        if now - getattr(self, "_shown", 0.0) < PROGRESS_SECONDS:
            return
        self._shown = now
        if self._workspace is not None:
            self._workspace.status_text_set(Progress.text() + "  —  Esc to cancel")
        _redraw_panels(context)

    def _cleanup(self, context):
        timer = getattr(self, "_timer", None)
        if timer is not None:
            context.window_manager.event_timer_remove(timer)
            self._timer = None
        workspace = getattr(self, "_workspace", None)
        if workspace is not None:
            try:
                workspace.status_text_set(None)
            except ReferenceError:
                pass
            self._workspace = None
        Progress.stop()
        _redraw_panels(context)


def _redraw_panels(context):
    """Redraw the sidebars only: the viewport itself does not change while the optimiser runs."""
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if area.type == "VIEW_3D":
            for region in area.regions:
                if region.type == "UI":
                    region.tag_redraw()


class CAMNET_OT_cancel(Operator):
    """Stop the running camnet optimisation; the scene stays as it was before it started"""

    bl_idname = "camnet.cancel"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context):
        return Progress.running

    def execute(self, context):
        Progress.cancel_requested = True
        return {"FINISHED"}


class CAMNET_OT_evaluate(_SettingsOperator, Operator):
    """Judge cameras you already have (the selected cameras, or a collection's) and draw the uncertainty
    ellipsoid of every target (replaces the previous camnet result; your cameras are not changed)"""

    bl_idname = "camnet.evaluate"
    bl_label = "Evaluate"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if Progress.running:
            cls.poll_message_set("A camnet optimisation is running (Esc cancels it)")
            return False
        return context.scene is not None

    def execute(self, context):
        try:
            s = self.settings(context)
            inputs = scene_io.evaluate_inputs(context.scene, context.view_layer, s)
            result = scene_io.evaluate(inputs)
            run = scene_io.Run("evaluate", s, inputs.targets, inputs.model, result, user_cameras=inputs.cameras,
                               target_objects=inputs.target_objects)
            scene_io.write_result(context.scene, run)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        value = f"{result.value:.4g}" if np.isfinite(result.value) else f"infeasible ({result.unobservable} unobservable)"
        self.report({"INFO"}, f"camnet: {len(inputs.cameras)} cameras, {result.criterion} = {value}")
        return {"FINISHED"}


class CAMNET_OT_clear(Operator):
    """Remove the camnet result (its cameras, ellipsoids and collection); nothing else is touched"""

    bl_idname = "camnet.clear"
    bl_label = "Clear results"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and not Progress.running

    def execute(self, context):
        removed = scene_io.clear_results(context.scene)
        if not removed:
            self.report({"INFO"}, "camnet: no result to clear")
            return {"CANCELLED"}
        self.report({"INFO"}, "camnet: result cleared")
        return {"FINISHED"}


classes = (CAMNET_OT_optimise, CAMNET_OT_cancel, CAMNET_OT_evaluate, CAMNET_OT_clear)


def register():
    shared = properties.operator_annotations()
    for cls in (CAMNET_OT_optimise, CAMNET_OT_evaluate):
        cls.__annotations__ = dict(shared)
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    Progress.stop()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
