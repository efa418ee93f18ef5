"""Apply to Character: a baked reach re-solved on Rigify, MPFB and Mixamo armatures, headless."""

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

#: What the issue asks: the retargeted grip point within 1 cm of the target at the end.
TOLERANCE_M = 0.01
#: Where the target sits in the mannequin's model frame (m): ahead, right, above the desk.
GOAL = (0.25, 0.45, 0.35)

#: A humanoid in Blender's convention (facing -Y, metres): Rigify's metarig joint positions.
SPINE = [(0, 0.055, 1.01), (0, 0.017, 1.157), (0, 0.0, 1.293), (0, 0.006, 1.466), (0, 0.011, 1.658)]
CLAVICLE = ((-0.018, -0.068, 1.605), (-0.169, 0.021, 1.605))
ARM = [
    (-0.195, 0.027, 1.585),
    (-0.442, 0.089, 1.449),
    (-0.659, 0.049, 1.306),
    (-0.723, 0.041, 1.258),
]


def mirrored(p):
    return (-p[0], p[1], p[2])


def build_armature(scene, name, bones, matrix=None):
    """An armature from ``[(name, head, tail, parent)]`` given in world metres; ``matrix`` its
    object transform (the bones are placed so that they end up at those world positions)."""
    from mathutils import Matrix, Vector

    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    scene.collection.objects.link(obj)
    m = Matrix(matrix) if matrix is not None else Matrix.Identity(4)
    obj.matrix_world = m
    inv = m.inverted()
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for bname, head, tail, parent in bones:
        eb = arm.edit_bones.new(bname)
        eb.head, eb.tail = inv @ Vector(head), inv @ Vector(tail)
        if parent:
            eb.parent = arm.edit_bones[parent]
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def humanoid_bones(names):
    """Bones of the template humanoid: ``names`` maps spine (list), clavicle, upper arm (list
    of segments), forearm (list), hand and finger to each side's bone names."""
    out = []
    prev = None
    for i, n in enumerate(names["spine"]):
        out.append((n, SPINE[i], SPINE[i + 1], prev))
        prev = n
    top = prev
    for side, f in (("R", lambda p: p), ("L", mirrored)):
        sn = {k: v[side] for k, v in names.items() if k != "spine"}
        out.append((sn["clavicle"], f(CLAVICLE[0]), f(CLAVICLE[1]), top))
        parent = sn["clavicle"]
        for key, a, b in (("upper_arm", ARM[0], ARM[1]), ("forearm", ARM[1], ARM[2])):
            segs = sn[key]
            pts = [
                np.array(a) + (np.array(b) - np.array(a)) * k / len(segs)
                for k in range(len(segs) + 1)
            ]
            for k, n in enumerate(segs):
                out.append((n, f(tuple(pts[k])), f(tuple(pts[k + 1])), parent))
                parent = n
        out.append((sn["hand"], f(ARM[2]), f(ARM[3]), parent))
        tip = tuple(np.array(ARM[3]) + (np.array(ARM[3]) - np.array(ARM[2])) * 1.4)
        out.append((sn["finger"], f(ARM[3]), f(tip), sn["hand"]))
    return out


def mixamo(scene, prefix="mixamorig:", rename=None):
    def n(s):
        return prefix + (rename.get(s, s) if rename else s)

    names = {
        "spine": [n("Spine"), n("Spine1"), n("Spine2")],
        **{k: {"R": n(f"Right{v}"), "L": n(f"Left{v}")}
           for k, v in (("clavicle", "Shoulder"), ("hand", "Hand"), ("finger", "HandMiddle1"))},
        "upper_arm": {"R": [n("RightArm")], "L": [n("LeftArm")]},
        "forearm": {"R": [n("RightForeArm")], "L": [n("LeftForeArm")]},
    }  # fmt: skip
    bones = [(n("Hips"), (0, 0.06, 0.95), SPINE[0], None)] + humanoid_bones(names)
    bones[1] = (bones[1][0], bones[1][1], bones[1][2], n("Hips"))
    # as an FBX import leaves it: Y-up armature space, the object turned 90 deg and in cm
    turn = ((0.01, 0, 0, 0), (0, 0, -0.01, 0), (0, 0.01, 0, 0), (0, 0, 0, 1))
    return build_armature(scene, "Mixamo", bones, turn)


