"""Operators: thin wrappers that gather inputs, call core (through rig/convert) and report."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..core.errors import ErgoReachError
from ..core.linkage import Linkage
from . import convert, ids, rig, workflow
from .properties import SEX_ITEMS
from .reporting import NeedsMannequin, poll_object_mode, reports_errors


class ERGOREACH_OT_add_mannequin(bpy.types.Operator):
    """Add a seated mannequin whose right arm moves with the model's seven angles"""

    bl_idname = ids.ADD_MANNEQUIN
    bl_label = "Seated Mannequin (ErgoReach)"
    bl_options = {"REGISTER", "UNDO"}

    # Body measures are in metres whatever the scene's unit scale (the mannequin is scaled to
    # the scene's units), so they are plain numbers, not scene lengths.
    stature: FloatProperty(
        name="Stature (m)",
        default=1.75,
        min=0.5,
        max=3.0,
        description="Standing height in metres; segment lengths scale from it",
    )
    percentile: FloatProperty(
        name="Percentile",
        default=0.0,
        min=0.0,
        max=99.0,
        description="Stature percentile of the sex in ANSUR II (e.g. 5 or 95); 0: use the stature",
    )
    sex: EnumProperty(
        name="Sex",
        items=SEX_ITEMS,
        default="MALE",
        description="Segment proportions by sex (de Leva; ANSUR)",
    )
    seat_height: FloatProperty(
        name="Seat Height (m)",
        default=0.45,
        min=rig.SEAT_HEIGHTS[0],
        max=rig.SEAT_HEIGHTS[1],
        description="Seat surface above the floor, metres",
    )
    name: StringProperty(name="Name", default="Mannequin")
    l1: FloatProperty(
        name="Torso l1 (m)",
        default=0.0,
        min=0.0,
        description="Explicit link lengths in metres (all four, or 0 to use the stature)",
    )
    l2: FloatProperty(
        name="Clavicle l2 (m)", default=0.0, min=0.0, description="Suprasternale to acromion"
    )
    l3: FloatProperty(
        name="Upper Arm l3 (m)", default=0.0, min=0.0, description="Acromion to elbow"
    )
    l4: FloatProperty(name="Forearm l4 (m)", default=0.0, min=0.0, description="Elbow to wrist")
    alpha: FloatProperty(
        name="Clavicle Angle",
        default=0.0,
        min=0.0,
        subtype="ANGLE",
        description="Angle of the clavicle to the torso axis (0: the default)",
    )

    @classmethod
    def poll(cls, context) -> bool:
        return poll_object_mode(cls, context)

    @reports_errors
    def execute(self, context):
        lengths = (self.l1, self.l2, self.l3, self.l4)
        if any(lengths):
            if not all(lengths):
                raise ErgoReachError(
                    "give all four link lengths l1-l4, or none to scale from the stature"
                )
            linkage = Linkage(*lengths, **({"alpha": self.alpha} if self.alpha else {}))
        else:
            if self.percentile > 0:
                from ..core.linkage import stature_at_percentile

                self.stature = stature_at_percentile(self.sex, self.percentile)
            linkage = Linkage.from_stature(self.stature, self.sex, alpha=self.alpha or None)
        from ..core.rom import load_rom
        from . import prefs

        rom_file = prefs.get("rom_file")
        rom = load_rom(bpy.path.abspath(rom_file)) if rom_file else None  # before anything is made
        obj = rig.build_mannequin(
            context, linkage, self.stature, self.sex, self.seat_height, self.name
        )
        if rom is not None:
            convert.set_mannequin_rom(obj, rom)
        context.scene.ergoreach.last_mannequin = obj.name
        self.report(
            {"INFO"},
            f"Added {obj.name}: l1 {linkage.l1:.3f}, l2 {linkage.l2:.3f}, "
            f"l3 {linkage.l3:.3f}, l4 {linkage.l4:.3f} m",
        )
        for line in workflow.standing_in(context, obj):
            self.report({"WARNING"}, line)
        return {"FINISHED"}


class ERGOREACH_OT_load_range_of_motion(NeedsMannequin, bpy.types.Operator, ImportHelper):
    """Set the active mannequin's range of motion from a JSON file (as `python -m core rom
    --json` writes it)"""

    bl_idname = ids.LOAD_ROM
    bl_label = "Load Range of Motion"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    @reports_errors
    def execute(self, context):
        from ..core.rom import load_rom

        obj = workflow.require_mannequin(context, bones=False)  # its limits only
        convert.set_mannequin_rom(obj, load_rom(self.filepath))
        obj.ergoreach.use_limits = True
        self.report({"INFO"}, f"{obj.name}: range of motion from {self.filepath}")
        return {"FINISHED"}


class ERGOREACH_OT_save_range_of_motion(NeedsMannequin, bpy.types.Operator, ExportHelper):
    """Write the active mannequin's range of motion to a JSON file"""

    bl_idname = ids.SAVE_ROM
    bl_label = "Save Range of Motion"
    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    @reports_errors
    def execute(self, context):
        from ..core.rom import save_rom

        obj = workflow.require_mannequin(context, bones=False)  # its limits only
        was = obj.ergoreach.use_limits
        obj.ergoreach.use_limits = True  # read the table even while it is switched off
        try:
            save_rom(self.filepath, convert.mannequin_rom(obj))
        finally:
            obj.ergoreach.use_limits = was
        self.report({"INFO"}, f"Wrote {obj.name}'s range of motion to {self.filepath}")
        return {"FINISHED"}


class ERGOREACH_OT_reset_range_of_motion(NeedsMannequin, bpy.types.Operator):
    """Set the active mannequin's range of motion to the defaults (AAOS normative ranges, a
    backrest at 15 degrees)"""

    bl_idname = ids.RESET_ROM
    bl_label = "Default Range of Motion"
    bl_options = {"REGISTER", "UNDO"}

    @reports_errors
    def execute(self, context):
        from ..core.rom import default_rom

        obj = workflow.require_mannequin(context, bones=False)  # its limits only
        convert.set_mannequin_rom(obj, default_rom())
        obj.ergoreach.use_limits = True
        self.report({"INFO"}, f"{obj.name}: default range of motion")
        return {"FINISHED"}


def _menu_add(self, context) -> None:
    self.layout.operator(ids.ADD_MANNEQUIN, icon="ARMATURE_DATA")


classes = (
    ERGOREACH_OT_add_mannequin,
    ERGOREACH_OT_load_range_of_motion,
    ERGOREACH_OT_save_range_of_motion,
    ERGOREACH_OT_reset_range_of_motion,
)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.VIEW3D_MT_armature_add.append(_menu_add)


def unregister() -> None:
    bpy.types.VIEW3D_MT_armature_add.remove(_menu_add)
    _unregister_classes()
