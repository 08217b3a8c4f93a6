"""Optimise, Evaluate, Clear results (and Cancel for a running Optimise).

Thin: read the settings (the scene's, with the call's keyword arguments on top), let scene_io turn the scene
into core objects, run core, let scene_io write the result.  A user mistake is an InputError from either:
it is reported with ``self.report({'ERROR'}, ...)`` and the operator returns CANCELLED with the scene
untouched (nothing is written before the run has succeeded).

Optimise runs the method chosen in the settings (``method``): accuracy (cameras on a viewing sphere), stereo
(rigs in a room: the global search step by step, then the refinement as its last step) or detectability (one
call of the two-level search, about a second: always synchronous).  Accuracy and stereo invoked from the UI
are modal: a window timer, one optimiser step per TIMER event, progress in the status bar and the panel, ESC
(or the panel's Cancel) stops it and leaves the scene as it was; the timer is removed on every way out.  In
background mode, or called from a script (EXEC_DEFAULT), they run to the end.  Evaluate judges accuracy
networks only.
"""
from __future__ import annotations

import time

import bpy
import numpy as np
from bpy.types import Operator

from . import dependencies, properties, scene_io
from .core.errors import InputError

TICK_SECONDS = 0.01
PRIMING_SECONDS = 0.1          # ray casting per timer tick while a modal run primes its candidate lattice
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
    kind = "accuracy"            # accuracy, fewest: (unobservable, value); stereo: (infeasible?, objective or penalty)
    count = 0                    # fewest: the camera count being optimised
    n_max = 0
    stage = ""                   # before the optimiser runs (ray casting a candidate lattice)

    @classmethod
    def start(cls, method: str, kind: str = "accuracy"):
        cls.running, cls.cancel_requested = True, False
        cls.generation = cls.evaluations = cls.unobservable = cls.count = cls.n_max = 0
        cls.best, cls.started, cls.method, cls.kind = float("inf"), time.perf_counter(), method, kind
        cls.stage = ""

    @classmethod
    def update(cls, opt):
        cls.stage = getattr(opt, "stage", "")
        cls.generation, cls.evaluations = opt.nit, opt.nfev
        cls.best, cls.unobservable = opt.best_value, (opt.best_unobs if opt.best_x is not None else 0)
        cls.count, cls.n_max = getattr(opt, "count", 0), getattr(opt, "n_max", 0)

    @classmethod
    def stop(cls):
        cls.running = cls.cancel_requested = False

    @classmethod
    def _best(cls, long: bool) -> str:
        if cls.kind == "stereo":
            if not cls.generation and not np.isfinite(cls.best):
                return "…"
            return f"{cls.best:.4g}" if not cls.unobservable else f"infeasible (penalty {cls.best:.3g})"
        if np.isfinite(cls.best):
            return f"{cls.best:.4g}"
        if not cls.generation:
            return "…"
        return f"infeasible ({cls.unobservable} unobservable)" if long else "infeasible"

    @classmethod
    def rows(cls) -> list[tuple[str, str]]:
        rows = [("optimiser", cls.method)]
        if cls.stage:
            rows.append(("stage", cls.stage))
        if cls.kind == "fewest":
            rows.append(("cameras", f"{cls.count or '…'} (n max {cls.n_max or '…'})"))
        return rows + [("generation", f"{cls.generation}"), ("best", cls._best(False)),
                       ("evaluations", f"{cls.evaluations}"),
                       ("time", f"{time.perf_counter() - cls.started:.1f} s")]

    @classmethod
    def text(cls) -> str:
        what = {"stereo": "stereo ", "fewest": f"{cls.count} cameras, " if cls.count else ""}.get(cls.kind, "")
        if cls.stage:
            return f"camnet {cls.method}: {cls.stage}, {time.perf_counter() - cls.started:.1f} s"
        return (f"camnet {what}{cls.method}: generation {cls.generation}, best {cls._best(True)}, "
                f"{cls.evaluations} evaluations, {time.perf_counter() - cls.started:.1f} s")


