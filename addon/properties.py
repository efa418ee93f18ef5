"""Add-on data on Blender IDs: one PointerProperty per ID type (Scene.ergoreach, Object.ergoreach)."""

from __future__ import annotations

import math

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core.kinematics import ANGLE_NAMES
from ..core.rom import default_rom
from . import convert

#: Which hand reaches: the choice of the bake operator, the sidebar and the Design Check. The
#: numbers are what a .blend stores of the sidebar's choice (its items were once Auto, Right,
#: Left): a saved file keeps its hand.
HAND_ITEMS = (
    ("RIGHT", "Right", "The right hand reaches", 1),
    ("LEFT", "Left", "The left hand reaches: the right-arm model mirrored, same limits", 2),
    ("AUTO", "Auto", "The hand on the target's side (a trial's own side)", 0),
)

_ROM = default_rom()

SEX_ITEMS = (
    ("MALE", "Male", "Male segment proportions"),
    ("FEMALE", "Female", "Female segment proportions"),
)


def _field_hand(props) -> str:
    """The arm the angle fields show: the chosen one (the right on rigs without a mirrored left
    arm)."""
    obj = props.id_data
    return props.pose_hand if convert.has_mirrored_left(obj) else "RIGHT"


def _angle_getter(i: int):
    def get(self) -> float:
        obj = self.id_data
        if not self.is_mannequin or obj.pose is None or convert.missing_bones(obj):
            return 0.0  # drawn on every redraw: the operators say what is missing
        return float(convert.get_angles(obj, _field_hand(self))[i])

    return get


def _angle_setter(i: int):
    def set_(self, value: float) -> None:
        obj = self.id_data
        if not self.is_mannequin or obj.pose is None or convert.missing_bones(obj):
            return
        hand = _field_hand(self)
        theta = convert.get_angles(obj, hand)
        rom = convert.mannequin_rom(obj, hand)
        if rom is not None:  # the sidebar fields stop at the range of motion (its signs)
            value = min(max(value, rom.lower[i]), rom.upper[i])
        theta[i] = value
        convert.set_angles(obj, theta, hand)

    return set_


def _angle(i: int) -> FloatProperty:
    return FloatProperty(
        name=f"θ{i + 1} {ANGLE_NAMES[i]}",
        description=(
            f"The paper's θ{i + 1}, {ANGLE_NAMES[i]}. Its sign follows the right-hand rule "
            "about the model's axes (X right, Y forward, Z up), not clinical conventions"
        ),
        subtype="ANGLE",
        unit="ROTATION",
        get=_angle_getter(i),
        set=_angle_setter(i),
    )


def _sync_limits(self, context) -> None:
    if self.is_mannequin:
        convert.sync_limit_constraints(self.id_data)


#: The narrowest range (rad) a limit pushed by the other keeps: 0.1 deg.
LIMIT_GAP = math.radians(0.1)


def _mend_limits(props, edited: str) -> None:
    """Keep each angle's limits a range: a bound moved onto or past the other pushes it on to
    :data:`LIMIT_GAP` beyond (the one ``edited``, ``'lower'`` or ``'upper'``, wins), and a bound
    that is not a number
    goes back to its default. Otherwise every bake and angle field refused the mannequin."""
    lower, upper = list(props.limit_lower), list(props.limit_upper)
    was = (lower[:], upper[:])
    for i in range(7):
        if not math.isfinite(lower[i]):
            lower[i] = _ROM.lower[i]
        if not math.isfinite(upper[i]):
            upper[i] = _ROM.upper[i]
        if lower[i] >= upper[i]:  # a range needs some width: LIMIT_GAP
            if edited == "lower":
                upper[i] = lower[i] + LIMIT_GAP
            else:
                lower[i] = upper[i] - LIMIT_GAP
    # Blender calls a vector's update on every assignment, changed or not: assign only the
    # bounds that changed, the other side first, so the nested update finds it mended
    for name, now, before in (("limit_upper", upper, was[1]), ("limit_lower", lower, was[0]))[
        :: 1 if edited == "lower" else -1
    ]:
        if now != before:
            setattr(props, name, now)


def _lower_changed(self, context) -> None:
    _mend_limits(self, "lower")
    _sync_limits(self, context)


def _upper_changed(self, context) -> None:
    _mend_limits(self, "upper")
    _sync_limits(self, context)


def _get_show_zones(self) -> bool:
    return bool(self.id_data.get(convert.SHOW_ZONES_KEY, 0))


def _set_show_zones(self, value: bool) -> None:
    self.id_data[convert.SHOW_ZONES_KEY] = int(bool(value))
    self.id_data.update_tag()


