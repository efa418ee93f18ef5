"""Scene units and object transforms: scale_length, a scaled, rotated, parented mannequin."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from test_workflow import add_target, evaluated_wrist, write_paper_c3d  # noqa: E402


@pytest.fixture
def unit_scene(scene):
    yield scene
    scene.unit_settings.scale_length = 1.0


def body_height(obj):
    """Top of the head above the floor (the armature's lowest point), scene units."""
    dg = bpy.context.evaluated_depsgraph_get()
    body = obj.children[0].evaluated_get(dg)
    zs = [(body.matrix_world @ v.co).z for v in body.data.vertices]
    return max(zs) - min(zs)


@pytest.mark.parametrize("unit", [1.0, 0.01, 0.001])
def test_a_mannequin_has_its_size_in_any_scene_unit(unit_scene, unit):
    from ergoreach.addon import convert, workflow

    unit_scene.unit_settings.scale_length = 1.0
    bpy.ops.ergoreach.add_mannequin(stature=1.75, name="Metric")
    metric = bpy.context.object
    h1 = body_height(metric)
    unit_scene.unit_settings.scale_length = unit
    bpy.ops.ergoreach.add_mannequin(stature=1.75, name="Scaled")
    obj = bpy.context.object
    # the same body, measured in the scene's units
    assert body_height(obj) == pytest.approx(h1 / unit, rel=1e-6)
    assert convert.body_scale(obj) == pytest.approx(1.0)
    L = workflow.mannequin_linkage(obj)
    assert L.arm_length == pytest.approx(0.186 * 1.75 + 0.146 * 1.75)
    # the straight arm hanging: shoulder to wrist is the arm length in scene units
    convert.set_angles(obj, np.zeros(7))
    dg = bpy.context.evaluated_depsgraph_get()
    shoulder = convert.evaluated_bone_head_world(obj, "upper_arm.R", dg)
    wrist = convert.evaluated_bone_head_world(obj, "hand.R", dg)
    assert np.linalg.norm(wrist - shoulder) == pytest.approx(L.arm_length / unit, rel=1e-5)
    # a reach to the desk lands on it in any unit
    add_target(unit_scene, "Desk", tuple(convert.model_to_world(obj, [0.3, 0.45, 0.2])))
    unit_scene.frame_set(1)
    assert bpy.ops.ergoreach.bake_reach(target="Desk", grip="WRIST", frame_start=1) == {"FINISHED"}
    unit_scene.frame_set(1 + 24)
    desk = np.array(bpy.data.objects["Desk"].matrix_world.translation)
    assert np.linalg.norm(evaluated_wrist(obj) - desk) * unit < 0.005  # within 5 mm


def test_at_centimetres_a_bake_80_cm_away_lands_on_it(unit_scene):
    from ergoreach.addon import convert

    unit_scene.unit_settings.scale_length = 0.01
    unit_scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75)
    obj = bpy.context.object
    convert.set_angles(obj, np.zeros(7))  # from the arm hanging straight
    start = evaluated_wrist(obj)
    # 80 cm from the hand, forward and up, on the desk in front of the mannequin
    goal_model = np.array([0.30, 0.70, 0.28])
    target = convert.model_to_world(obj, goal_model)
    distance_cm = np.linalg.norm(target - start)
    assert 75 < distance_cm < 85  # scene units are centimetres here
    add_target(unit_scene, "Target", tuple(target))
    assert bpy.ops.ergoreach.bake_reach(target="Target", grip="WRIST", duration=1.0) == {"FINISHED"}
    unit_scene.frame_set(1 + 25)
    assert np.linalg.norm(evaluated_wrist(obj) - target) < 0.5  # 5 mm = 0.5 scene units