def _optimiser_factory(name: str = "de-minimax"):
    """core.optimise.make_optimiser, or an InputError saying what to install when scipy is missing and the
    optimiser needs it (de-minimax; mga and random run on numpy alone)."""
    if name in ("de-minimax", "default") and not dependencies.scipy_available():
        raise InputError(f"Optimise needs scipy for the de-minimax optimiser; install it with: "
                         f"{dependencies.install_hint()} (or choose the mga, random or exchange optimiser)")
    try:
        from .core.optimise import make_optimiser
    except ImportError as exc:
        if dependencies.scipy_available():
            raise
        raise InputError(f"Optimise needs scipy ({exc}); install it with: {dependencies.install_hint()}") from None
    return make_optimiser


def _scipy_needed(exc: ImportError, what: str) -> InputError:
    """An ImportError of scipy as the user's to fix (what to install); anything else is re-raised."""
    if dependencies.scipy_available():
        raise exc
    return InputError(f"{what} needs scipy ({exc}); install it with: {dependencies.install_hint()}")


def _optimiser_error(exc: InputError, s) -> InputError:
    """core's optimiser error as the panel's: "Optimiser: ..." (unless it names the optimiser already), with
    where to fix it for exchange's needs (the lattice, aimed cameras, no lose-one)."""
    message = str(exc)
    if message.lower().startswith("optimiser"):
        return exc
    hint = ""
    if s.optimiser == "exchange":
        if not s.lattice:
            hint = " — turn on Placement > Candidate lattice"
        elif s.orientation == "FREE":
            hint = " — set Placement > Orientation to Aimed"
        elif s.lose_one and not s.fewest:
            hint = " — turn off Robustness > Judge by losing any one camera"
    return InputError(f"Optimiser: {message}{hint}")


class _SettingsOperator:
    """Shared by Optimise and Evaluate: the settings as (hidden, never remembered) keyword arguments."""

    @classmethod
    def poll(cls, context):  # shared by Optimise and Evaluate: never while an optimisation runs
        if Progress.running:
            cls.poll_message_set("A camnet optimisation is running (Esc cancels it)")
            return False
        return context.scene is not None

    def settings(self, context) -> scene_io.Settings:
        return properties.settings_from(context.scene, self)


class _CandidatePriming:
    """The first steps of a modal run on a candidate lattice with occluders: the candidates are ray-cast a few
    at a time (each step about PRIMING_SECONDS, so the UI stays live and Esc cancels), then the reachability
    check runs (on cached occlusion) and the run's optimiser takes over (``run.opt`` is replaced).  The numbers
    are those of the synchronous run, which does the same work in one go (scene_io.optimise_inputs)."""

    nit = nfev = best_unobs = 0
    best_value = float("inf")
    best_x = None
    done = False

    def __init__(self, run):
        self.run, self.name = run, run.s.optimiser
        self.centres = run.inputs.pending_candidates
        self.i = 0
        self.stage = f"ray casting candidates 0/{len(self.centres)}"

    def step(self):
        model, t0 = self.run.inputs.model, time.perf_counter()
        while self.i < len(self.centres):          # at least one candidate a step
            model.prime_occlusion(self.centres[self.i:self.i + 1])
            self.i += 1
            if time.perf_counter() - t0 >= PRIMING_SECONDS:
                break
        self.stage = f"ray casting candidates {self.i}/{len(self.centres)}"
        if self.i >= len(self.centres):
            self.run.inputs.problem.check_reachable()
            self.run.inputs.pending_candidates = None
            self.run.opt = self.run.build_optimiser()