class ERGOREACH_PG_object(bpy.types.PropertyGroup):
    """A mannequin's anthropometry; the seven angles are views of its pose bones."""

    is_mannequin: BoolProperty(
        name="Is Mannequin", default=False, description="This armature is an ErgoReach mannequin"
    )
    pose_hand: EnumProperty(
        name="Arm",
        items=(
            ("RIGHT", "Right Arm", "The angle fields show and pose the right arm"),
            (
                "LEFT",
                "Left Arm",
                "The angle fields show and pose the left arm, in the mirrored model's signs",
            ),
        ),
        default="RIGHT",
        description="Which arm the seven angle fields show (the torso is shared)",
    )
    rig_version: IntProperty(
        name="Rig Version",
        default=0,
        description="How the mannequin's rig was built (2 and later: a mirrored left-arm chain "
        "that can reach)",
    )
    stature: FloatProperty(name="Stature (m)", default=1.75, description="Standing height, metres")
    sex: EnumProperty(
        name="Sex", items=SEX_ITEMS, default="MALE", description="Segment proportions by sex"
    )
    seat_height: FloatProperty(
        name="Seat Height (m)", default=0.45, description="Seat surface above the floor, metres"
    )
    pelvis_height: FloatProperty(name="Pelvis Height (m)", description="L5/S1 above the floor")
    l1: FloatProperty(name="Torso l1 (m)", description="L5/S1 to suprasternale")
    l2: FloatProperty(name="Clavicle l2 (m)", description="Suprasternale to acromion")
    l3: FloatProperty(name="Upper Arm l3 (m)", description="Acromion to elbow")
    l4: FloatProperty(name="Forearm l4 (m)", description="Elbow to wrist")
    alpha: FloatProperty(
        name="Clavicle Angle α", subtype="ANGLE", description="Clavicle to torso axis"
    )
    use_limits: BoolProperty(
        name="Range of Motion",
        default=True,
        update=_sync_limits,
        description="Keep every angle within its limits: in bakes, in the sidebar's angle fields "
        "and (θ1, θ2, θ4, θ6, θ7) when rotating the rig's bones",
    )
    limit_lower: FloatVectorProperty(
        name="Lower Limits",
        size=7,
        subtype="NONE",
        unit="ROTATION",
        update=_lower_changed,
        default=_ROM.lower,
        description="Most negative angle θ1..θ7 (the model's signs: θ1 < 0 "
        "leans forward, θ2 < 0 bends left, θ3 < 0 right shoulder back, θ4 < 0 arm back, "
        "θ5 < 0 abducts, θ6 < 0 rotates externally, θ7 = 0 is the straight elbow)",
    )
    limit_upper: FloatVectorProperty(
        name="Upper Limits",
        size=7,
        subtype="NONE",
        unit="ROTATION",
        update=_upper_changed,
        default=_ROM.upper,
        description="Most positive angle θ1..θ7 (θ1 > 0 leans back against "
        "the backrest, θ2 > 0 bends right, θ3 > 0 right shoulder forward, θ4 > 0 flexes, "
        "θ5 > 0 adducts, θ6 > 0 rotates internally, θ7 > 0 flexes the elbow)",
    )
    show_zones: BoolProperty(
        name="Show Zones",
        get=_get_show_zones,
        set=_set_show_zones,
        description="Colour the trunk, upper arm and forearm by their posture zone at the current "
        "frame (green acceptable, amber conditionally acceptable, red not recommended; "
        "ISO 11226 / EN 1005-4), from the zones keyed when the action was assessed",
    )
    theta1: _angle(0)
    theta2: _angle(1)
    theta3: _angle(2)
    theta4: _angle(3)
    theta5: _angle(4)
    theta6: _angle(5)
    theta7: _angle(6)


def _is_mannequin(self, obj) -> bool:
    return obj.ergoreach.is_mannequin


