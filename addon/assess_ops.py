"""Assessing baked and measured motion, and reach envelopes around a mannequin."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..core.errors import ErgoReachError
from . import convert, ids, rig, workflow
from .bake_ops import GRIP_ITEMS
from .panels import _MannequinSidebar
from .properties import HAND_ITEMS
from .reporting import NeedsMannequin, poll_object_mode, reports_errors

#: Colour (RGBA) of each envelope: torso still, torso free.
ENVELOPE_COLOURS = {"still": (0.2, 0.55, 1.0, 0.25), "free": (1.0, 0.6, 0.15, 0.15)}


class ERGOREACH_OT_assess_action(NeedsMannequin, bpy.types.Operator):
    """Score every frame of the active mannequin's action: RULA and posture zones, keyed as
    custom properties (ergoreach_rula, ergoreach_action_level) for the Graph Editor"""

    bl_idname = ids.ASSESS_ACTION
    bl_label = "Assess Action"
    bl_options = {"REGISTER", "UNDO"}

    @reports_errors
    def execute(self, context):
        obj = workflow.require_mannequin(context)
        result = workflow.assess_action(context, obj)
        s = result.summary()
        self.report(
            {"INFO"},
            f"{obj.animation_data.action.name}: RULA max {s['rula_max']}, mean "
            f"{s['rula_mean']:.1f}; worst: {s['worst_joint']} {s['worst_zone']}",
        )
        return {"FINISHED"}


#: The custom property that marks the envelopes' objects ("still RIGHT", ...), materials and
#: collection as ours.
ENVELOPE_MARK = "ergoreach_envelope_of"


def _envelope_kind(o) -> str | None:
    """Which envelope of its parent ``o`` is ("still RIGHT", ...), or None if not one of ours
    (envelopes made before the mark: by their name and their envelope data)."""
    if o.get(ENVELOPE_MARK):
        return str(o[ENVELOPE_MARK])
    if "ergoreach_envelope" in o and o.parent is not None:
        for torso in ("still", "free"):
            for hand, tail in (("RIGHT", ""), ("LEFT", ", left hand")):
                if o.name == f"{o.parent.name} reach, torso {torso}{tail}":
                    return f"{torso} {hand}"
    return None


def add_reach_envelopes(
    context, obj, samples: int = 20000, seed: int = 0, grip: str = "palm", hand: str = "RIGHT"
):
    """Two closed meshes around mannequin ``obj``: where ``hand``'s grip point reaches with the
    torso still and with it free, within its range of motion (the left hand's: the right-arm
    model's envelope in the mirrored frame, with the mirrored limits). In a collection of their
    own, parented to the mannequin so they follow it; made again if they exist."""
    from ..core.envelope import reach_envelope

    if hand == "LEFT":
        convert.require_mirrored_left(obj)
    rom = convert.mannequin_rom(obj, hand)
    if rom is None:
        raise ErgoReachError(f"{obj.name}'s range of motion is off: an envelope needs it on")
    L = workflow.mannequin_linkage(obj)
    envs = {t: reach_envelope(L, rom, t, grip, samples, seed) for t in ("still", "free")}
    # Ours are marked (a user's object, material or collection of the same name is left
    # alone: ours then gets Blender's ".001"), and only ours are made again.
    # The collection: the one our envelopes of this mannequin are in (made before the mark
    # too), else ours of that name, else a new one.
    ours = [(o, _envelope_kind(o)) for o in bpy.data.objects if o.parent == obj]
    ours = [(o, k) for o, k in ours if k]
    name = f"{obj.name} reach envelopes"
    coll = next((c for o, _ in ours for c in o.users_collection if c.name.startswith(name)), None)
    if coll is None:
        coll = bpy.data.collections.get(name)
        if coll is None or not coll.get(ENVELOPE_MARK):
            coll = bpy.data.collections.new(name)
    coll[ENVELOPE_MARK] = True
    if coll not in context.scene.collection.children_recursive:  # unlinked: shown again
        context.scene.collection.children.link(coll)
    made = []
    for torso, env in envs.items():
        label = f"{obj.name} reach, torso {torso}" + (", left hand" if hand == "LEFT" else "")
        kind = f"{torso} {hand}"
        for old in [o for o, k in ours if k == kind]:
            paints = [m for m in old.data.materials if m is not None and m.get(ENVELOPE_MARK)]
            rig.remove_blocks([old, old.data])
            rig.remove_blocks([m for m in paints if m.users == 0])  # ours, now unused
        mesh = bpy.data.meshes.new(label)
        # armature space is the rig's own metres: undo the body scale (the parent applies it)
        model = env.vertices if hand == "RIGHT" else convert.mirror_points(env.vertices)
        faces = env.faces if hand == "RIGHT" else env.faces[:, ::-1]  # mirrored: outward still
        local = convert.model_to_armature(
            model / convert.body_scale(obj), obj.ergoreach.pelvis_height
        )
        mesh.from_pydata(local.tolist(), [], faces.tolist())
        mesh.update()
        mat = bpy.data.materials.new(label)  # a user's of that name stays theirs: ours is .001
        mat[ENVELOPE_MARK] = kind
        mat.diffuse_color = ENVELOPE_COLOURS[torso]
        if hasattr(mat, "blend_method"):
            mat.blend_method = "BLEND"
        if mat.node_tree is not None and "Principled BSDF" in mat.node_tree.nodes:
            bsdf = mat.node_tree.nodes["Principled BSDF"]
            bsdf.inputs["Base Color"].default_value = ENVELOPE_COLOURS[torso]
            bsdf.inputs["Alpha"].default_value = ENVELOPE_COLOURS[torso][3]
        mesh.materials.append(mat)
        env_obj = bpy.data.objects.new(label, mesh)
        coll.objects.link(env_obj)
        env_obj.parent = obj  # armature space: the mesh is in the mannequin's own frame
        env_obj.display_type = "WIRE" if torso == "free" else "TEXTURED"
        env_obj.show_transparent = True
        env_obj.hide_select = True
        env_obj["ergoreach_envelope"] = env.as_dict()
        env_obj[ENVELOPE_MARK] = kind
        made.append((env_obj, env))
    return made


class ERGOREACH_OT_add_reach_envelope(NeedsMannequin, bpy.types.Operator):
    """Add the active mannequin's reach envelopes: where its palm reaches with the torso still
    (blue) and with the torso free (orange), within its range of motion"""

    bl_idname = ids.ADD_REACH_ENVELOPE
    bl_label = "Add Reach Envelope"
    bl_options = {"REGISTER", "UNDO"}

    samples: IntProperty(
        name="Samples",
        default=20000,
        min=200,
        max=2_000_000,
        description="Postures sampled within the limits (seeded)",
    )
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the posture sampling")
    fingertips: BoolProperty(
        name="Fingertips",
        default=False,
        description="Envelope of the fingertips instead of the palm",
    )
    hand: EnumProperty(
        name="Hand",
        items=HAND_ITEMS[:2],
        default="RIGHT",
        description="The hand whose envelope is drawn",
    )

    @reports_errors
    def execute(self, context):
        obj = workflow.require_mannequin(context)
        made = add_reach_envelopes(
            context,
            obj,
            self.samples,
            self.seed,
            "fingertips" if self.fingertips else "palm",
            self.hand,
        )
        text = "; ".join(
            f"torso {e.torso}: {e.volume_m3:.2f} m3, forward {e.max_forward_m:.2f} m"
            for _, e in made
        )
        self.report(
            {"INFO"}, f"{obj.name} reach envelopes ({text} from the shoulder at its height)"
        )
        return {"FINISHED"}


class ERGOREACH_PT_assessment(_MannequinSidebar, bpy.types.Panel):
    """The active mannequin's assessed actions (stored at bake or import: nothing is
    recomputed while drawing)"""

    bl_label = "Assessment"
    bl_idname = "ERGOREACH_PT_assessment"

    def draw_mannequin(self, context, obj) -> None:
        layout = self.layout
        ad = obj.animation_data
        current = ad.action if ad else None
        s = current.get(workflow.ASSESSMENT_KEY) if current is not None else None
        box = layout.box()
        if s is None:
            box.label(text="The active action has not been assessed")
        else:
            box.label(text=f"{current.name}: RULA max {s['rula_max']}, mean {s['rula_mean']:.1f}")
            share = s["action_level_share"]
            box.label(
                text="Action levels: "
                + "  ".join(f"{k}: {100 * share[k]:.0f}%" for k in ("1", "2", "3", "4"))
            )
            box.label(text=f"Worst: {s['worst_joint']} ({s['worst_zone']})", icon="ERROR")
        for name, runs in (workflow.contact_runs(current) if current is not None else {}).items():
            box.label(text=f"Passes through {name}: frames {runs}", icon="ERROR")
        own = (
            workflow.contact_runs(current, workflow.OWN_CONTACTS_KEY) if current is not None else {}
        )
        for name, runs in own.items():
            box.label(text=f"Through its own {name}: frames {runs}", icon="ERROR")
        unchecked = workflow.unchecked_runs(current) if current is not None else ""
        if unchecked:
            box.label(text=f"Scene not checked (the check failed): frames {unchecked}",
                      icon="QUESTION")  # fmt: skip
        layout.prop(obj.ergoreach, "show_zones")
        row = layout.row(align=True)
        row.operator(ids.ASSESS_ACTION, icon="CHECKMARK")
        row.operator(ids.ADD_REACH_ENVELOPE, icon="MESH_UVSPHERE")
        target = context.scene.ergoreach.bake_target
        if target is not None:
            op = layout.operator(ids.DESIGN_CHECK, text=f"Design Check: {target.name}",
                                 icon="COMMUNITY")  # fmt: skip
            op.target = target.name
            settings = context.scene.ergoreach  # the Bake Reach panel's switches
            op.check_scene, op.avoid_body = settings.bake_check_scene, settings.bake_avoid_body
            op.avoid_scene = settings.bake_avoid_scene
        actions = workflow.assessed_actions(obj)
        if len(actions) > 1:
            col = layout.column(align=True)
            col.label(text="Compare (max, mean, share at action level 3-4):")
            for a in actions:
                t = a[workflow.ASSESSMENT_KEY]
                high = t["action_level_share"]["3"] + t["action_level_share"]["4"]
                col.label(
                    text=f"{a.name}: {t['rula_max']}, {t['rula_mean']:.1f}, {100 * high:.0f}%"
                )


class ERGOREACH_OT_design_check(bpy.types.Operator):
    """Bake the same reach for several bodies (default: 5th-percentile woman, 50th and 95th man)
    and report for each whether it reaches the target and its RULA score"""

    bl_idname = ids.DESIGN_CHECK
    bl_label = "Design Check"
    bl_options = {"REGISTER", "UNDO"}

    target: StringProperty(name="Target", description="The object the hand reaches for")
    bodies: StringProperty(
        name="Bodies",
        default="F5,M50,M95",
        description="Sex letter and ANSUR II stature percentile per body, comma-separated",
    )
    layout: EnumProperty(
        name="Layout",
        items=(
            ("OVERLAID", "Overlaid", "Every body in the same seat, reaching the same target"),
            ("SIDE_BY_SIDE", "Side by Side", "Bodies 1 m apart, each with a copy of the target"),
        ),
        default="OVERLAID",
        description="Where the checked bodies sit",
    )
    grip: EnumProperty(
        name="Grip Point",
        items=GRIP_ITEMS,
        default="PALM",
        description="The point of the hand that arrives at the target",
    )
    hand: EnumProperty(
        name="Hand",
        items=HAND_ITEMS,
        default="AUTO",
        description="The hand that reaches (Auto: the one on the target's side)",
    )

    check_scene: BoolProperty(
        name="Check the Scene",
        default=True,
        description="Test each body against the scene's other visible meshes and its arms "
        "against the body itself",
    )
    avoid_body: BoolProperty(
        name="Bow Around the Body",
        default=True,
        description="Where the straight path would take a reaching arm through its own body, "
        "bow the hand's path around it (needs Check the Scene)",
    )
    avoid_scene: BoolProperty(
        name="Bow Around the Scene",
        default=True,
        description="Where the straight path would take only a reaching arm through one of the "
        "scene's objects on the way, bow the hand's path around it (needs Check the Scene)",
    )

    @classmethod
    def poll(cls, context) -> bool:
        return poll_object_mode(cls, context)

    @reports_errors
    def execute(self, context):
        picked = context.scene.ergoreach.bake_target
        target = self.target or (picked.name if picked is not None else "")
        rows = workflow.design_check(
            context,
            target,
            self.bodies,
            layout=self.layout,
            grip=self.grip,
            hand=self.hand,
            check_scene=self.check_scene,
            avoid_body=self.avoid_body,
            avoid_scene=self.avoid_scene,
        )
        for r in rows:
            reach = "reaches" if r["reached"] else f"stops {r['missing_mm']:.0f} mm short"
            self.report(
                {"INFO"},
                f"{r['body']} ({r['stature_m']:.2f} m): {reach}; RULA max {r['rula_max']}, "
                f"action level {r['action_level_max']}, worst {r['worst_joint']}",
            )
            if r["through_torso"]:
                self.report({"WARNING"}, f"{r['body']}: {r['through_torso']}")
            others = [p for p in (r["through_body"] or "").split(", ") if p and p != "torso"]
            if others:
                self.report({"WARNING"},
                            f"{r['body']}: an arm passes through its own {', '.join(others)}")  # fmt: skip
            if r["collides_with"]:
                self.report({"WARNING"}, f"{r['body']}: passes through {r['collides_with']}")
        return {"FINISHED"}


classes = (
    ERGOREACH_OT_assess_action,
    ERGOREACH_OT_add_reach_envelope,
    ERGOREACH_OT_design_check,
    ERGOREACH_PT_assessment,
)


register, unregister = bpy.utils.register_classes_factory(classes)