class _AccuracyRun:
    """Accuracy: cameras in the search space (the viewing sphere or a region), one optimiser generation per
    step.  Judged by the whole network or, with lose_one, by its worst case after losing any one camera
    (core.analysis.LoseOneCamera); with fewest, core.analysis.FewestSearch steps through the counts instead
    (as batch's "fewest", which ignores lose_one)."""

    kind = "accuracy"

    def __init__(self, operator, context, s, modal: bool = False):
        self._factory = _optimiser_factory(s.optimiser)
        self.operator, self.s = operator, s
        self.kind = "fewest" if s.fewest else "accuracy"
        self.inputs = scene_io.optimise_inputs(context.scene, context.view_layer, s, defer_candidates=modal)
        if self.inputs.pending_candidates is not None:
            self.opt = _CandidatePriming(self)   # steps first through the candidates, then becomes the optimiser
        else:
            self.opt = self.build_optimiser()

    def build_optimiser(self):
        s, problem = self.s, self.inputs.problem
        budget = dict(max_evaluations=s.max_evaluations or None, max_seconds=s.max_seconds or None)
        try:
            if s.fewest:
                from .core.analysis import FewestSearch

                opt = FewestSearch(problem, s.fewest_sigma, s.fewest_n_max, s.optimiser, seed=s.seed,
                                   full_curve=s.fewest_full_curve, **budget)
                opt.optimiser             # the first count's optimiser now: a bad budget is reported at once
                return opt
            target = problem
            if s.lose_one:
                from .core.analysis import LoseOneCamera

                target = LoseOneCamera(problem)
            # exchange builds its candidate table here (one single-camera evaluation per candidate)
            return self._factory(target, s.optimiser, seed=s.seed, **budget)
        except InputError as exc:
            raise _optimiser_error(exc, s) from None

    def finish(self, context, wall_start: float):
        op, s, inputs, opt = self.operator, self.s, self.inputs, self.opt
        problem = inputs.problem
        fewest = None
        if s.fewest:
            fewest = opt.result()
            best = opt.best_row()
            problem = type(problem)(problem.model, problem.sphere, best.count, problem.intrinsics,
                                    problem.free_orientation)
            x = best.x
            record = {"name": s.optimiser, "seed": s.seed, "evaluations": int(opt.nfev), "generations": int(opt.nit),
                      "message": fewest.message, "judged_by": "max_eigenvalue, for the fewest cameras"}
        else:
            res = opt.result()
            if res.x is None:
                op.report({"ERROR"}, "Optimiser: it evaluated no network (raise max evaluations or max seconds)")
                return {"CANCELLED"}
            x = res.x
            record = {"name": res.method, "seed": s.seed, "evaluations": int(res.nfev), "generations": int(res.nit),
                      "seconds": float(res.seconds), "success": bool(res.success), "message": res.message,
                      "judged_by": "worst case after losing any one camera" if s.lose_one else "the whole network"}
        record["wall_seconds"] = time.perf_counter() - wall_start
        if inputs.model.occluder is not None:             # as batch records it
            st = inputs.model.occlusion_stats
            record["occlusion"] = {"centres_ray_cast": int(st["centres_ray_cast"]), "segments": int(st["segments"]),
                                   "seconds": round(float(st["seconds"]), 3)}
        result = problem.result(x)
        rotation, center = problem.network(x)
        xs = problem.camera_params(x)            # on a lattice: the nodes actually used (as batch reports them)
        on_sphere = problem.on_sphere            # aimed cameras on the sphere (or a lattice of it): (α, β)
        names = [f"camnet camera {i + 1}" for i in range(problem.count)]
        cameras = [scene_io.PlacedCamera(names[i], rotation[i], center[i], xs[i, 0] if on_sphere else None,
                                         xs[i, 1] if on_sphere else None, xs[i].tolist())
                   for i in range(problem.count)]
        analyses = scene_io.network_analyses(inputs.model, rotation, center, inputs.intrinsics, s, names)
        run = scene_io.Run("optimise", s, inputs.targets, inputs.model, result, intrinsics=inputs.intrinsics,
                           template=inputs.template, cameras=cameras, sphere=problem.sphere, record=record,
                           target_objects=inputs.target_objects, free_orientation=problem.free_orientation,
                           analyses=analyses, fewest=scene_io.fewest_numbers(fewest) if fewest is not None else None)
        scene_io.write_result(context.scene, run)
        if fewest is not None and fewest.count is None:
            op.report({"WARNING"}, f"camnet: {fewest.message}; drew the best network found ({problem.count} cameras)")
        elif result.unobservable:
            op.report({"WARNING"}, f"camnet: no feasible network found: {result.unobservable} of "
                                   f"{len(inputs.targets)} targets unobservable ({record['message']})")
        elif fewest is not None:
            op.report({"INFO"}, f"camnet: {fewest.message}; {result.criterion} = {result.value:.4g} "
                                f"({record['evaluations']} evaluations)")
        else:
            op.report({"INFO"}, f"camnet: {result.criterion} = {result.value:.4g} with {problem.count} cameras "
                                f"({record['evaluations']} evaluations, {record['seconds']:.1f} s)")
        return {"FINISHED"}