def mpfb(scene):
    names = {
        "spine": ["spine05", "spine04", "spine02", "spine01"],
        **{k: {s: f"{v}.{s}" for s in "RL"}
           for k, v in (("clavicle", "clavicle"), ("hand", "wrist"), ("finger", "finger3-1"))},
        "upper_arm": {s: [f"shoulder01.{s}", f"upperarm01.{s}", f"upperarm02.{s}"] for s in "RL"},
        "forearm": {s: [f"lowerarm01.{s}", f"lowerarm02.{s}"] for s in "RL"},
    }  # fmt: skip
    bones = [("root", (0, 0.06, 0.95), SPINE[0], None)] + humanoid_bones(names)
    bones[1] = (bones[1][0], bones[1][1], bones[1][2], "root")
    # MPFB's shoulder01 runs from the scapula to the shoulder joint: fold it into the clavicle's
    # span so that upperarm01 starts at the shoulder joint
    fixed = []
    for b in bones:
        name, head, tail, parent = b
        if name.startswith("shoulder01"):
            f = mirrored if name.endswith(".L") else (lambda p: p)
            head, tail = f(CLAVICLE[1]), f(ARM[0])
        elif name.startswith("upperarm01") or name.startswith("upperarm02"):
            f = mirrored if name.endswith(".L") else (lambda p: p)
            a, c = np.array(ARM[0]), np.array(ARM[1])
            k = 0 if name.startswith("upperarm01") else 1
            head, tail = f(tuple(a + (c - a) * k / 2)), f(tuple(a + (c - a) * (k + 1) / 2))
        fixed.append((name, head, tail, parent))
    return build_armature(scene, "MPFB human", fixed)


#: Makes the Rigify human metarig and the rig generated from it and writes both to a .blend.
RIGIFY_SCRIPT = """
import os, sys
import bpy
bpy.ops.preferences.addon_enable(module="rigify")
bpy.ops.object.armature_human_metarig_add()
meta = bpy.context.object
meta.name = "metarig"
bpy.ops.pose.rigify_generate()
rig = bpy.context.object
rig.name = "rig"
bpy.data.libraries.write(sys.argv[1], {meta, rig})
print("WROTE", flush=True)
os._exit(0)
"""


