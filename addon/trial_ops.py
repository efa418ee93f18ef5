"""Importing marker trials and fitting their weights."""

from __future__ import annotations

import threading

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    StringProperty,
)
from bpy_extras.io_utils import ImportHelper

from ..core.errors import ErgoReachError
from . import ids, workflow
from .reporting import poll_because, poll_object_mode, reports_errors

MARKER_PRESET_ITEMS = (
    ("auto", "Automatic", "The first preset whose labels the file has"),
    ("paper", "Paper", "R_ASIS, L_ASIS, SUPRASTERNALE, R_ACROMION, R_ELBOW, R_WRIST"),
    ("plug-in-gait", "Vicon Plug-in-Gait", "RASI, LASI, CLAV, RSHO, RELB, RWRA+RWRB"),
    ("isb", "ISB", "ASISr, ASISl, STER, ACRO_tip, EPICl+EPICm, STYLr+STYLu"),
    ("xsens", "Xsens MVN", "pRightASI, pLeftASI, pIJ, pRightAcromion, jRightElbow, jRightWrist"),
)
SCENARIO_ITEMS = (
    ("4", "Four Segments", "One weight per segment (the paper's eq. 14)"),
    ("7", "Seven Angles", "One weight per angle"),
)
CRITERION_ITEMS = (
    ("ALL", "Cross-Examine", "Fit with C1, C2 and C3 and keep the best overall (the paper's way)"),
    ("C1", "C1", "Mean angle error over the reach"),
    ("C2", "C2", "Mean one-step angle error"),
    ("C3", "C3", "Angle error at the last frame"),
)
METHOD_ITEMS = (
    ("fast", "Fast", "Least squares from several seeded starts"),
    ("anneal", "Annealing", "The paper's simulated annealing"),
)


class ERGOREACH_OT_import_trial(bpy.types.Operator, ImportHelper):
    """Import a marker trial (C3D, TRC, CSV, MVNX): landmark empties, the measured angles as an action on the mannequin"""

    bl_idname = ids.IMPORT_TRIAL
    bl_label = "Import Marker Trial"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.c3d;*.trc;*.csv;*.mvnx", options={"HIDDEN"})
    filepath: StringProperty(subtype="FILE_PATH", options={"SKIP_SAVE"})
    # Several files at once: picked in the file browser or dropped on the viewport together.
    directory: StringProperty(subtype="DIR_PATH", options={"SKIP_SAVE", "HIDDEN"})
    files: CollectionProperty(
        type=bpy.types.OperatorFileListElement, options={"SKIP_SAVE", "HIDDEN"}
    )
    markers: EnumProperty(
        name="Markers",
        items=MARKER_PRESET_ITEMS,
        default="auto",
        description="Marker label preset (auto: the first that fits the file)",
    )
    mapping: StringProperty(
        name="Mapping", description="Your own labels: NAME=LABEL,... (A+B for a midpoint)"
    )
    side: EnumProperty(
        name="Side",
        items=(
            ("right", "Right", "The right arm"),
            ("left", "Left", "Mirrored onto the model"),
            ("auto", "Auto", "The arm whose wrist travels farther"),
        ),
        default="right",
        description="The arm that reaches",
    )
    segment: IntProperty(
        name="Segment", min=0, default=0, description="Reach segment to use (0: the whole trial)"
    )
    filter_hz: FloatProperty(
        name="Low-pass (Hz)",
        min=0.0,
        default=6.0,
        description="Butterworth cutoff; 0 switches it off",
    )
    max_gap: IntProperty(
        name="Max Gap", min=0, default=10, description="Fill gaps up to this many frames"
    )
    cut: BoolProperty(
        name="Cut to Clean Stretch",
        default=False,
        description="Cut the trial to its longest stretch without unfillable gaps",
    )
    adjust_scene: BoolProperty(
        name="Set Scene Rate and Range",
        default=False,
        description="Set the scene's frame rate to the trial's and its range to the trial",
    )

    @classmethod
    def poll(cls, context) -> bool:
        return poll_object_mode(cls, context)

    def invoke(self, context, event):
        if self.filepath or len(self.files):  # dropped on the viewport: show the options first
            return context.window_manager.invoke_props_dialog(self, width=360)
        return ImportHelper.invoke(self, context, event)

    def paths(self) -> list[str]:
        """The files to import: every one picked or dropped, else ``filepath``."""
        from pathlib import Path

        names = [f.name for f in self.files if f.name]
        if names and self.directory:
            return [str(Path(self.directory) / n) for n in names]
        return [self.filepath] if self.filepath else []

    @reports_errors
    def execute(self, context):
        paths = self.paths()
        if not paths:
            raise ErgoReachError("no trial file given: pick one (File > Import > Marker Trial)")
        done, failed = [], []
        for path in paths:
            try:
                item, warnings = workflow.import_trial(
                    context,
                    path,
                    markers=self.markers,
                    mapping=self.mapping,
                    side=self.side,
                    segment=self.segment,
                    filter_hz=self.filter_hz,
                    max_gap=self.max_gap,
                    cut=self.cut,
                    adjust_scene=self.adjust_scene,
                    note_move=not done,  # the later files go onto the mannequin the first placed
                )
            except ErgoReachError as exc:
                if len(paths) == 1:
                    raise
                failed.append(str(exc))  # each file is all or nothing; the others still come in
                continue
            for w in warnings:
                self.report({"WARNING"}, f"{item.name}: {w}")
            done.append(f"{item.name} ({item.frames} frames at {item.rate:g} fps, {item.preset})")
        if not done:
            raise ErgoReachError(
                f"none of the {len(paths)} files was imported: " + "; ".join(failed)
            )
        for why in failed:
            self.report({"WARNING"}, f"not imported: {why}")  # an ERROR would raise in scripts
        self.report(
            {"INFO"},
            f"Imported {len(done)} of {len(paths)} files: " + "; ".join(done)
            if failed
            else "Imported " + "; ".join(done),
        )
        return {"FINISHED"}