class _StereoRun:
    """Stereo: the global search one generation per step (de-minimax without its polish: the problem has
    no per-target values), then problem.refine as the last step (core.stereo.optimise's sequence)."""

    kind = "stereo"

    def __init__(self, operator, context, s):
        self.operator, self.s = operator, s
        if s.optimiser == "exchange" and s.stereo_problem != "BASELINE":
            raise InputError("Optimiser: exchange chooses accuracy cameras from a candidate lattice; stereo rigs "
                             "need de-minimax, mga or random")
        try:
            make_optimiser = _optimiser_factory(s.optimiser)
            self.inputs = scene_io.stereo_inputs(context.scene, context.view_layer, s)
        except ImportError as exc:
            raise _scipy_needed(exc, "Stereo") from None
        if s.stereo_refine and s.stereo_refine_evaluations < 1:
            raise InputError(f"Stereo optimiser: refine evaluations must be a whole number ≥ 1, got "
                             f"{s.stereo_refine_evaluations}")
        self.opt = None
        if s.stereo_problem != "BASELINE":
            options = {"polish": False} if s.optimiser in ("de-minimax", "default") else {}
            self.opt = make_optimiser(self.inputs.problem, s.optimiser, seed=s.seed,
                                      max_evaluations=s.max_evaluations or scene_io.STEREO_DEFAULT_EVALUATIONS,
                                      max_seconds=s.max_seconds or None, **options)

    def finish(self, context, wall_start: float):
        from .core import stereo as st

        op, s, inputs = self.operator, self.s, self.inputs
        problem = inputs.problem
        if self.opt is None:                       # baseline: the placement itself, no search
            x = st.baseline_x(problem)
            record = {"name": "baseline", "evaluations": 1, "wall_seconds": time.perf_counter() - wall_start}
        else:
            res = self.opt.result()
            if res.x is None:
                op.report({"ERROR"}, "Optimiser: it evaluated no network (raise max evaluations or max seconds)")
                return {"CANCELLED"}
            x = res.x
            record = {"name": res.method, "seed": s.seed, "evaluations": int(res.nfev), "generations": int(res.nit),
                      "seconds": float(res.seconds), "success": bool(res.success), "message": res.message,
                      "refined": False, "refine_evaluations": 0, "search_x": [float(v) for v in x]}
            if s.stereo_refine:
                t0 = time.perf_counter()
                ref = problem.refine(x, max_evaluations=s.stereo_refine_evaluations)
                x = ref.x
                record.update(refined=bool(ref.improved), refine_evaluations=int(ref.nfev),
                              refine_seconds=time.perf_counter() - t0, refine_message=ref.message,
                              evaluations=int(res.nfev + ref.nfev))
            record["wall_seconds"] = time.perf_counter() - wall_start
        result = problem.result(x)
        run = scene_io.StereoRun(s, inputs, np.asarray(x, dtype=float), result, record)
        scene_io.write_stereo_result(context.scene, run)
        if result.feasible:
            op.report({"INFO"}, f"camnet stereo: {len(result.rigs)} rigs, objective {result.objective:.4g}, every "
                                f"requirement met ({record['evaluations']} evaluations)")
        else:
            op.report({"WARNING"}, f"camnet stereo: {len(result.rigs)} rigs placed, but {result.violations} "
                                   "constraint items are not met (see the panel)")
        return {"FINISHED"}