class ERGOREACH_PG_trial(bpy.types.PropertyGroup):
    """An imported trial. Its arrays (angles, hand path, linkage) are ID properties of the item;
    see ``addon.workflow.trial_problem``."""

    filepath: StringProperty(name="File", subtype="FILE_PATH")
    file_rate: FloatProperty(name="File Rate", description="Frame rate of the recording, Hz")
    rate: FloatProperty(name="Rate", description="Rate of the stored angles (the scene's), Hz")
    frames: IntProperty(name="Frames", description="Frames of the stored angles")
    start_frame: IntProperty(
        name="Start Frame", description="Scene frame of the trial's first frame"
    )
    preset: StringProperty(name="Marker Preset", description="The marker preset the labels matched")
    side: StringProperty(name="Side", description="The arm used: right, or left mirrored")
    segment: IntProperty(name="Segment", description="Reach segment used (0: the whole trial)")
    landmarks: StringProperty(name="Landmarks", description="Landmark <- label(s), one per line")
    segments: StringProperty(name="Segments", description="Reach segments found, one per line")
    warnings: StringProperty(name="Warnings", description="One per line")
    # Pointers, not names: renaming the mannequin or an action keeps the trial working.
    mannequin: PointerProperty(
        name="Mannequin",
        type=bpy.types.Object,
        poll=_is_mannequin,
        description="The mannequin the trial's motion is on",
    )
    markers: PointerProperty(
        name="Markers", type=bpy.types.Object, description="The object holding the landmark empties"
    )
    measured_action: PointerProperty(
        name="Measured Action",
        type=bpy.types.Action,
        description="The measured angles, keyed on the mannequin",
    )
    predicted_action: PointerProperty(
        name="Predicted Action",
        type=bpy.types.Action,
        description="The fitted prediction, keyed on the mannequin",
    )
    fitted: BoolProperty(name="Fitted", description="The trial's weights have been fitted")
    fit_method: StringProperty(name="Method", description="fast or anneal")
    fit_criterion: StringProperty(name="Criterion", description="The criterion the fit minimised")
    fit_seed: IntProperty(name="Seed", description="The fit's seed")
    fit_exit: StringProperty(name="Exit", description="Why the fit stopped")
    fit_notes: StringProperty(
        name="Notes", description="What the fit says about its result, one per line"
    )
    weights: FloatVectorProperty(
        name="Weights",
        size=7,
        description="Per-angle weights (1e38: a held angle's infinite weight)",
    )
    segment_percent: FloatVectorProperty(
        name="Segment %", size=4, description="Torso, clavicle, upper arm, forearm"
    )
    c1: FloatProperty(name="C1", description="Mean angle error, deg")
    c2: FloatProperty(name="C2", description="Mean angle-step error, deg/frame")
    c3: FloatProperty(name="C3", description="Last-frame angle error, deg")
    cross_table: FloatVectorProperty(
        name="Cross-examination",
        size=9,
        description="Row: fitted with C1-C3; column: scored with C1-C3",
    )


def _is_target(self, obj) -> bool:
    """A bake target: anything but a mannequin and what belongs to it (its body, envelopes)."""
    o = obj
    while o is not None:
        if o.ergoreach.is_mannequin:
            return False
        o = o.parent
    return True


def _is_curve(self, obj) -> bool:
    return obj.type == "CURVE"


class ERGOREACH_PG_scene(bpy.types.PropertyGroup):
    """Scene-wide add-on state."""

    bake_target: PointerProperty(
        name="Target",
        type=bpy.types.Object,
        poll=_is_target,
        description="The object the hand reaches for (its location), or "
        "follows (an animated object)",
    )
    bake_curve: PointerProperty(
        name="Curve",
        type=bpy.types.Object,
        poll=_is_curve,
        description="A curve for the hand to follow",
    )

    bake_hand: EnumProperty(
        name="Hand",
        items=HAND_ITEMS,
        default="AUTO",
        description="The hand the sidebar's reaches use (the other rests on the thigh)",
    )
    bake_gaze: BoolProperty(
        name="Look at Target",
        default=True,
        description="Turn the head toward the target during the sidebar's reaches (not part "
        "of the paper's model)",
    )
    bake_check_scene: BoolProperty(
        name="Check the Scene",
        default=True,
        description="Warn of each of the scene's objects the baked body passes through (the "
        "model does not see the scene)",
    )
    bake_avoid_body: BoolProperty(
        name="Bow Around the Body",
        default=True,
        description="Where the straight path to the target would take the reaching arm "
        "through its own body (across the lap, down past the thigh), bow the hand's path "
        "around it (forward and up, or outward and up; needs Check the Scene)",
    )
    bake_avoid_scene: BoolProperty(
        name="Bow Around the Scene",
        default=True,
        description="Where the straight path to the target would take only the reaching arm "
        "through one of the scene's objects on the way (the edge of a panel or a shelf), bow "
        "the hand's path around it as around the body (needs Check the Scene)",
    )

    last_mannequin: StringProperty(
        name="Last Mannequin", description="Name of the mannequin added last"
    )
    trials: CollectionProperty(type=ERGOREACH_PG_trial, description="Imported trials")
    active_trial: IntProperty(
        name="Active Trial",
        default=-1,
        description="Index of the trial the panels and operators use",
    )


classes = (ERGOREACH_PG_object, ERGOREACH_PG_trial, ERGOREACH_PG_scene)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register() -> None:
    _register_classes()
    bpy.types.Object.ergoreach = PointerProperty(type=ERGOREACH_PG_object)
    bpy.types.Scene.ergoreach = PointerProperty(type=ERGOREACH_PG_scene)


def unregister() -> None:
    del bpy.types.Scene.ergoreach
    del bpy.types.Object.ergoreach
    _unregister_classes()