class ERGOREACH_FH_trial(bpy.types.FileHandler):
    bl_idname = "ERGOREACH_FH_trial"
    bl_label = "ErgoReach marker trial"
    bl_import_operator = ids.IMPORT_TRIAL
    bl_file_extensions = ".c3d;.trc;.csv;.mvnx"

    @classmethod
    def poll_drop(cls, context) -> bool:
        return context.area is not None and context.area.type == "VIEW_3D"


SEARCH_ITEMS = (
    ("auto", "Auto", "A population search only when the fit's basins disagree (rugged criterion)"),
    ("local", "Local", "Only the starts' own basins: fastest; the result says if it may be local"),
    ("global", "Global", "Always add the population search: slowest, most thorough"),
)


class ERGOREACH_OT_fit_weights(bpy.types.Operator):
    """Fit the weights to a stored trial and write the prediction as a second action"""

    bl_idname = ids.FIT_WEIGHTS
    bl_label = "Fit Weights"
    bl_options = {"REGISTER", "UNDO"}

    trial: StringProperty(name="Trial", description="Stored trial (empty: the most recent)")
    scenario: EnumProperty(
        name="Scenario",
        items=SCENARIO_ITEMS,
        default="4",
        description="Four segment weights (eq. 14) or seven per-angle weights",
    )
    criterion: EnumProperty(
        name="Criterion",
        items=CRITERION_ITEMS,
        default="ALL",
        description="What the fit minimises (eqs 11-13); All is the paper's cross-examination",
    )
    method: EnumProperty(
        name="Method",
        items=METHOD_ITEMS,
        default="fast",
        description="Fast least squares, or the paper's simulated annealing",
    )
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the fit's random starts")
    starts: IntProperty(
        name="Starts", default=3, min=1, max=50, description="Seeded starts of the fast fitter"
    )
    search: EnumProperty(
        name="Search",
        items=SEARCH_ITEMS,
        default="auto",
        description="How hard the fast fitter looks beyond its starts' basins for a better optimum",
    )

    @classmethod
    def poll(cls, context) -> bool:
        return poll_because(
            cls,
            len(context.scene.ergoreach.trials) > 0,
            "Import a trial first (File > Import > Marker Trial)",
        )

    def _options(self) -> dict:
        return {
            "scenario": self.scenario,
            "criterion": self.criterion,
            "method": self.method,
            "seed": self.seed,
            "starts": self.starts,
            "search": self.search,
        }

    @reports_errors
    def execute(self, context):
        """Synchronous: scripts and background mode."""
        item, result = workflow.fit_trial(context, self.trial or None, **self._options())
        self._report_result(item, result)
        return {"FINISHED"}

    def invoke(self, context, event):
        from . import prefs

        if not self.properties.is_property_set("method"):
            self.method = prefs.get("fit_method")
        if bpy.app.background or context.window_manager is None or context.window is None:
            return self.execute(context)
        try:
            item = workflow.find_trial(context.scene, self.trial or None)
            workflow.require_trial_rig(item)
            problem = workflow.trial_problem(item)
            self._trial_name = item.name
        except ErgoReachError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._progress = {
            "fraction": 0.0,
            "best": float("nan"),
            "cancel": False,
            "out": None,
            "error": None,
        }
        progress = self._progress

        def report(fraction, best):
            progress["fraction"], progress["best"] = fraction, best
            return progress["cancel"]

        options = self._options()  # read here: the thread touches no Blender data at all

        def work():
            try:
                progress["out"] = workflow.run_fit(problem, callback=report, **options)
            except ErgoReachError as exc:
                progress["error"] = str(exc)
            except Exception as exc:  # a bug: say so in the UI instead of losing it in the thread
                import traceback

                traceback.print_exc()
                progress["error"] = f"the fit failed ({type(exc).__name__}: {exc}); see the console"

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        p = self._progress
        if event.type == "ESC":
            p["cancel"] = True
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}  # the view can be moved, the timeline scrubbed, while it runs
        context.window_manager.progress_update(int(100 * p["fraction"]))
        context.workspace.status_text_set(
            f"Fitting {self._trial_name}: best {p['best']:.3f} deg (Esc keeps it)"
        )
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        self._finish(context)
        if p["error"]:
            self.report({"ERROR"}, p["error"])
            return {"CANCELLED"}
        result, table = p["out"]
        # The view stayed usable meanwhile: look the trial up again, it may be gone.
        try:
            item = workflow.find_trial(context.scene, self._trial_name)
            workflow.store_fit(context, item, result, table)
        except ErgoReachError as exc:
            self.report({"ERROR"}, f"the fit finished but could not be stored: {exc}")
            return {"CANCELLED"}
        self._report_result(item, result, cancelled=p["cancel"])
        return {"FINISHED"}

    def cancel(self, context):
        self._progress["cancel"] = True
        self._thread.join()
        self._finish(context)

    def _finish(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def _report_result(self, item, result, cancelled=False):
        shares = ", ".join(f"{v:.0f}%" for v in result.segment_percent)
        how = (
            " (stopped early: best so far kept)"
            if cancelled or result.exit_reason == "callback"
            else ""
        )
        self.report(
            {"INFO"}, f"{item.name}: C1 {result.criteria['C1']:.2f} deg, shares {shares}{how}"
        )
        for note in result.notes:
            self.report({"WARNING"}, note)


class ERGOREACH_OT_show_action(bpy.types.Operator):
    """Show the measured or the predicted motion of a trial on its mannequin"""

    bl_idname = ids.SHOW_ACTION
    bl_label = "Show Trial Motion"
    bl_options = {"REGISTER", "UNDO"}

    trial: StringProperty(name="Trial", description="Stored trial (empty: the most recent)")
    which: EnumProperty(
        name="Motion",
        description="Which of the trial's motions the mannequin shows",
        items=(
            ("MEASURED", "Measured", "The measured angles"),
            ("PREDICTED", "Predicted", "The fitted prediction"),
        ),
    )

    @reports_errors
    def execute(self, context):
        from . import convert

        item = workflow.find_trial(context.scene, self.trial or None)
        action = item.measured_action if self.which == "MEASURED" else item.predicted_action
        obj = item.mannequin
        if obj is None or action is None:
            self.report({"ERROR"}, f"{item.name} has no {self.which.lower()} motion yet")
            return {"CANCELLED"}
        convert.assign_action(obj, action)
        return {"FINISHED"}


class ERGOREACH_OT_show_angle_curves(bpy.types.Operator):
    """Show the trial's measured and predicted angles (degrees, the paper's names and signs)
    together in the Graph Editor, and frame them"""

    bl_idname = ids.SHOW_ANGLE_CURVES
    bl_label = "Angle Curves"
    bl_options = {"REGISTER", "UNDO"}

    trial: StringProperty(name="Trial", description="Stored trial (empty: the most recent)")
    only_angles: BoolProperty(
        name="Only the Angles",
        default=True,
        description="Hide the other curves (bones, scores) while comparing",
    )

    @reports_errors
    def execute(self, context):
        from . import convert

        item = workflow.find_trial(context.scene, self.trial or None)
        obj = item.mannequin
        ad = obj.animation_data if obj is not None else None
        if ad is None or ad.action is None:
            raise ErgoReachError(f"{item.name} has no motion on a mannequin: import it again")
        shown = 0
        for fc in convert.read_fcurves(ad.action):
            angle = (
                fc.data_path.startswith('["ergoreach_')
                and "_theta" in fc.data_path
                and ("measured" in fc.data_path or "predicted" in fc.data_path)
            )
            fc.select = angle
            fc.hide = self.only_angles and not angle
            shown += angle
        for o in context.view_layer.objects:
            if o is not None:  # an object just removed, until the view layer updates
                o.select_set(o == obj)
        context.view_layer.objects.active = obj
        for area in context.screen.areas if context.screen else ():
            if area.type == "GRAPH_EDITOR":
                region = next(r for r in area.regions if r.type == "WINDOW")
                with context.temp_override(area=area, region=region):
                    bpy.ops.graph.view_selected()
        self.report(
            {"INFO"}, f"{shown} angle curves of {item.name} (measured and predicted, degrees)"
        )
        return {"FINISHED"}


class ERGOREACH_OT_remove_trial(bpy.types.Operator):
    """Remove a stored trial and its landmark empties (its actions stay, kept by a fake user,
    and so does the mannequin)"""

    bl_idname = ids.REMOVE_TRIAL
    bl_label = "Remove Trial"
    bl_options = {"REGISTER", "UNDO"}

    trial: StringProperty(name="Trial", description="Stored trial (empty: the active one)")

    @classmethod
    def poll(cls, context) -> bool:
        return poll_because(
            cls, len(context.scene.ergoreach.trials) > 0, "There is no trial to remove"
        )

    @reports_errors
    def execute(self, context):
        from . import rig

        settings = context.scene.ergoreach
        item = workflow.find_trial(context.scene, self.trial or None)
        name = item.name
        for action in (item.measured_action, item.predicted_action):
            if action is not None:
                action.use_fake_user = True
        if item.markers is not None:
            rig.remove_blocks([item.markers, *item.markers.children])
        index = settings.trials.find(name)
        settings.trials.remove(index)
        settings.active_trial = min(index, len(settings.trials) - 1)
        self.report({"INFO"}, f"Removed trial {name}")
        return {"FINISHED"}


class ERGOREACH_UL_trials(bpy.types.UIList):
    """The scene's trials: name, frames, and C1 once fitted"""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text=item.name, icon="ARMATURE_DATA" if item.mannequin else "ERROR")
        row.label(text=f"{item.frames} fr")
        row.label(text=f"C1 {item.c1:.2f}°" if item.fitted else "not fitted")


def _menu_import(self, context) -> None:
    self.layout.operator(
        ids.IMPORT_TRIAL, text="Marker Trial (ErgoReach) (.c3d, .trc, .csv, .mvnx)"
    )


classes = (
    ERGOREACH_OT_import_trial,
    ERGOREACH_FH_trial,
    ERGOREACH_OT_fit_weights,
    ERGOREACH_OT_show_action,
    ERGOREACH_OT_show_angle_curves,
    ERGOREACH_OT_remove_trial,
    ERGOREACH_UL_trials,
)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)


def unregister() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)
    _unregister_classes()