@pytest.fixture(scope="module")
def rigify_file(ergoreach, tmp_path_factory):
    """A Rigify human metarig and the rig generated from it, made once, in a process of its
    own: with Rigify enabled, the test process on Blender 4.5 does not exit after the tests
    (seen under pytest), which would stall the suite."""
    import subprocess
    import sys

    folder = tmp_path_factory.mktemp("rigify")
    script = folder / "make_rigify.py"
    script.write_text(RIGIFY_SCRIPT)
    path = folder / "rigify_human.blend"
    run = subprocess.run([sys.executable, str(script), str(path)], capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert "WROTE" in run.stdout and path.exists(), run.stdout[-2000:] + run.stderr[-2000:]
    return path


def load(scene, path, names):
    with bpy.data.libraries.load(str(path), link=False) as (src, dst):
        dst.objects = [n for n in src.objects if n in names]
    for o in dst.objects:
        scene.collection.objects.link(o)
    return {o.name.split(".")[0]: o for o in dst.objects}


def baked_mannequin(scene, goal=GOAL, **bake):
    from ergoreach.addon import convert

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    man = bpy.context.object
    t = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(t)
    t.location = tuple(convert.model_to_world(man, goal))
    assert bpy.ops.ergoreach.bake_reach(source="TARGET", target="Target", duration=1.0, **bake) == {
        "FINISHED"
    }
    return man, np.array(t.location)


def seat(character, bone, mannequin):
    """Move the character so that its torso bone's head is at the mannequin's L5/S1."""
    from ergoreach.addon import convert

    bpy.context.view_layer.update()
    here = np.array(character.matrix_world @ character.data.bones[bone].head_local)
    character.location = tuple(
        np.array(character.location) + convert.model_to_world(mannequin, [0, 0, 0]) - here
    )
    bpy.context.view_layer.update()


def grip_error(obj, elbow, wrist, offset, goal, frame):
    """Distance (m) of the evaluated grip point (on the forearm's line, ``offset`` m beyond the
    wrist) from ``goal`` at ``frame``, measured on bones ``elbow`` and ``wrist`` (heads)."""
    bpy.context.scene.frame_set(frame)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    W = ev.matrix_world
    e = np.array(W @ ev.pose.bones[elbow].head)
    w = np.array(W @ ev.pose.bones[wrist].head)
    return float(np.linalg.norm(w + (w - e) / np.linalg.norm(w - e) * offset - goal))


def apply(character, bone_map):
    from ergoreach.addon import retarget

    return retarget.apply_to_character(bpy.context, character.name, bone_map)


def test_rigify_metarig_and_generated_rig_reach_within_1cm(scene, rigify_file, capsys):
    chars = load(scene, rigify_file, {"metarig", "rig"})
    meta, rig = chars["metarig"], chars["rig"]
    man, goal = baked_mannequin(scene)
    seat(meta, "spine", man)
    seat(rig, "ORG-spine", man)
    old = bpy.data.actions.new("rig idle")
    rig.animation_data_create().action = old
    end = 1 + 25
    # through the operator, as a user runs it
    bpy.context.view_layer.objects.active = man
    assert bpy.ops.ergoreach.apply_to_character(character=meta.name, bone_map="RIGIFY_METARIG") == {
        "FINISHED"
    }
    assert meta.animation_data.action.name == "metarig reach"
    res_meta = apply(meta, "RIGIFY_METARIG")
    res_rig = apply(rig, "RIGIFY")
    assert res_meta["reached"] and res_rig["reached"]
    assert res_meta["hand_length_from"] == "fingers"
    err_meta = grip_error(meta, "forearm.R", "hand.R", res_meta["grip_offset_m"], goal, end)
    # the generated rig measured on its deforming bones: what the character's skin follows
    err_rig = grip_error(rig, "DEF-forearm.R", "DEF-hand.R", res_rig["grip_offset_m"], goal, end)
    with capsys.disabled():
        print(f"\n[retarget] bpy {bpy.app.version_string}: grip point to target at the end: "
              f"metarig {err_meta * 1000:.4f} mm, generated rig {err_rig * 1000:.4f} mm")  # fmt: skip
    assert err_meta < TOLERANCE_M and err_rig < TOLERANCE_M
    assert err_meta < 1e-3 and err_rig < 1e-3  # what it achieves
    # the whole reach follows the path's timing: the rig's hand moves every frame, like the path
    assert res_rig["frames"] == 26 and rig.animation_data.action.frame_range[:] == (1.0, 26.0)
    # the generated rig's arm is switched to FK by the reach's own action; the old action is kept
    assert rig.pose.bones["upper_arm_parent.R"]["IK_FK"] == pytest.approx(1.0)
    assert old.use_fake_user and old.name in bpy.data.actions
    assert rig.animation_data.action["ergoreach_retarget"]["bone_map"] == "RIGIFY"
    # the hips stay: the lowest spine bone's head does not move
    ev = rig.evaluated_get(bpy.context.evaluated_depsgraph_get())
    hips = np.array(ev.matrix_world @ ev.pose.bones["DEF-spine"].head)
    bpy.context.scene.frame_set(1)
    ev = rig.evaluated_get(bpy.context.evaluated_depsgraph_get())
    assert np.allclose(hips, np.array(ev.matrix_world @ ev.pose.bones["DEF-spine"].head), atol=1e-5)


def test_a_target_the_character_cannot_reach_is_reported_with_the_distance(scene, rigify_file):
    from ergoreach.addon import retarget

    meta = load(scene, rigify_file, {"metarig"})["metarig"]
    meta.scale = (0.6, 0.6, 0.6)  # a small body
    man, goal = baked_mannequin(scene, goal=(0.3, 0.75, 0.3), allow_clamp=True)
    seat(meta, "spine", man)
    res = apply(meta, "RIGIFY_METARIG")
    assert not res["reached"] and res["missing_mm"] > 50.0
    assert res["evaluated_mm"] == pytest.approx(res["missing_mm"], abs=1.0)
    assert f"stops {res['missing_mm']:.0f} mm short" in retarget.describe(res)
    assert any("out of reach" in w or "short" in w for w in res["warnings"])


def test_mixamo_and_mpfb_characters_through_their_presets(scene):
    from ergoreach.addon import retarget

    man, goal = baked_mannequin(scene)
    mix = mixamo(scene)
    human = mpfb(scene)
    seat(mix, "mixamorig:Spine", man)
    seat(human, "spine05", man)
    bpy.context.view_layer.objects.active = man
    for obj, preset, elbow, wrist in ((mix, "MIXAMO", "mixamorig:RightForeArm", "mixamorig:RightHand"),
                                      (human, "MPFB", "lowerarm01.R", "wrist.R")):  # fmt: skip
        assert retarget.find_bone_map("AUTO", obj).name == preset
        res = apply(obj, preset)
        assert res["reached"] and res["bone_map"] == preset, res
        err = grip_error(obj, elbow, wrist, res["grip_offset_m"], goal, 26)
        assert err < TOLERANCE_M and err < 1e-3, (preset, err)


def test_a_missing_bone_is_named_and_nothing_is_made(scene):
    from ergoreach.addon import api

    man, _ = baked_mannequin(scene)
    mix = mixamo(scene, rename={"RightForeArm": "RightForearm", "LeftHand": "LeftPalm"})
    mine = bpy.data.actions.new("my animation")
    mix.animation_data_create().action = mine
    bpy.context.view_layer.objects.active = man
    before = (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.armatures))
    with pytest.raises(api.ErgoReachError) as err:
        api.apply_to_character(mix.name, "MIXAMO")
    msg = str(err.value)
    assert "RightForeArm" in msg and "MIXAMO" in msg and "LeftHand" not in msg  # right hand only
    with pytest.raises(RuntimeError, match="RightForeArm"):
        bpy.ops.ergoreach.apply_to_character(character=mix.name, bone_map="MIXAMO")
    with pytest.raises(api.ErgoReachError, match="no bone map 'NOPE'"):
        api.apply_to_character(mix.name, "NOPE")
    with pytest.raises(api.ErgoReachError, match="not an armature"):
        api.apply_to_character("Target", "MIXAMO")
    assert (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.armatures)) == before
    assert mix.animation_data.action == mine and not mine.use_fake_user