def test_import_in_centimetres_puts_the_hand_on_the_marker(unit_scene, tmp_path):
    unit_scene.unit_settings.scale_length = 0.01
    unit_scene.render.fps = 25
    path = tmp_path / "reach.c3d"
    write_paper_c3d(path)
    assert bpy.ops.ergoreach.import_trial(filepath=str(path)) == {"FINISHED"}
    item = unit_scene.ergoreach.trials["reach"]
    obj = item.mannequin
    wrist = next(o for o in bpy.data.objects["reach"].children if "WRIST" in o.name)
    for k in (0, 15, 30):
        unit_scene.frame_set(item.start_frame + k)
        gap_cm = np.linalg.norm(evaluated_wrist(obj) - np.array(wrist.matrix_world.translation))
        assert gap_cm < 0.5  # the model's own error is under 5 mm here


def test_a_scaled_rotated_parented_mannequin_is_the_body_it_looks_like(unit_scene):
    from ergoreach.addon import convert, workflow
    from ergoreach.core import wrist_position

    bpy.ops.ergoreach.add_mannequin(stature=1.75)
    obj = bpy.context.object
    rig_parent = bpy.data.objects.new("Rig parent", None)
    unit_scene.collection.objects.link(rig_parent)
    rig_parent.location = (2.0, -1.0, 0.5)
    rig_parent.rotation_euler = (0.0, 0.0, math.radians(70))
    rig_parent.scale = (0.8, 0.8, 0.8)
    obj.parent = rig_parent
    obj.rotation_euler = (0.0, 0.0, math.radians(-20))
    bpy.context.view_layer.update()
    assert convert.body_scale(obj) == pytest.approx(0.8)
    L = workflow.mannequin_linkage(obj)
    assert L.arm_length == pytest.approx(0.8 * (obj.ergoreach.l3 + obj.ergoreach.l4))
    rng = np.random.default_rng(4)
    lo, hi = np.array(obj.ergoreach.limit_lower), np.array(obj.ergoreach.limit_upper)
    for theta in lo + (hi - lo) * rng.random((20, 7)):
        convert.set_angles(obj, theta)
        core = convert.model_to_world(obj, wrist_position(L, theta))
        assert np.linalg.norm(evaluated_wrist(obj) - core) < 1e-4
    convert.set_angles(obj, np.zeros(7))
    add_target(unit_scene, "Target", tuple(convert.model_to_world(obj, [0.25, 0.4, 0.15])))
    assert bpy.ops.ergoreach.bake_reach(target="Target", grip="WRIST", frame_start=1) == {
        "FINISHED"
    }
    unit_scene.frame_set(1 + 24)
    target = np.array(bpy.data.objects["Target"].matrix_world.translation)
    assert np.linalg.norm(evaluated_wrist(obj) - target) < 0.005
    # an uneven scale has no body: refused, saying what to do
    obj.scale = (1.0, 1.3, 1.0)
    bpy.context.view_layer.update()
    before = obj.animation_data.action
    with pytest.raises(RuntimeError, match="scaled unevenly"):
        bpy.ops.ergoreach.bake_reach(target="Target", frame_start=40)
    assert obj.animation_data.action == before
    # scaled to zero (or all but): not "unevenly", nor "did you pass millimetres?"
    for k in (0.0, 1e-9):
        obj.scale = (k, k, k)
        bpy.context.view_layer.update()
        with pytest.raises(RuntimeError, match=f"{obj.name} is scaled to zero .*: it has no body"):
            bpy.ops.ergoreach.bake_reach(target="Target", frame_start=40)
        assert obj.animation_data.action == before


def test_command_line_targets_are_metres_in_any_scene_unit(unit_scene):
    from ergoreach.addon import command

    unit_scene.unit_settings.scale_length = 0.01
    bpy.ops.ergoreach.add_mannequin()
    assert command.main(["bake", "--target", "-0.25,-0.45,1.0", "--grip", "wrist"]) == 0
    empty = bpy.data.objects["Target 1"]
    assert tuple(empty.location) == pytest.approx((-25.0, -45.0, 100.0))  # centimetres
    assert command.main(["bake", "--target", "-0.25,-0.45,1.0", "--pause", "-5"]) == 2