class CAMNET_OT_optimise(_SettingsOperator, Operator):
    """Run the chosen method: place cameras on the viewing sphere (accuracy, with uncertainty ellipsoids), the
    fewest cameras on the best circle (detectability) or stereo rigs in the room (stereo); replaces the
    previous camnet result"""

    bl_idname = "camnet.optimise"
    bl_label = "Optimise"
    bl_options = {"REGISTER", "UNDO"}

    # ---------------------------------------------------------------- the run
    def _prepare(self, context, modal: bool = False):
        """The run (accuracy or stereo) ready to step, or None after reporting the user's mistake."""
        try:
            s = self.settings(context)
            if s.method not in ("ACCURACY", "STEREO"):
                raise InputError(f"Method: must be ACCURACY, DETECTABILITY or STEREO, got {s.method!r}")
            if s.method == "STEREO":
                return _StereoRun(self, context, s)
            return _AccuracyRun(self, context, s, modal=modal)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return None

    def _finish(self, context, run, wall_start: float):
        try:
            return run.finish(context, wall_start)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}

    def _detectability(self, context):
        """One call of the two-level search (about a second): synchronous from the UI too."""
        wall = time.perf_counter()
        try:
            s = self.settings(context)
            try:
                inputs = scene_io.detectability_inputs(context.scene, context.view_layer, s)
                result = scene_io.detectability_search(inputs, s)
            except ImportError as exc:
                raise _scipy_needed(exc, "Detectability") from None
            record = {"name": "two-level search", "seconds": float(result.seconds),
                      "evaluations": int(result.evaluations), "wall_seconds": time.perf_counter() - wall}
            scene_io.write_detectability_result(context.scene, scene_io.DetectabilityRun(s, inputs, result, record))
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if result.feasible:
            self.report({"INFO"}, f"camnet detectability: N_cm* = {result.n_cameras}, γ* = {result.gamma:.2f}°, "
                                  f"G = {result.G:.4f}, J_dt = {result.J:.4f} ({result.seconds:.1f} s)")
        else:
            self.report({"WARNING"}, f"camnet detectability: {result.message}; drew {result.best_n_cameras} cameras "
                                     f"at γ = {result.best_gamma:.2f}°")
        return {"FINISHED"}

    def execute(self, context):
        if self.settings(context).method == "DETECTABILITY":
            return self._detectability(context)
        wall = time.perf_counter()
        run = self._prepare(context)
        if run is None:
            return {"CANCELLED"}
        try:
            while run.opt is not None and not run.opt.done:
                run.opt.step()
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return self._finish(context, run, wall)

    # ---------------------------------------------------------------- modal, from the UI
    def invoke(self, context, event):
        if bpy.app.background or context.window is None or self.settings(context).method == "DETECTABILITY":
            return self.execute(context)
        wall = time.perf_counter()
        run = self._prepare(context, modal=True)
        if run is None:
            return {"CANCELLED"}
        if run.opt is None:                        # nothing to search (stereo baseline)
            return self._finish(context, run, wall)
        self._run, self._wall = run, wall
        wm = context.window_manager
        self._timer = wm.event_timer_add(TICK_SECONDS, window=context.window)
        self._workspace = context.workspace
        wm.modal_handler_add(self)
        Progress.start(run.opt.name, run.kind)
        self._show_progress(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if (event.type == "ESC" and event.value == "PRESS") or Progress.cancel_requested:
            self._cleanup(context)
            self.report({"INFO"}, "camnet: optimisation cancelled; the scene is unchanged")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        run = self._run
        try:
            run.opt.step()
        except InputError as exc:
            self._cleanup(context)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except BaseException:
            self._cleanup(context)
            raise
        Progress.update(run.opt)
        if not run.opt.done:
            self._show_progress(context)
            return {"RUNNING_MODAL"}
        self._cleanup(context)
        return self._finish(context, run, self._wall)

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

    def execute(self, context):
        try:
            s = self.settings(context)
            if s.method != "ACCURACY":
                raise InputError(f"Evaluate judges accuracy networks only (method is {s.method.lower()}): switch "
                                 "Method to Accuracy, or use Optimise")
            inputs = scene_io.evaluate_inputs(context.scene, context.view_layer, s)
            result = scene_io.evaluate(inputs)
            analyses = scene_io.network_analyses(inputs.model, inputs.rotation, inputs.center, inputs.intrinsics, s,
                                                 [c.name for c in inputs.cameras])
            run = scene_io.Run("evaluate", s, inputs.targets, inputs.model, result, user_cameras=inputs.cameras,
                               target_objects=inputs.target_objects, analyses=analyses)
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


class CAMNET_OT_add_pivot(Operator):
    """Add a stereo pivot: an empty at the 3D cursor with one zone (radius 0.25 m, 500 px/m inside, 150 beyond)
    in the pivot collection (a new collection 'Pivots' when none is chosen)"""

    bl_idname = "camnet.add_pivot"
    bl_label = "Add pivot"
    bl_options = {"REGISTER", "UNDO"}

    radius: bpy.props.FloatProperty(name="Zone radius", default=0.25, min=0.0, subtype="DISTANCE")
    inner: bpy.props.FloatProperty(name="Requirement inside (px/m)", default=500.0, min=0.0)
    outer: bpy.props.FloatProperty(name="Requirement beyond (px/m)", default=150.0, min=0.0)

    def execute(self, context):
        scene = context.scene
        props = scene.camnet
        coll = props.stereo_pivots
        if coll is None:
            coll = bpy.data.collections.new("Pivots")
            scene.collection.children.link(coll)
            props.stereo_pivots = coll
        obj = bpy.data.objects.new("Pivot", None)
        obj.empty_display_type = "PLAIN_AXES"
        obj.empty_display_size = 0.1
        obj.location = scene.cursor.location
        obj[scene_io.RADII_PROPERTY] = [float(self.radius)]
        obj[scene_io.REQUIREMENTS_PROPERTY] = [float(self.inner), float(self.outer)]
        coll.objects.link(obj)
        self.report({"INFO"}, f"camnet: pivot '{obj.name}' added to '{coll.name}'")
        return {"FINISHED"}


class CAMNET_OT_add_frequency(Operator):
    """Give the detectability objects that have none a frequency custom property (1), to edit in the panel"""

    bl_idname = "camnet.add_frequency"
    bl_label = "Add frequencies"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            objects = scene_io.gather_detectable(context.scene, context.view_layer,
                                                 properties.settings_from(context.scene))
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        added = [o for o in objects if scene_io.FREQUENCY_PROPERTY not in o.keys()]
        for obj in added:
            obj[scene_io.FREQUENCY_PROPERTY] = 1.0
        self.report({"INFO"}, f"camnet: frequency 1 given to {len(added)} object{'s' if len(added) != 1 else ''}")
        return {"FINISHED"} if added else {"CANCELLED"}


classes = (CAMNET_OT_optimise, CAMNET_OT_cancel, CAMNET_OT_evaluate, CAMNET_OT_clear, CAMNET_OT_add_pivot,
           CAMNET_OT_add_frequency)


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