def test_a_saved_bone_map_from_the_user_folder(scene, monkeypatch, tmp_path):
    from ergoreach.addon import api, retarget, workflow

    monkeypatch.setattr(workflow, "user_dir", lambda: tmp_path)
    man, goal = baked_mannequin(scene)
    names = {
        "spine": ["Back", "Back2", "Chest", "Neck"],
        **{k: {s: f"{v}_{s}" for s in "RL"}
           for k, v in (("clavicle", "Collar"), ("hand", "Palm"), ("finger", "Finger"))},
        "upper_arm": {s: [f"Arm_{s}"] for s in "RL"},
        "forearm": {s: [f"Elbow_{s}"] for s in "RL"},
    }  # fmt: skip
    obj = build_armature(scene, "Custom", humanoid_bones(names))
    seat(obj, "Back", man)
    bones = {"spine": "Back"}
    for s in "RL":
        bones.update({f"shoulder.{s}": f"Collar_{s}", f"upper_arm.{s}": f"Arm_{s}",
                      f"forearm.{s}": f"Elbow_{s}", f"hand.{s}": f"Palm_{s}"})  # fmt: skip
    api.save_bone_map("My rig", bones)
    data = json.loads((tmp_path / "bone_maps.json").read_text())
    assert data["maps"][0]["name"] == "My rig" and data["maps"][0]["bones"]["hand.R"] == "Palm_R"
    assert "My rig" in retarget.bone_map_names()
    with pytest.raises(api.ErgoReachError, match="preset"):
        api.save_bone_map("RIGIFY", bones)
    with pytest.raises(api.ErgoReachError, match="unknown role"):
        api.save_bone_map("Bad", {"elbow.R": "Elbow_R"})
    bpy.context.view_layer.objects.active = man
    res = api.apply_to_character(obj.name, "My rig")
    assert res["reached"] and res["bone_map"] == "My rig"
    assert grip_error(obj, "Elbow_R", "Palm_R", res["grip_offset_m"], goal, 26) < TOLERANCE_M


def test_a_left_hand_reach_uses_the_left_chain_mirrored(scene, rigify_file):
    """A real left-hand bake, on a mannequin whose side bend to the left is limited to 5 deg,
    is followed by the character's left hand, within the same (mirrored) limits."""
    import math

    from ergoreach.addon import convert

    meta = load(scene, rigify_file, {"metarig"})["metarig"]
    goal_model = np.array([-0.45, 0.40, 0.15])  # far to the left: the torso wants to bend left
    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    man = bpy.context.object
    man.ergoreach.limit_lower[1] = math.radians(-5.0)
    t = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(t)
    t.location = tuple(convert.model_to_world(man, goal_model))
    assert bpy.ops.ergoreach.bake_reach(source="TARGET", target="Target", hand="LEFT",
                                        allow_clamp=True) == {"FINISHED"}  # fmt: skip
    goal = np.array(t.location)
    seat(meta, "spine", man)
    res = apply(meta, "RIGIFY_METARIG")
    assert res["hand"] == "LEFT"
    # the body's left bend stays within 5 deg: in the left hand's mirrored model that is
    # theta2 <= +5 deg
    rom = convert.mannequin_rom(man, "LEFT")
    assert math.degrees(rom.upper[1]) == pytest.approx(5.0)
    assert np.degrees(res["theta"][:, 1]).max() <= 5.0 + 1e-6
    if res["reached"]:
        err = grip_error(meta, "forearm.L", "hand.L", res["grip_offset_m"], goal, 26)
        assert err < TOLERANCE_M and err < 1e-3
    # the right arm stays as it was
    keys = {fc.data_path for fc in convert.read_fcurves(meta.animation_data.action)}
    assert not any(".R" in k for k in keys) and any("hand.L" in k for k in keys)
