"""Importing trials, fitting, baking reaches, strategies and the command line, headless."""

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


def evaluated_wrist(obj):
    from ergoreach.addon import convert

    return convert.evaluated_bone_head_world(obj, "hand.R", bpy.context.evaluated_depsgraph_get())


def write_paper_c3d(path, noise_mm=0.5, seed=0, drop=None):
    """A C3D with the paper's labels: the synthetic AP13 reach of `python -m core synth`."""
    from ergoreach.core import Linkage, protocol_paths
    from ergoreach.core.markers import BaseFrame
    from ergoreach.core.synthetic import landmarks_from_angles, synthetic_reach
    from ergoreach.core.writers import write_c3d

    L = Linkage.from_stature(1.75)
    reach = synthetic_reach(L, protocol_paths(L, 1.2, 25.0)[0].path, [3, 1, 1.5, 1])
    frame = BaseFrame(np.array([0.2, -0.3, 0.55]), np.diag([-1.0, -1.0, 1.0]))
    marks = landmarks_from_angles(L, reach.theta, frame)
    rng = np.random.default_rng(seed)
    marks = {k: v + rng.normal(0, noise_mm / 1000, v.shape) for k, v in marks.items()}
    if drop:
        del marks[drop]
    write_c3d(path, 25.0, marks)
    return marks


@pytest.fixture
def trial_file(tmp_path):
    path = tmp_path / "reach.c3d"
    write_paper_c3d(path)
    return path


def counts():
    return (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.meshes), len(bpy.data.armatures),
            len(bpy.context.scene.ergoreach.trials))  # fmt: skip


# --- import ----------------------------------------------------------------------------------------


def test_import_trial_with_defaults(scene, trial_file):
    from ergoreach.addon import convert, workflow
    from ergoreach.core import forward_kinematics

    scene.render.fps = 25
    assert bpy.ops.ergoreach.import_trial(filepath=str(trial_file)) == {"FINISHED"}
    item = scene.ergoreach.trials["reach"]
    assert item.frames == 31 and item.rate == 25 and item.preset == "paper" and item.file_rate == 25
    root = bpy.data.objects["reach"]
    empties = [o for o in root.children]
    assert len(empties) == 6 and all(o.type == "EMPTY" and o.animation_data.action for o in empties)
    wrist = next(o for o in empties if "WRIST" in o.name)
    obj = item.mannequin
    assert obj.ergoreach.is_mannequin and obj.animation_data.action.name == "reach measured"
    L = workflow.trial_linkage(item)
    assert obj.ergoreach.l3 == pytest.approx(L.l3) and obj.ergoreach.alpha == pytest.approx(L.alpha)
    # The hand moves over the wrist marker, within the model's own error: the distance
    # between the marker and the wrist of the measured angles with the trial's mean lengths.
    theta = convert.load_array(item, "theta")
    hand = convert.load_array(item, "hand")
    own = np.linalg.norm(forward_kinematics(L, theta)[:, 4] - hand, axis=1)
    for k in range(0, item.frames, 5):
        scene.frame_set(item.start_frame + k)
        marker = np.array(wrist.matrix_world.translation)
        rig = evaluated_wrist(obj)
        assert np.linalg.norm(rig - marker) <= own[k] + 2e-4, k
    assert own.max() < 0.005  # 0.5 mm marker noise, filtered


def test_import_resamples_to_the_scene_rate_or_sets_it(scene, trial_file):
    scene.render.fps = 24
    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    assert scene.ergoreach.trials[0].frames == 29  # 1.2 s at 24 fps
    bpy.ops.ergoreach.import_trial(filepath=str(trial_file), adjust_scene=True)
    second = scene.ergoreach.trials[1]
    assert scene.render.fps == 25 and second.frames == 31
    assert scene.frame_end == second.start_frame + 30


def test_import_uses_the_active_mannequin(scene, trial_file):
    bpy.ops.ergoreach.add_mannequin(name="Anna", stature=1.62, sex="FEMALE")
    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    item = scene.ergoreach.trials[0]
    assert item.mannequin.name == "Anna"
    assert len([o for o in bpy.data.objects if o.ergoreach.is_mannequin]) == 1


def test_import_with_a_missing_landmark_leaves_the_scene_unchanged(scene, tmp_path):
    path = tmp_path / "no_elbow.c3d"
    write_paper_c3d(path, drop="R_ELBOW")
    bpy.ops.ergoreach.add_mannequin()
    before = counts()
    with pytest.raises(RuntimeError, match="R_ELBOW") as info:
        bpy.ops.ergoreach.import_trial(filepath=str(path))
    assert "R_WRIST" in str(info.value)  # the labels the file has
    assert counts() == before
    with pytest.raises(RuntimeError, match="no such file"):
        bpy.ops.ergoreach.import_trial(filepath=str(tmp_path / "nothing.c3d"))
    assert counts() == before


def test_importing_over_an_animated_mannequin_keeps_the_users_action(scene, trial_file):
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    obj.keyframe_insert("location", frame=1)
    mine = obj.animation_data.action
    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    assert obj.animation_data.action.name == "reach measured"
    assert mine.name in bpy.data.actions and mine.use_fake_user


# --- fit -------------------------------------------------------------------------------------------


def test_fit_weights_with_no_arguments(scene, trial_file):
    from ergoreach.addon import convert, workflow
    from ergoreach.core import forward_kinematics

    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    assert bpy.ops.ergoreach.fit_weights() == {"FINISHED"}
    item = scene.ergoreach.trials[0]
    assert item.fitted and item.fit_criterion in ("C1", "C2", "C3") and item.fit_method == "fast"
    problem = workflow.trial_problem(item)
    w = np.array(item.weights)
    core = problem.criteria(w)
    assert item.c1 == pytest.approx(core["C1"], rel=1e-5)  # the stored C1 is the core's
    assert np.array(item.cross_table).reshape(3, 3)[0, 0] == pytest.approx(
        min(np.array(item.cross_table).reshape(3, 3)[:, 0]), rel=0.05
    )
    # true weights 3, 1, 1.5, 1 -> shares 46.2, 15.4, 23.1, 15.4 %
    np.testing.assert_allclose(item.segment_percent, [46.2, 15.4, 23.1, 15.4], atol=2.5)
    obj = item.mannequin
    assert obj.animation_data.action.name == "reach predicted"
    assert "reach measured" in bpy.data.actions
    pred = problem.predict_open_loop(w)
    L = workflow.trial_linkage(item)
    m = convert.model_to_world_matrix(obj)
    for k in (0, 10, item.frames - 1):
        scene.frame_set(item.start_frame + k)
        expected = (m @ np.append(forward_kinematics(L, pred[k])[4], 1))[:3]
        np.testing.assert_allclose(evaluated_wrist(obj), expected, atol=1e-4)
    # the measured and predicted curves can be switched
    bpy.ops.ergoreach.show_action(which="MEASURED")
    assert obj.animation_data.action.name == "reach measured"
    # renaming the mannequin and the actions keeps the trial working: pointers, not names
    first = item.predicted_action
    obj.name = "Someone else"
    first.name = "my edited prediction"
    item.measured_action.name = "my measurement"
    assert bpy.ops.ergoreach.fit_weights() == {"FINISHED"}
    assert item.mannequin == obj and item.predicted_action != first
    # a second fit writes a new action: the first (maybe edited by hand) is kept
    assert first.name in bpy.data.actions and first.use_fake_user
    bpy.ops.ergoreach.show_action(which="MEASURED")
    assert obj.animation_data.action.name == "my measurement"


def test_fit_options_and_errors(scene, trial_file):
    assert not bpy.ops.ergoreach.fit_weights.poll()  # nothing imported yet
    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    assert bpy.ops.ergoreach.fit_weights(criterion="C3", method="anneal", seed=4, scenario="7") == {
        "FINISHED"
    }
    item = scene.ergoreach.trials[0]
    assert item.fit_method == "anneal" and item.fit_criterion == "C3" and item.fit_seed == 4
    assert math.isnan(item.cross_table[0])  # no cross-examination asked
    with pytest.raises(RuntimeError, match="no trial named"):
        bpy.ops.ergoreach.fit_weights(trial="nope")


def test_cancelling_a_fit_keeps_a_valid_result(scene, trial_file):
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    item = scene.ergoreach.trials[0]
    calls = []

    def stop_soon(fraction, best):
        calls.append(fraction)
        return len(calls) >= 30  # Esc after 30 progress reports

    result, table = workflow.run_fit(
        workflow.trial_problem(item), method="anneal", criterion="C1", callback=stop_soon
    )
    assert result.exit_reason == "callback" and result.iterations == 30
    workflow.store_fit(bpy.context, item, result, table)
    assert item.fitted and np.all(np.isfinite(item.weights)) and item.predicted_action
    assert item.c1 == pytest.approx(
        workflow.trial_problem(item).criteria(np.array(item.weights))["C1"], rel=1e-5
    )
    # cancelled during a cross-examination: the best finished fit is kept
    calls.clear()
    result, table = workflow.run_fit(
        workflow.trial_problem(item), criterion="ALL", callback=lambda f, b: f > 0.4
    )
    assert table is None and np.all(np.isfinite(result.weights))
    # a fit that cannot be stored (its mannequin deleted) changes nothing on the trial
    c1, weights = item.c1, list(item.weights)
    bpy.data.objects.remove(item.mannequin)
    with pytest.raises(Exception, match="its mannequin is gone"):
        workflow.store_fit(bpy.context, item, result, table)
    assert item.c1 == c1 and list(item.weights) == weights


# --- bake ------------------------------------------------------------------------------------------


def add_target(scene, name, location):
    t = bpy.data.objects.new(name, None)
    scene.collection.objects.link(t)
    t.location = location
    return t


def test_bake_reach_to_a_target_from_a_script(scene):
    from ergoreach.core import minimum_jerk_path

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    scene.render.fps = 25
    target = add_target(scene, "Target", (-0.25, -0.45, 1.05))
    start = evaluated_wrist(obj)
    assert bpy.ops.ergoreach.bake_reach(source="TARGET", target="Target", duration=1.0,
                                        grip="WRIST") == {"FINISHED"}  # fmt: skip
    action = obj.animation_data.action
    assert action.name == "Mannequin reach"
    expected = minimum_jerk_path(start, np.array(target.location), 1.0, 25)
    errors = []
    for k in range(len(expected)):
        scene.frame_set(1 + k)
        errors.append(np.linalg.norm(evaluated_wrist(obj) - expected[k]))
    assert errors[-1] < 0.005 and max(errors) < 0.005
    assert max(errors) < 1e-4  # what it achieves
    fcurves = (
        action.layers[0].strips[0].channelbags[0].fcurves
        if hasattr(action, "layers")
        else action.fcurves
    )
    # seven angles, seven range-of-motion flags, the RULA score and action level and four
    # posture zones per frame, the resting arm's five angles, the gaze's four channels and
    # the reaching hand
    assert len(fcurves) == 30 and all(len(fc.keyframe_points) == 26 for fc in fcurves)
    assert sum(fc.data_path.startswith('["ergoreach_limit_theta') for fc in fcurves) == 7
    assert {'["ergoreach_rula"]', '["ergoreach_action_level"]'} <= {fc.data_path for fc in fcurves}


def test_bake_puts_the_palm_on_the_target_within_the_limits(scene):
    from ergoreach.addon import convert
    from ergoreach.core.linkage import grip_offset

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    scene.render.fps = 25
    convert.set_angles(obj, np.zeros(7))  # from the arm hanging straight
    # On the desk far to the left: the unlimited AP preset leans 77 deg sideways for it.
    target = add_target(scene, "Left", tuple(convert.model_to_world(obj, [-0.55, 0.40, 0.18])))
    assert bpy.ops.ergoreach.bake_reach(source="TARGET", target="Left", duration=1.2) == {
        "FINISHED"
    }
    last = 1 + 30
    scene.frame_set(last)
    dg = bpy.context.evaluated_depsgraph_get()
    wrist = convert.evaluated_bone_head_world(obj, "hand.R", dg)
    tip = np.array(
        obj.evaluated_get(dg).matrix_world @ obj.evaluated_get(dg).pose.bones["hand.R"].tail
    )
    palm = wrist + grip_offset(workflow_linkage(obj), "palm") * (tip - wrist) / np.linalg.norm(
        tip - wrist
    )
    assert np.linalg.norm(palm - np.array(target.location)) < 0.005
    assert np.linalg.norm(tip - wrist) == pytest.approx(0.108 * obj.ergoreach.stature, rel=1e-4)
    theta = []
    for f in range(1, last + 1):
        scene.frame_set(f)
        theta.append(convert.get_angles(obj))
    rom = convert.mannequin_rom(obj)
    assert np.all(rom.contains(np.array(theta), tol=1e-5))
    # the flags say where an angle sits at its limit: here the torso's side bend (35 deg left)
    assert obj["ergoreach_limit_theta2"] == -1
    # without limits, the paper's unlimited motion, and the rig shows it as baked (along the
    # straight path: bowed around the body, it ends in another posture)
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="Left", duration=1.2, frame_start=1,
                                 use_limits=False, avoid_body=False)  # fmt: skip
    assert not obj.ergoreach.use_limits
    scene.frame_set(last)
    assert math.degrees(convert.get_angles(obj)[1]) < -60


def workflow_linkage(obj):
    from ergoreach.addon import workflow

    return workflow.mannequin_linkage(obj)


def test_bake_from_object_path_curve_and_trial(scene, trial_file):
    from ergoreach.addon import convert, workflow

    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    item = scene.ergoreach.trials[0]
    obj = item.mannequin
    bpy.context.view_layer.objects.active = obj
    scene.frame_set(1)
    hand = evaluated_wrist(obj)
    # an animated object
    mover = add_target(scene, "Mover", tuple(hand))
    mover.keyframe_insert("location", frame=1)
    mover.location = tuple(hand + np.array([0.0, -0.2, 0.15]))
    mover.keyframe_insert("location", frame=30)
    # from frame 1 the hand is already at the path's start: no approach move, 30 frames
    assert bpy.ops.ergoreach.bake_reach(source="OBJECT_PATH", target="Mover", path_frame_start=1, path_frame_end=30,
                                        frame_start=1, grip="WRIST") == {"FINISHED"}  # fmt: skip
    scene.frame_set(15)
    np.testing.assert_allclose(
        evaluated_wrist(obj), np.array(mover.matrix_world.translation), atol=0.005
    )
    scene.frame_set(30)
    np.testing.assert_allclose(evaluated_wrist(obj), hand + [0, -0.2, 0.15], atol=0.005)
    # a curve
    curve = bpy.data.curves.new("Path", "CURVE")
    spline = curve.splines.new("POLY")
    pts = [hand + [0.0, -0.1, 0.1], hand + [0.1, -0.2, 0.2], hand + [0.15, -0.25, 0.1]]
    spline.points.add(len(pts) - 1)
    for p, q in zip(spline.points, pts):
        p.co = (*q, 1.0)
    cobj = bpy.data.objects.new("Path", curve)
    scene.collection.objects.link(cobj)
    assert bpy.ops.ergoreach.bake_reach(
        source="CURVE", target="Path", duration=1.0, frame_start=200, replace=True, grip="WRIST"
    ) == {"FINISHED"}
    last = 200 + round(0.5 * scene.render.fps) + round(1.0 * scene.render.fps)
    scene.frame_set(last)
    np.testing.assert_allclose(evaluated_wrist(obj), pts[-1], atol=0.005)
    # the reach ending at frame 30 survived the replace (other frames are kept)
    scene.frame_set(30)
    np.testing.assert_allclose(evaluated_wrist(obj), hand + [0, -0.2, 0.15], atol=0.005)
    # the trial's own hand path, with its fitted weights
    bpy.ops.ergoreach.fit_weights()
    bpy.context.view_layer.objects.active = obj
    # (fitting made the predicted action active: frame 1 is the trial's start posture)
    scene.frame_set(1)
    hand0 = evaluated_wrist(obj)
    assert bpy.ops.ergoreach.bake_reach(
        source="TRIAL", weights="TRIAL", frame_start=1, grip="WRIST"
    ) == {"FINISHED"}
    hand_path = convert.load_array(item, "hand")
    scene.frame_set(1 + item.frames - 1)
    moved = convert.world_to_model(obj, evaluated_wrist(obj)) - convert.world_to_model(obj, hand0)
    np.testing.assert_allclose(moved, hand_path[-1] - hand_path[0], atol=0.005)
    # the scene's rate changed since the import: the trial still takes its own time (it was
    # replayed a frame per stored sample, 2.5 times too fast at 60 fps for a 24 fps trial)
    scene.render.fps = 2 * round(item.rate)
    _, pred, _ = workflow.bake_reach(bpy.context, source="TRIAL", weights="TRIAL", frame_start=1,
                                     grip="WRIST", replace=True, check_scene=False)  # fmt: skip
    assert len(pred.theta) == 2 * (item.frames - 1) + 1
    scene.frame_set(len(pred.theta))
    moved = convert.world_to_model(obj, evaluated_wrist(obj)) - convert.world_to_model(obj, hand0)
    np.testing.assert_allclose(moved, hand_path[-1] - hand_path[0], atol=0.005)


def test_following_an_animated_object_keeps_time_with_it(scene):
    """The hand took 0.5 s to reach the object's path and then followed it from the path's
    first frame on, so it trailed the object by 12 frames (at 24 fps) all along. Unset, the
    bake now starts that much before the path's first frame; a Start Frame that leaves the hand
    out of step is said to, with the frame that keeps it in step."""
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    scene.render.fps = 24
    mover = add_target(scene, "Mover", (-0.25, -0.45, 1.0))
    mover.keyframe_insert("location", frame=10)
    mover.location = (-0.1, -0.5, 1.15)
    mover.keyframe_insert("location", frame=40)
    scene.frame_set(5)
    # a start given: as given, and said to be out of step
    _, pred, _ = workflow.bake_reach(bpy.context, source="OBJECT_PATH", target="Mover",
                                     path_frame_start=10, path_frame_end=40, frame_start=10,
                                     grip="WRIST")  # fmt: skip
    assert obj.animation_data.action.frame_range[:] == pytest.approx((10, 52))
    assert ("the grip point follows 'Mover' 12 frames after it (the object's frames 10-40 are "
            "the reach's 22-52): set Start Frame to -2, or leave it unset, to keep with it"
            in pred.warnings)  # fmt: skip
    # unset: the approach before the path's first frame
    scene.frame_set(5)
    bpy.ops.ergoreach.bake_reach(source="OBJECT_PATH", target="Mover", path_frame_start=10,
                                 path_frame_end=40, grip="WRIST", replace=True)  # fmt: skip
    assert obj.animation_data.action.frame_range[0] == -2 and scene.frame_current == -2
    for f in (10, 25, 40):
        scene.frame_set(f)
        np.testing.assert_allclose(evaluated_wrist(obj), mover.matrix_world.translation, atol=0.005)
    # the hand at the object's start 12 frames before the path's first, elsewhere at it: the
    # start is judged from the pose it starts from (it held there, 12 frames early, and said
    # to leave the start unset)
    scene.frame_set(10)
    at10 = add_target(scene, "At10", tuple(mover.matrix_world.translation))
    elsewhere = add_target(scene, "Elsewhere", (0.3, -0.45, 0.9))
    workflow.bake_reach(bpy.context, source="TARGET", target=at10.name, frame_start=-40,
                        grip="WRIST", check_scene=False)  # fmt: skip
    workflow.bake_reach(bpy.context, source="TARGET", target=elsewhere.name, frame_start=0,
                        grip="WRIST", replace=True, check_scene=False)  # fmt: skip
    scene.frame_set(5)
    _, pred, _ = workflow.bake_reach(bpy.context, source="OBJECT_PATH", target="Mover",
                                     path_frame_start=10, path_frame_end=40, grip="WRIST",
                                     replace=True, check_scene=False)  # fmt: skip
    assert scene.frame_current == -2 and len(pred.theta) == 43
    assert not any("follows 'Mover'" in w for w in pred.warnings), pred.warnings
    for f in (10, 40):
        scene.frame_set(f)
        np.testing.assert_allclose(evaluated_wrist(obj), mover.matrix_world.translation, atol=0.005)
    # before the scene's first frame: said; refused: the playhead stays where it was
    assert any("the reach starts at frame -2, before the scene's first (1)" in w
               for w in pred.warnings)  # fmt: skip
    scene.frame_set(5)
    obj.ergoreach.use_limits = False
    with pytest.raises(workflow.ErgoReachError, match="range of motion is off"):
        workflow.bake_reach(bpy.context, source="OBJECT_PATH", target="Mover",
                            path_frame_start=10, path_frame_end=40)  # fmt: skip
    assert scene.frame_current == 5
    obj.ergoreach.use_limits = True
    # already at the path's start: it starts there, in step
    scene.frame_set(40)
    _, pred, _ = workflow.bake_reach(bpy.context, source="OBJECT_PATH", target="Mover",
                                     path_frame_start=40, path_frame_end=50, grip="WRIST",
                                     replace=True)  # fmt: skip
    assert not any("follows 'Mover'" in w for w in pred.warnings) and len(pred.theta) == 11


def test_a_move_to_a_pose_returns_every_angle_and_the_head(scene):
    """Back along a hand path to its rest, the pseudoinverse's posture drifts (the demo's elbow
    stayed 15-16 cm higher after a reach to the shelf); source 'POSE' moves every angle to the
    pose of a frame, all together, within the range of motion."""
    from ergoreach.addon import convert, workflow

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    scene.render.fps = 25
    add_target(scene, "Shelf", (-0.3, -0.55, 1.25))
    scene.frame_set(1)
    with pytest.raises(workflow.ErgoReachError, match="has no action, so no pose at frame 1"):
        workflow.bake_reach(bpy.context, source="POSE", frame_start=10, replace=True)
    rest = convert.get_angles(obj, "RIGHT")
    workflow.bake_reach(bpy.context, source="TARGET", target="Shelf", frame_start=1)
    head = convert.get_gaze(obj)  # at frame 1 of the reach (the look has begun to turn)
    scene.frame_set(26)
    there = convert.get_angles(obj, "RIGHT")
    assert np.max(np.abs(there - rest)) > 0.3
    # refused where it would not return to the pose, or would write over it
    for fields, words in (
        ({"frame_start": 26}, "goes into the action that holds it"),  # a new action: Replace
        ({"frame_start": 1, "replace": True}, "frame 1 is where the move starts (1-26)"),
        ({"frame_start": 26, "replace": True, "pose_frame": 30}, "among the frames it writes"),
    ):
        with pytest.raises(workflow.ErgoReachError, match=re.escape(words)):
            workflow.bake_reach(bpy.context, source="POSE", **fields)
    _, pred, described = workflow.bake_reach(bpy.context, source="POSE", frame_start=26,
                                             duration=0.8, replace=True)  # fmt: skip
    assert described == "the arm, torso and head to their pose of frame 1" and len(pred.theta) == 21
    assert scene.frame_current == 26
    from ergoreach.addon import retarget

    with pytest.raises(workflow.ErgoReachError, match="is a move back to a pose"):
        retarget._bake_record(obj)  # its record has no hand path to retarget
    scene.frame_set(46)
    np.testing.assert_allclose(convert.get_angles(obj, "RIGHT"), rest, atol=1e-5)
    np.testing.assert_allclose(convert.get_gaze(obj), head, atol=1e-5)
    rom = convert.mannequin_rom(obj)
    for f in range(26, 47):  # between two postures within the limits, within them
        scene.frame_set(f)
        assert rom.contains(convert.get_angles(obj, "RIGHT"), tol=1e-5), f
    # every angle starts and stops together, along the minimum-jerk profile
    from ergoreach.core.paths import minimum_jerk_profile

    share = (pred.theta - there) / (rest - there)
    np.testing.assert_allclose(share, np.repeat(minimum_jerk_profile(21)[:, None], 7, 1), atol=1e-9)
    # a pose outside the range of motion is refused, naming the angle; nothing changes
    assert there[6] < rest[6]  # the elbow straighter up at the shelf than at rest
    upper = list(obj.ergoreach.limit_upper)
    upper[6] = (there[6] + rest[6]) / 2
    obj.ergoreach.limit_upper = upper
    action, keys = obj.animation_data.action, len(bpy.data.actions)
    with pytest.raises(workflow.ErgoReachError, match="the end posture is outside the range of "
                       "motion \\(θ7 = "):  # fmt: skip
        workflow.bake_reach(bpy.context, source="POSE", frame_start=26, replace=True)
    assert obj.animation_data.action == action and len(bpy.data.actions) == keys
    assert scene.frame_current == 46
    # into an action of the user's own (or a trial's measured one): refused, not overwritten
    own = bpy.data.actions.new("My keys")
    obj.animation_data.action = own
    with pytest.raises(workflow.ErgoReachError, match="'My keys' is no baked reach"):
        workflow.bake_reach(bpy.context, source="POSE", frame_start=60, replace=True)


def test_bake_errors_are_clear_and_change_nothing(scene):
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "Far", (0.0, -3.0, 1.0))
    before = counts()
    with pytest.raises(RuntimeError, match=r"out of reach by \d+ mm"):
        bpy.ops.ergoreach.bake_reach(source="TARGET", target="Far")
    with pytest.raises(RuntimeError, match="not found"):
        bpy.ops.ergoreach.bake_reach(source="TARGET", target="Nowhere")
    with pytest.raises(RuntimeError, match="not been fitted|no trial"):
        bpy.ops.ergoreach.bake_reach(source="TARGET", target="Far", weights="TRIAL")
    assert counts() == before and obj.animation_data is None
    # clamped on request: finite, and the hand stops short
    assert bpy.ops.ergoreach.bake_reach(source="TARGET", target="Far", allow_clamp=True) == {
        "FINISHED"
    }
    bpy.ops.object.select_all(action="DESELECT")
    bpy.context.view_layer.objects.active = None
    with pytest.raises(RuntimeError, match="no mannequin"):
        bpy.ops.ergoreach.bake_reach(source="TARGET", target="Far")


def test_bake_through_the_straight_arm_singularity(scene):
    from ergoreach.addon import convert

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    convert.set_angles(obj, np.radians([0, 0, 0, 90, 0, 0, 0]))  # arm straight forward
    hand = evaluated_wrist(obj)
    add_target(scene, "Up", tuple(hand + [0.0, 0.0, 0.1]))
    assert bpy.ops.ergoreach.bake_reach(
        source="TARGET", target="Up", weights="CUSTOM", custom=(1, 1, 1, 1), grip="WRIST"
    ) == {"FINISHED"}
    scene.frame_set(1 + 24)
    np.testing.assert_allclose(evaluated_wrist(obj), hand + [0.0, 0.0, 0.1], atol=0.005)


def test_new_action_unless_replace(scene):
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "T", (-0.25, -0.45, 1.0))
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="T")
    first = obj.animation_data.action
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="T", frame_start=40)
    second = obj.animation_data.action
    assert second != first and first.use_fake_user and first.name in bpy.data.actions
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="T", frame_start=80, replace=True)
    assert obj.animation_data.action == second


def test_a_bake_into_an_action_shared_with_a_camera_keys_the_mannequins_own_slot(scene):
    """Blender 4.4 and later: one action may animate several objects, each through its own
    slot. The bake (Replace Action) wrote into the first slot, the camera's, and moved the
    mannequin onto it: the mannequin then followed the camera's location keys (the palm 485 mm
    from the target) and lost its own, and the camera took the arm's channels."""
    from ergoreach.addon import convert, workflow
    from ergoreach.core.linkage import grip_offset

    if "slots" not in bpy.types.Action.bl_rna.properties:
        pytest.skip("actions have no slots before Blender 4.4")
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.keyframe_insert("location", frame=1)
    cam.location = (1.0, 0.0, 0.0)
    cam.keyframe_insert("location", frame=50)
    shared = cam.animation_data.action
    obj.animation_data_create().action = shared
    obj.keyframe_insert("location", frame=1)  # the mannequin's own key, in its own slot
    mine = obj.animation_data.action_slot
    assert [s.identifier for s in shared.slots] == ["OBCam", mine.identifier]
    target = add_target(scene, "T", (-0.25, -0.45, 1.0))
    # a bake into a new action: the camera's keys are not the mannequin's own motion (they
    # were read as such: "moves the mannequin itself (its location)")
    action, _, _ = workflow.bake_reach(bpy.context, source="TARGET", target="T", check_scene=False)
    assert action != shared
    obj.animation_data.action, obj.animation_data.action_slot = shared, mine
    action, pred, _ = workflow.bake_reach(
        bpy.context, source="TARGET", target="T", replace=True, check_scene=False
    )
    assert action == shared and obj.animation_data.action_slot == mine
    bags = {s.identifier: shared.layers[0].strips[0].channelbag(s) for s in shared.slots}
    assert {fc.data_path for fc in bags["OBCam"].fcurves} == {"location"}
    assert "location" in {fc.data_path for fc in bags[mine.identifier].fcurves}
    assert convert.keys_angles(shared)  # read from the slot the bake wrote
    scene.frame_set(len(pred.theta))
    dg = bpy.context.evaluated_depsgraph_get()
    wrist = convert.evaluated_bone_head_world(obj, "hand.R", dg)
    tip = np.array(
        obj.evaluated_get(dg).matrix_world @ obj.evaluated_get(dg).pose.bones["hand.R"].tail
    )
    palm = wrist + grip_offset(workflow.mannequin_linkage(obj), "palm") * (tip - wrist) / (
        np.linalg.norm(tip - wrist)
    )
    assert np.linalg.norm(palm - np.array(target.location)) < 0.002
    scene.frame_set(50)
    assert tuple(cam.location) == pytest.approx((1.0, 0.0, 0.0))
    assert tuple(obj.location) == pytest.approx((0.0, 0.0, 0.0))
    # keys written into it again while the mannequin shows another action and has been
    # renamed (its slot's identifier keeps the old name) go into its slot, not a new one
    obj.animation_data.action = bpy.data.actions.new("Other")
    obj.name = "Renamed"
    convert.write_action(obj, "x", 60, [('["ergoreach_flag"]', 0, [1.0], "x")], replace=shared)
    assert len(shared.slots) == 2 and obj.animation_data.action_slot == mine


def test_a_target_the_view_layer_does_not_evaluate_is_refused_saying_why(scene):
    """An object in an excluded collection, or disabled in viewports (itself or a collection of
    its), is not evaluated: its place is where it was when it last was. A target moved since
    then was reached at its old place, 0.27 m from its new one, without a word."""
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.add_mannequin()
    m = bpy.context.object
    coll = bpy.data.collections.new("Targets")
    scene.collection.children.link(coll)
    cup = bpy.data.objects.new("Cup", None)
    coll.objects.link(cup)
    cup.location = (-0.25, -0.45, 1.0)
    layer = bpy.context.view_layer.layer_collection.children["Targets"]
    cases = (
        ("exclude", layer, "its collection is excluded from the view layer"),
        ("hide_viewport", coll, "a collection it is in is disabled in viewports"),
        ("hide_viewport", cup, "it is disabled in viewports"),
    )
    for prop, owner, why in cases:
        bpy.context.view_layer.update()
        workflow.bake_reach(bpy.context, source="TARGET", target="Cup", check_scene=False)
        action, actions = m.animation_data.action, len(bpy.data.actions)
        setattr(owner, prop, True)
        cup.location = (-0.3, -0.2, 0.9)  # moved while not evaluated
        bpy.context.view_layer.update()
        for source in ("TARGET", "OBJECT_PATH"):
            with pytest.raises(workflow.ErgoReachError) as err:
                workflow.bake_reach(bpy.context, source=source, target="Cup", check_scene=False)
            assert "'Cup' is not evaluated, so where it stands is out of date: " + why in str(
                err.value
            )
        assert len(bpy.data.actions) == actions and m.animation_data.action == action
        setattr(owner, prop, False)
        cup.location = (-0.25, -0.45, 1.0)
    # hidden (the eye) it is still evaluated, and reached where it stands
    cup.hide_set(True)
    cup.location = (-0.3, -0.2, 0.9)
    bpy.context.view_layer.update()
    _, pred, _ = workflow.bake_reach(bpy.context, source="TARGET", target="Cup", check_scene=False)
    assert pred.final_error < 1e-3


def test_a_curve_is_followed_along_its_one_spline_whatever_gives_it_a_body(scene):
    """A curve's evaluated mesh is its tube when bevelled, its ribbon when extruded: the palm
    ended 20 mm (bevel) and 50 mm (extrusion) off the spline, along a path 44% longer. Several
    splines were joined into one path (through a stray point of an empty one). A cyclic
    spline's closing segment was left out."""
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.add_mannequin()
    m = bpy.context.object
    points = [(-0.2, -0.45, 0.85), (-0.3, -0.45, 0.95), (-0.4, -0.35, 1.0), (-0.45, -0.3, 0.9)]
    data = bpy.data.curves.new("Path", "CURVE")
    data.dimensions = "3D"
    spline = data.splines.new("POLY")
    spline.points.add(len(points) - 1)
    for p, q in zip(spline.points, points):
        p.co = (*q, 1.0)
    scene.collection.objects.link(bpy.data.objects.new("Path", data))

    def path():
        _, pred, _ = workflow.bake_reach(bpy.context, source="CURVE", target="Path",
                                         check_scene=False)  # fmt: skip
        return workflow.convert.model_to_world(m, np.asarray(m.animation_data.action[
            workflow.convert.BAKE_KEY]["path"]).reshape(-1, 3)), pred  # fmt: skip

    plain, _ = path()
    assert np.linalg.norm(plain[-1] - points[-1]) < 1e-4
    for prop, value in (("bevel_depth", 0.02), ("extrude", 0.05)):
        setattr(data, prop, value)
        followed, pred = path()
        assert np.abs(followed - plain).max() < 1e-6 and pred.final_error < 1e-3
        assert getattr(data, prop) == pytest.approx(value)  # given back
        setattr(data, prop, 0.0)
    data.splines[0].use_cyclic_u = True
    looped, _ = path()
    assert np.linalg.norm(looped[-1] - points[0]) < 1e-4
    data.splines[0].use_cyclic_u = False
    data.splines[0].points[1].co = (float("nan"), -0.45, 0.95, 1.0)  # it was said "at frame 0"
    with pytest.raises(workflow.ErgoReachError, match=re.escape(
        "curve 'Path' has a point that is not a number (point 2 of the 4 it is evaluated to)"
    )):  # fmt: skip
        workflow.bake_reach(bpy.context, source="CURVE", target="Path")
    data.splines[0].points[1].co = (*points[1], 1.0)
    data.splines.new("POLY")  # what splines.new() makes: one point at the origin
    action, actions = m.animation_data.action, len(bpy.data.actions)
    curve = bpy.data.objects["Path"]
    bpy.context.view_layer.objects.active = curve
    bpy.ops.object.mode_set(mode="EDIT")  # its splines as last left Object Mode
    with pytest.raises(workflow.ErgoReachError, match="curve 'Path' is in Edit Mode: leave it"):
        workflow.bake_reach(bpy.context, m.name, source="CURVE", target="Path")
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.view_layer.objects.active = m
    with pytest.raises(workflow.ErgoReachError, match=re.escape(
        "curve 'Path' has 2 splines (of 4, 1 points): a reach follows one; delete the others"
    )):  # fmt: skip
        workflow.bake_reach(bpy.context, source="CURVE", target="Path")
    assert len(bpy.data.actions) == actions and m.animation_data.action == action
    while len(data.splines):
        data.splines.remove(data.splines[0])
    with pytest.raises(workflow.ErgoReachError, match="curve 'Path' has no spline to follow"):
        workflow.bake_reach(bpy.context, m.name, source="CURVE", target="Path")


def test_a_mannequin_that_moves_during_the_reach_says_so_and_keeps_its_own_motion(scene):
    """The reach is predicted where the mannequin sits at its first frame. Carried by a keyed
    seat 0.3 m back over the reach, its palm ended 300 mm from the target, and the bake said
    it arrived. With its own location keyed, the bake's new action replaced that one, and the
    mannequin stopped moving."""
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.add_mannequin()
    m = bpy.context.object
    add_target(scene, "T", (-0.25, -0.45, 1.0))
    seat = add_target(scene, "Seat", (0.0, 0.0, 0.0))
    m.parent = seat
    seat.keyframe_insert("location", frame=1)
    seat.location = (0.0, -0.3, 0.0)
    seat.keyframe_insert("location", frame=25)
    scene.frame_set(1)
    _, pred, _ = workflow.bake_reach(bpy.context, source="TARGET", target="T", check_scene=False)
    assert (
        "the mannequin moves during the reach (frames 1-25: its parent 'Seat' is animated): the "
        "reach is predicted where it sits at frame 1, so the hand ends 300 mm from where it was "
        "to go; bake where the mannequin stands still to reach it"
    ) in pred.warnings
    # baked again (the mannequin now has an action of its own, of arm keys): still the seat
    _, pred, _ = workflow.bake_reach(bpy.context, source="TARGET", target="T", replace=True,
                                     check_scene=False, frame_start=1)  # fmt: skip
    assert any("(frames 1-25: its parent 'Seat' is animated)" in w for w in pred.warnings)
    # once the seat has stopped, the reach is baked without a word of it
    _, pred, _ = workflow.bake_reach(bpy.context, source="TARGET", target="T", frame_start=30,
                                     check_scene=False, replace=True)  # fmt: skip
    assert pred.final_error < 1e-3 and not any("moves during" in w for w in pred.warnings)
    # a target keyed to move is reached where it stands at the first frame, and said so
    goal = bpy.data.objects["T"]
    goal.keyframe_insert("location", frame=30)
    goal.location = (-0.25, -0.45, 1.2)
    goal.keyframe_insert("location", frame=54)
    _, pred, _ = workflow.bake_reach(bpy.context, source="TARGET", target="T", frame_start=30,
                                     check_scene=False, replace=True)  # fmt: skip
    assert (
        "target 'T' moves during the reach (frames 30-54; 200 mm by frame 54): it is reached "
        "where it stands at frame 30; to follow it, bake with Source: Animated Object"
    ) in " ".join(pred.warnings)
    m.parent = None
    m.animation_data_clear()
    # its own location keyed: a new action would drop that motion; Replace Action keeps it
    m.location = (0.0, 0.0, 0.0)
    m.keyframe_insert("location", frame=1)
    m.location = (0.0, -0.3, 0.0)
    m.keyframe_insert("location", frame=25)
    own = m.animation_data.action
    with pytest.raises(workflow.ErgoReachError, match=re.escape(
        f"Mannequin's action {own.name!r} moves the mannequin itself (its location): a bake "
        "into a new action would not, and it would stop moving; bake with Replace Action"
    )):  # fmt: skip
        workflow.bake_reach(bpy.context, source="TARGET", target="T", frame_start=30,
                            check_scene=False)  # fmt: skip
    assert m.animation_data.action == own
    workflow.bake_reach(bpy.context, source="TARGET", target="T", frame_start=30, replace=True,
                        check_scene=False)  # fmt: skip
    assert m.animation_data.action == own
    scene.frame_set(1)
    assert m.location[1] == pytest.approx(0.0)
    scene.frame_set(25)
    assert m.location[1] == pytest.approx(-0.3)


def test_a_mannequin_added_from_a_script_checks_its_arguments_and_a_removed_object(scene):
    """Removing an object from a script leaves it in the view layer's objects as None until
    the layer updates: adding a mannequin then raised AttributeError. A seat height outside
    the operator's 0.2-1.0 m built a pelvis below the floor; NaN, a two-number location and
    a duration given as text raised numpy's and Python's errors."""
    from ergoreach.addon import api

    cube = bpy.data.objects.new("Cube", bpy.data.meshes.new("Cube"))
    scene.collection.objects.link(cube)
    bpy.context.view_layer.update()
    bpy.data.objects.remove(cube)
    m = api.add_mannequin()
    assert m.ergoreach.is_mannequin and m.select_get()
    beside = api.add_mannequin(location=np.array([1.0, 0.0, 0.0]), name="Beside")  # numpy's too
    assert tuple(beside.location) == pytest.approx((1.0, 0.0, 0.0))
    objects = len(bpy.data.objects)
    for kwargs, words in (
        ({"seat_height": -1.0}, "seat_height=-1.0 m: give the seat's height above the floor, "
         "0.2-1.0 m"),
        ({"seat_height": float("nan")}, "seat_height=nan m"),
        ({"location": (1.0, 2.0)}, "location=[1.0, 2.0]: give three numbers (x, y, z)"),
    ):  # fmt: skip
        with pytest.raises(api.ErgoReachError, match=re.escape(words)):
            api.add_mannequin(**kwargs)
        assert len(bpy.data.objects) == objects
    add_target(scene, "T", (-0.25, -0.45, 1.0))
    with pytest.raises(api.ErgoReachError, match="duration must be a positive number of "
                       "seconds, got '1'"):  # fmt: skip
        api.bake(target="T", duration="1")


def test_the_bake_operator_takes_negative_frames(scene):
    """Scenes may run from negative frames; the operator took any frame below 0 for "not
    given": asked to start at -20 it baked from the current frame, 100."""
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "T", (-0.25, -0.45, 1.0))
    scene.frame_set(100)
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="T", frame_start=-20)
    assert obj.animation_data.action.frame_range[0] == -20
    scene.frame_set(100)
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="T", replace=True)  # not given
    assert obj.animation_data.action.frame_range[:] == pytest.approx((-20, 124))


def test_a_bake_while_the_body_is_in_edit_mode_is_refused(scene):
    """A script baking while the mannequin's body mesh was in Edit Mode checked the skin as
    it was last left Object Mode with: torso, thigh and resting-arm contacts in every frame,
    a bow search around them, and the bogus contacts stored on the action."""
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.add_mannequin()
    m = bpy.context.object
    body = next(c for c in m.children if c.type == "MESH")
    add_target(scene, "T", tuple(workflow.convert.model_to_world(m, [0.2, 0.4, 0.4])))
    bpy.context.view_layer.objects.active = body
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(workflow.ErgoReachError, match=re.escape(
            f"{body.name!r} of {m.name} is in Edit Mode: leave it (Tab) before baking"
        )):  # fmt: skip
            workflow.bake_reach(bpy.context, m.name, source="TARGET", target="T")
        assert m.animation_data is None or m.animation_data.action is None
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


# --- strategies, API, command line -----------------------------------------------------------------


def test_saving_the_weights_of_a_chaotic_fit_warns(scene, trial_file, capfd):
    """The example trial's fit is smooth: saved without a word. A fit whose notes say its
    criterion was chaotic (as a tennis serve's do): saved, with a warning that its weights
    will not predict other reaches."""
    from ergoreach.addon import workflow
    from ergoreach.core.fit import CHAOS_NOTE, _chaos_note

    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    bpy.ops.ergoreach.fit_weights()
    item = scene.ergoreach.trials[0]
    assert CHAOS_NOTE not in item.fit_notes and workflow.chaos_caveat(scene) is None
    capfd.readouterr()
    assert bpy.ops.ergoreach.save_strategy(name="Smooth") == {"FINISHED"}
    assert "will not predict" not in capfd.readouterr().out
    item.fit_notes = "\n".join(filter(None, [item.fit_notes, _chaos_note(0.94, "C1", 93, 40)]))
    assert bpy.ops.ergoreach.save_strategy(name="Needle") == {"FINISHED"}
    out = capfd.readouterr().out
    assert "'Needle': " + CHAOS_NOTE in out and "will not predict other reaches" in out
    assert {"Smooth", "Needle"} <= {s.name for s in workflow.saved_strategies()}
    from ergoreach.addon import api

    with pytest.warns(UserWarning, match="will not predict other reaches"):
        api.save_strategy("Needle too")
    item.fit_notes = ""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        api.save_strategy("Smooth too")


def test_strategies_save_export_import(scene, trial_file, tmp_path):
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    bpy.ops.ergoreach.fit_weights()
    assert bpy.ops.ergoreach.save_strategy(name="Mine") == {"FINISHED"}
    assert "Mine" in [s.name for s in workflow.saved_strategies()]
    out = tmp_path / "strategies.json"
    assert bpy.ops.ergoreach.export_strategies(filepath=str(out)) == {"FINISHED"}
    data = json.loads(out.read_text())
    assert data["format"] == "ergoreach-strategies" and data["strategies"][-1]["name"] == "Mine"
    data["strategies"].append({"name": "Imported", "weights": [2, 2, 1, 1, 1, 1, 1]})
    out.write_text(json.dumps(data))
    assert bpy.ops.ergoreach.import_strategies(filepath=str(out)) == {"FINISHED"}
    bpy.context.view_layer.objects.active = scene.ergoreach.trials[0].mannequin
    add_target(scene, "T", (0.0, 0.0, 0.0))
    t = bpy.data.objects["T"]
    m = bpy.context.view_layer.objects.active
    from ergoreach.addon import convert

    t.location = tuple(
        evaluated_wrist(m) + convert.model_to_world_matrix(m)[:3, :3] @ [0.0, 0.15, 0.1]
    )
    assert bpy.ops.ergoreach.bake_reach(
        source="TARGET", target="T", weights="SAVED", strategy="Imported"
    ) == {"FINISHED"}
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(RuntimeError, match="not an ErgoReach strategies file"):
        bpy.ops.ergoreach.import_strategies(filepath=str(bad))


def test_console_api_in_three_lines(scene, trial_file):
    from ergoreach.addon import api

    name = api.import_trial(str(trial_file))
    result = api.fit()
    assert result["trial"] == name and len(result["weights"]) == 7 and result["predicted_action"]
    add_target(scene, "Target", (0.0, 0.0, 0.0))
    obj = scene.ergoreach.trials[name].mannequin
    bpy.context.view_layer.objects.active = obj
    from ergoreach.addon import convert

    bpy.data.objects["Target"].location = tuple(
        convert.model_to_world_matrix(obj)[:3, :3] @ [0.0, 0.2, 0.1] + evaluated_wrist(obj)
    )
    action = api.bake(target="Target", duration=0.8, weights="TRIAL")
    assert action.name.endswith("reach")
    with pytest.raises(api.ErgoReachError):
        api.bake(target="Missing")


def test_command_line_bake_and_fit(scene, tmp_path, trial_file, capsys):
    from ergoreach.addon import command

    bpy.ops.ergoreach.add_mannequin()
    assert command.main(["bake", "--target", "-0.3,-0.4,0.9", "--render", "1"]) == 2
    assert "no active camera" in capsys.readouterr().err
    # a frame far outside the bake (each would render for minutes): refused before rendering
    assert command.main(["bake", "--target", "-0.3,-0.4,0.9", "--render", "1,99999999"]) == 2
    assert "frame(s) 99999999 are outside the scene's" in capsys.readouterr().err
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (-2.0, -2.5, 1.2)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = 32
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 1
    targets = tmp_path / "targets.csv"
    targets.write_text("name,x,y,z,duration\nnear,-0.25,-0.45,1.0,0.8\nfar,-0.1,-0.55,1.1,1.0\n")
    out = tmp_path / "baked.blend"
    code = command.main(["bake", "--targets", str(targets), "--target", "-0.3,-0.4,0.9", "--out", str(out),
                         "--render", "1,last", "--render-dir", str(tmp_path / "frames")])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0, text
    assert text.count("baked ") == 3 and out.exists()
    # numbers and 'last' together, as the README shows (it was refused)
    assert len(list((tmp_path / "frames").glob("*.png"))) == 2
    assert (
        text.count("into Mannequin reach.002 ") == 3
    )  # one action (the 2nd bake above), three reaches
    summary = tmp_path / "summary.csv"
    assert command.main(["fit", str(trial_file), str(trial_file), "--out", str(summary)]) == 0
    assert summary.read_text().count("trial,") == 2
    # on two processes forked from Blender's: the same summary, byte for byte
    pooled = tmp_path / "pooled.csv"
    assert (
        command.main(["fit", str(trial_file), str(trial_file), "--out", str(pooled), "--jobs", "2"])
        == 0
    )
    assert pooled.read_bytes() == summary.read_bytes()
    bad = tmp_path / "bad.c3d"
    bad.write_text("not a c3d\n")
    assert command.main(["fit", str(trial_file), str(bad), "--out", str(summary)]) == 1  # was 0
    assert "1 of 2 trials could not be fitted" in capsys.readouterr().err
    # the core's trial options, all of them, through the same parser
    assert command.main(["fit", str(trial_file), "--out", str(summary), "--filter", "off", "--rate", "20",
                         "--side", "right", "--markers", "paper", "--max-gap", "5"]) == 0  # fmt: skip
    # the grip point and the range of motion from the command line too
    assert (
        command.main(["bake", "--target", "-0.3,-0.4,0.9", "--grip", "wrist", "--no-limits"]) == 0
    )
    assert "into Mannequin reach" in capsys.readouterr().out
    assert command.main(["bake", "--target", "Nowhere"]) == 2
    assert "not found" in capsys.readouterr().err
    assert command.main(["nonsense"]) == 2


def test_cli_command_is_registered(ergoreach):
    from ergoreach.addon import command

    assert command._handle is not None


def test_demo_scene(ergoreach, tmp_path):
    from ergoreach.addon import convert, demo, workflow
    from ergoreach.core.linkage import grip_offset

    summary = demo.run(tmp_path, samples=1, size=48, frames=1)
    assert (tmp_path / "demo.blend").exists() and all(Path(p).exists() for p in summary["frames"])
    assert summary["criteria"]["C1"] < 1.0 and len(summary["baked"]) == 4
    scene = bpy.context.scene
    obj = scene.ergoreach.trials[0].mannequin
    assert [b[0] for b in summary["baked"]] == ["button", "shelf", "desk left", "floor right"]
    L = workflow_linkage(obj)
    for (key, start, end, err, final, limits), (_k, grip, name) in zip(
        summary["baked"], demo.REACHES
    ):
        assert err < 1e-3 and final < 1e-3
        # the workstation is laid out so that no reach takes the body through its furniture
        # (each of the four did: the hand's rest was the trial's end, over the desk and behind
        # the button panel; the items were too low for the palm held at their middle; the left
        # hand rose from its thigh through the desk; the floor took the head under the desk)
        assert not [line for line in limits if "through" in line or "inside" in line], limits
        # the grip point is on the object itself, not on a target moved to make up for the hand
        scene.frame_set(end)
        # the right hand reaches, across the body to the desk's far left too
        hand = "RIGHT" if obj[convert.REACHING_HAND_KEY] > 0 else "LEFT"
        assert hand == "RIGHT", key
        dg = bpy.context.evaluated_depsgraph_get()
        ev = obj.evaluated_get(dg)
        bone = ev.pose.bones[f"hand.{hand[0]}"]
        wrist = np.array(ev.matrix_world @ bone.head)
        tip = np.array(ev.matrix_world @ bone.tail)
        point = wrist + grip_offset(L, grip.lower()) * (tip - wrist) / np.linalg.norm(tip - wrist)
        target = np.array(bpy.data.objects[name].matrix_world.translation)
        assert np.linalg.norm(point - target) < 0.005, key
        rom = convert.mannequin_rom(obj, hand)
        for f in range(start, end + 1):
            scene.frame_set(f)
            assert rom.contains(convert.get_angles(obj, hand), tol=1e-5), (key, f)
    assert convert.load_array(scene.ergoreach.trials[0], "theta").shape[1] == 7
    # every reach starts from the one rest posture: the moves back to it are joint by joint
    # (back along the path to the rest, the elbow stayed 15-16 cm higher after shelf and desk)
    starts = []
    for _k, start, *_ in summary["baked"]:
        scene.frame_set(start)
        starts.append(convert.get_angles(obj, "RIGHT"))
    np.testing.assert_allclose(starts, [starts[0]] * 4, atol=1e-5)
    # What the scene check stored, the moves back to rest included: nothing in any reach, and
    # every frame checked. A move back starts with the hand in what it held and may leave it
    # through its side (the forearm, from the tall shelf item).
    action = obj.animation_data.action
    assert list(action.get(workflow.UNCHECKED_KEY, [])) == []
    reaching = {f for _k, start, end, *_ in summary["baked"] for f in range(start, end + 1)}
    stored = {**workflow.contacts(action), **workflow.own_contacts(action)}
    items = {name for _k, _g, name in demo.REACHES}
    assert set(stored) <= items and not reaching & {f for v in stored.values() for f in v}, stored


# --- assessment ------------------------------------------------------------------------------------


def test_bakes_are_assessed_per_frame_like_the_core(scene, tmp_path, capsys):
    from ergoreach.addon import command, convert, workflow
    from ergoreach.core.assess import assess, neck_score

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    scene.render.fps = 25
    add_target(scene, "Left", tuple(convert.model_to_world(obj, [-0.55, 0.40, 0.18])))
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="Left", duration=1.2)
    action = obj.animation_data.action
    summary = action["ergoreach_assessment"]
    assert action["ergoreach_mannequin"] == obj and summary["frames"] == 31
    frames, theta = convert.action_angles(action)
    head = convert.action_gaze(action, frames)  # the gaze's keys score RULA's neck
    core = assess(workflow.mannequin_linkage(obj), theta, 25.0, head=head)
    assert neck_score(head).max() >= 2  # it looks down and to the left at the desk
    keyed = []
    for f in frames:
        scene.frame_set(int(f))
        keyed.append((obj["ergoreach_rula"], obj["ergoreach_action_level"]))
    assert [k[0] for k in keyed] == core.rula.grand.tolist()
    assert [k[1] for k in keyed] == core.rula.action_level.tolist()
    assert summary["rula_max"] == int(core.rula.grand.max()) >= 4  # far left: a poor posture
    # a second design: a near target, compared in the table of assessed actions
    add_target(scene, "Near", tuple(convert.model_to_world(obj, [0.3, 0.45, 0.2])))
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="Near", duration=1.0, frame_start=1)
    rows = workflow.assessed_actions(obj)
    assert len(rows) == 2
    assert rows[1]["ergoreach_assessment"]["rula_max"] < summary["rula_max"]
    obj.name = "Renamed"  # the action keeps its mannequin by pointer
    assert len(workflow.assessed_actions(obj)) == 2
    assert bpy.ops.ergoreach.assess_action() == {"FINISHED"}
    # and from the command line, for a studio's batch
    out = tmp_path / "assess"
    assert command.main(["assess", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Renamed" in text and "RULA max" in text
    data = json.loads(next(out.glob("*.json")).read_text())
    assert len(data["frames"]) == 26 and data["summary"]["rula_max"] >= 1
    assert command.main(["assess", "--out", str(out), "--action", "Nope"]) == 2
    # an action that keys no angle (a cube's location) was scored as a posture (RULA 2) and
    # written into; a mannequin with no action was left showing the assessed one; with two
    # mannequins the one JSON was written twice
    cube = bpy.data.objects.new("Cube", None)
    scene.collection.objects.link(cube)
    cube.keyframe_insert("location", frame=1)
    cube.location.x = 1.0
    cube.keyframe_insert("location", frame=20)
    moved = cube.animation_data.action
    channels = len(list(convert.read_fcurves(moved)))
    with pytest.raises(workflow.ErgoReachError, match="keys none of a mannequin's angles"):
        workflow.assess_action(bpy.context, obj, moved)
    assert len(list(convert.read_fcurves(moved))) == channels
    bpy.ops.ergoreach.add_mannequin()
    other = bpy.context.object
    assert command.main(["assess", "--out", str(out), "--action", action.name]) == 2
    assert "say whose with --mannequin" in capsys.readouterr().err
    workflow.assess_action(bpy.context, other, action)
    assert other.animation_data is None or other.animation_data.action is None


def test_reach_envelopes_follow_the_mannequin(scene):
    from ergoreach.addon import convert

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    assert bpy.ops.ergoreach.add_reach_envelope(samples=3000) == {"FINISHED"}
    still = bpy.data.objects["Mannequin reach, torso still"]
    free = bpy.data.objects["Mannequin reach, torso free"]
    assert still.parent == obj and free.parent == obj
    assert still.users_collection[0].name == "Mannequin reach envelopes"
    info = still["ergoreach_envelope"]
    assert info["max_forward_m"] == pytest.approx(workflow_linkage(obj).arm_length + 0.3 * 0.108 * 1.75,
                                                  abs=2e-3)  # the palm, straight ahead  # fmt: skip
    # the mesh sits where the core put it, and moves with the mannequin
    obj.location = (1.0, 2.0, 0.0)
    bpy.context.view_layer.update()
    v = np.array([free.matrix_world @ free.data.vertices[0].co])[0]
    from ergoreach.core.envelope import reach_envelope

    env = reach_envelope(workflow_linkage(obj), convert.mannequin_rom(obj), "free", "palm", 3000, 0)
    np.testing.assert_allclose(v, convert.model_to_world(obj, env.vertices[0]), atol=1e-5)
    # again: replaced, not duplicated
    assert bpy.ops.ergoreach.add_reach_envelope(samples=3000) == {"FINISHED"}
    assert len([o for o in bpy.data.objects if "reach, torso" in o.name]) == 2
    # the left hand's: the right one's mirrored (x -> -x in the model frame), beside it
    assert bpy.ops.ergoreach.add_reach_envelope(samples=3000, hand="LEFT") == {"FINISHED"}
    left = bpy.data.objects["Mannequin reach, torso free, left hand"]
    bpy.context.view_layer.update()
    got = convert.world_to_model(obj, np.array(left.matrix_world @ left.data.vertices[0].co))
    np.testing.assert_allclose(got, convert.mirror_points(env.vertices[0]), atol=1e-5)
    assert len([o for o in bpy.data.objects if "reach, torso" in o.name]) == 4


def test_reach_envelopes_leave_the_users_namesakes_alone(scene):
    """A user's mesh and material named like an envelope: the envelope was made again by name,
    so the user's object was deleted and the material recoloured. Now ours get '.001', the
    user's stay as they were, a second run replaces ours only, and a collection of envelopes
    unlinked from the scene is linked again (they were made into it unseen)."""
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    mine = bpy.data.objects.new("Mannequin reach, torso still", bpy.data.meshes.new("mine"))
    scene.collection.objects.link(mine)
    paint = bpy.data.materials.new("Mannequin reach, torso free")
    paint.diffuse_color = (0.1, 0.2, 0.3, 1.0)
    folder = bpy.data.collections.new("Mannequin reach envelopes")  # a user's, of that name
    counts = []
    for _ in range(3):
        assert bpy.ops.ergoreach.add_reach_envelope(samples=3000) == {"FINISHED"}
        ours = sorted(
            o.name for o in bpy.data.objects if o.parent == obj and "ergoreach_envelope" in o
        )
        assert ours == ["Mannequin reach, torso free", "Mannequin reach, torso still.001"]
        counts.append((len(bpy.data.collections), len(bpy.data.materials), len(bpy.data.meshes)))
    assert counts[0] == counts[1] == counts[2]  # made again, not piled up (collections did)
    assert not folder.objects and not folder.get("ergoreach_envelope_of")
    assert bpy.data.objects["Mannequin reach, torso still"] == mine and mine.data.name == "mine"
    assert tuple(paint.diffuse_color) == pytest.approx((0.1, 0.2, 0.3, 1.0))
    assert bpy.data.objects["Mannequin reach, torso free"].data.materials[0] != paint
    coll = bpy.data.objects["Mannequin reach, torso free"].users_collection[0]
    scene.collection.children.unlink(coll)
    assert bpy.ops.ergoreach.add_reach_envelope(samples=3000) == {"FINISHED"}
    assert coll in scene.collection.children_recursive
    assert all(o.users_collection[0] == coll for o in bpy.data.objects if o.parent == obj
               and "ergoreach_envelope" in o)  # fmt: skip


def test_segments_show_their_posture_zone(scene):
    from ergoreach.addon import convert

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    scene.render.fps = 25
    add_target(scene, "Left", tuple(convert.model_to_world(obj, [-0.55, 0.40, 0.18])))
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="Left", duration=1.2)
    mats = obj.children[0].data.materials
    assert [m.name for m in mats] == ["Mannequin skin", "Mannequin trunk", "Mannequin upper arm",
                                      "Mannequin forearm", "Mannequin upper arm.L",
                                      "Mannequin forearm.L"]  # fmt: skip

    def colours(frame):
        scene.frame_set(frame)
        dg = bpy.context.evaluated_depsgraph_get()
        return [tuple(round(c, 2) for c in m.evaluated_get(dg).diffuse_color[:3]) for m in mats[1:]]

    skin = tuple(round(c, 2) for c in mats[0].diffuse_color[:3])
    assert colours(31) == [skin] * 5  # off by default
    obj.ergoreach.show_zones = True
    green, red = (0.3, 0.69, 0.29), (0.89, 0.1, 0.11)
    assert colours(1) == [green, green, green, skin, skin]  # seated; the left arm rests
    end = colours(31)
    assert end[0] == red  # the trunk twisted and bent far to the left: not recommended
    assert obj[convert.zone_property("trunk asymmetry")] == 2
    # a left-hand reach colours the left arm, and the resting right arm keeps its skin
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="Left", duration=1.2, hand="LEFT",
                                 frame_start=1)  # fmt: skip
    c = colours(31)
    assert c[1:3] == [skin, skin] and skin not in c[3:], c


def test_measured_and_predicted_angles_overlay_in_degrees(scene, trial_file):
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    bpy.ops.ergoreach.fit_weights()
    item = scene.ergoreach.trials[0]
    problem = workflow.trial_problem(item)
    predicted = np.degrees(problem.predict_open_loop(np.array(item.weights)))
    measured = np.degrees(problem.theta)
    for action in (item.predicted_action, item.measured_action):  # both, whichever is shown
        curves = {fc.data_path: fc for fc in convert.read_fcurves(action)}
        for i in range(7):
            for motion, values in (("measured", measured), ("predicted", predicted)):
                fc = curves[f'["ergoreach_{motion}_theta{i + 1}"]']
                got = [fc.evaluate(item.start_frame + k) for k in range(item.frames)]
                np.testing.assert_allclose(got, values[:, i], atol=1e-3)
    assert bpy.ops.ergoreach.show_angle_curves() == {"FINISHED"}
    shown = [fc for fc in convert.read_fcurves(item.mannequin.animation_data.action) if not fc.hide]
    assert len(shown) == 14 and all(fc.select for fc in shown)
    rna = item.mannequin.id_properties_ui("ergoreach_predicted_theta1").as_dict()
    assert "torso flexion" in rna["description"] and "not clinical" in rna["description"]


def test_trials_list_remove_and_pickers(scene, trial_file):
    from ergoreach.addon import prefs

    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    bpy.ops.ergoreach.import_trial(filepath=str(trial_file))
    trials = scene.ergoreach.trials
    assert [t.name for t in trials] == ["reach", "reach.001"] and scene.ergoreach.active_trial == 1
    first_measured = trials[0].measured_action
    assert bpy.ops.ergoreach.remove_trial(trial="reach") == {"FINISHED"}
    assert [t.name for t in trials] == ["reach.001"] and scene.ergoreach.active_trial == 0
    assert "reach" not in bpy.data.objects and "reach WRIST" not in [
        o.name for o in bpy.data.objects
    ]
    assert first_measured.use_fake_user  # the motion is kept
    assert trials[0].mannequin is not None
    # the bake panel's pickers only offer what fits
    settings = scene.ergoreach
    mannequin = trials[0].mannequin
    rna = settings.bl_rna.properties
    curve = bpy.data.objects.new("Path", bpy.data.curves.new("Path", "CURVE"))
    scene.collection.objects.link(curve)
    target = add_target(scene, "Cup", (0.1, -0.4, 0.9))
    from ergoreach.addon.properties import _is_curve, _is_target

    assert _is_target(settings, target) and not _is_target(settings, mannequin)
    assert not _is_target(settings, mannequin.children[0])  # its body
    assert _is_curve(settings, curve) and not _is_curve(settings, target)
    settings.bake_target, settings.bake_curve = target, curve
    # the operator's object and trial fields offer what exists as you type
    from ergoreach.addon.bake_ops import _mannequin_names, _object_names, _search, _trial_names

    assert _search(_object_names)(None, bpy.context, "cu") == ["Cup"]
    assert _search(_mannequin_names)(None, bpy.context, "") == [mannequin.name]
    assert _search(_trial_names)(None, bpy.context, "REACH") == ["reach.001"]
    assert rna["bake_target"].fixed_type.identifier == "Object"
    # preferences: built-in defaults where the add-on has none registered in Blender
    assert prefs.get("grip") == "PALM" and prefs.get("fit_method") == "fast"
    bpy.context.view_layer.objects.active = mannequin
    assert bpy.ops.ergoreach.bake_reach("INVOKE_DEFAULT", target="Cup") == {"FINISHED"}


def test_import_several_files_at_once(scene, tmp_path):
    a, b = tmp_path / "a.c3d", tmp_path / "b.c3d"
    write_paper_c3d(a, seed=1)
    write_paper_c3d(b, seed=2)
    files = [{"name": "a.c3d"}, {"name": "b.c3d"}]
    assert bpy.ops.ergoreach.import_trial(directory=str(tmp_path), files=files) == {"FINISHED"}
    assert [t.name for t in scene.ergoreach.trials] == ["a", "b"]
    with pytest.raises(RuntimeError, match="no trial file given"):
        bpy.ops.ergoreach.import_trial()
    # one file of three refused: the other two come in (it cancelled with them kept, so with
    # no undo step and no word of them); none at all: cancelled, nothing made
    write_paper_c3d(tmp_path / "broken.c3d", drop="R_WRIST")
    write_paper_c3d(tmp_path / "c.c3d", seed=3)
    files = [{"name": "a.c3d"}, {"name": "broken.c3d"}, {"name": "c.c3d"}]
    assert bpy.ops.ergoreach.import_trial(directory=str(tmp_path), files=files) == {"FINISHED"}
    assert [t.name for t in scene.ergoreach.trials] == ["a", "b", "a.001", "c"]
    # the trial's empties deleted: the next import of the same file still gets a name of its
    # own (it got 'c' again, and fits and removals by name found the old one)
    for o in [o for o in bpy.data.objects if o.name == "c" or o.parent and o.parent.name == "c"]:
        bpy.data.objects.remove(o)
    assert bpy.ops.ergoreach.import_trial(directory=str(tmp_path), files=[{"name": "c.c3d"}])
    assert [t.name for t in scene.ergoreach.trials][-2:] == ["c", "c.001"]
    objects = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match="none of the 2 files was imported"):
        bpy.ops.ergoreach.import_trial(directory=str(tmp_path), files=[{"name": "broken.c3d"}] * 2)
    assert len(bpy.data.objects) == objects
    # a trial recorded 0.8 m further along goes onto the mannequin the first file made: no
    # move to warn of (it said to import with no mannequin active, which is what was done)
    from ergoreach.core.landmark_csv import write_landmark_csv
    from ergoreach.core.readers import read_trial

    raw = read_trial(a)
    write_landmark_csv(tmp_path / "moved.csv", np.arange(raw.frames) / raw.rate,
                       {k: raw.positions[:, i] + [0.8, 0.0, 0.0]
                        for i, k in enumerate(raw.labels)})  # fmt: skip
    for o in list(bpy.data.objects):
        o.select_set(False)
    bpy.context.view_layer.objects.active = None
    files = [{"name": "a.c3d"}, {"name": "moved.csv"}]
    assert bpy.ops.ergoreach.import_trial(directory=str(tmp_path), files=files) == {"FINISHED"}
    assert "was moved" not in scene.ergoreach.trials["moved"].warnings


def test_a_target_whose_parent_is_scaled_to_zero_is_refused_by_name(scene):
    """A parent scaled to zero puts its child at its own origin, wherever the child's location
    puts it, and draws the child nowhere: the hand went there (25 cm from where the target
    had been) and the bake said nothing. It is refused, naming the parent scaled to zero."""
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.add_mannequin()
    m = bpy.context.object
    shelf = add_target(scene, "Shelf", (0.0, 0.0, 0.0))
    tray = add_target(scene, "Tray", (-0.2, -0.5, 0.75))
    tray.parent = shelf
    cup = add_target(scene, "Cup", (-0.05, 0.0, 0.25))
    cup.parent = tray
    bpy.context.view_layer.update()
    workflow.bake_reach(bpy.context, source="TARGET", target="Cup")  # reachable
    action = m.animation_data.action
    actions = len(bpy.data.actions)
    for scaled, scale in (
        (tray, (0.0, 0.0, 0.0)),
        (shelf, (0.0, 0.0, 0.0)),
        (tray, (1.0, 1.0, 0.0)),
    ):
        scaled.scale = scale
        bpy.context.view_layer.update()
        with pytest.raises(workflow.ErgoReachError) as err:
            workflow.bake_reach(bpy.context, source="TARGET", target="Cup")
        assert f"'Cup' is not where its location puts it: '{scaled.name}' is scaled" in str(
            err.value
        )
        assert f"give '{scaled.name}' a scale other than 0" in str(err.value)
        with pytest.raises(RuntimeError, match="is scaled to zero"):
            bpy.ops.ergoreach.bake_reach(target="Cup")
        assert len(bpy.data.actions) == actions and m.animation_data.action == action
        scaled.scale = (1.0, 1.0, 1.0)
    # flattened along an axis the child's offset does not use: its place is kept
    tray.scale = (1.0, 1.0, 0.0)
    cup.location = (-0.05, 0.05, 0.0)
    bpy.context.view_layer.update()
    _, pred, _ = workflow.bake_reach(bpy.context, source="TARGET", target="Cup")
    assert pred.final_error < 1e-3
    tray.scale = (1.0, 1.0, 1.0)
    # an animated object whose parent is scaled to zero for a few frames, and a curve scaled
    # to zero (its points all at its origin): the same, with the frames
    for f, k in ((1, 1.0), (5, 0.0), (8, 1.0)):
        tray.scale = (k, k, k)
        tray.keyframe_insert("scale", frame=f)
    from ergoreach.addon import convert

    for fc in convert.read_fcurves(tray.animation_data.action):
        for key in fc.keyframe_points:
            key.interpolation = "CONSTANT"
    path = bpy.data.curves.new("Path", "CURVE")
    spline = path.splines.new("POLY")
    spline.points.add(1)
    spline.points[0].co, spline.points[1].co = (-0.2, -0.4, 0.9, 1.0), (-0.25, -0.5, 1.0, 1.0)
    curve = bpy.data.objects.new("Path", path)
    scene.collection.objects.link(curve)
    curve.scale = (0.0, 0.0, 0.0)
    scene.frame_set(1)
    action, actions = m.animation_data.action, len(bpy.data.actions)  # the tray's own too
    for fields, words in (
        ({"source": "OBJECT_PATH", "target": "Cup", "path_frame_start": 1, "path_frame_end": 10},
         "animated object 'Cup' is not where its location puts it in frames 5-7: 'Tray' is scaled"),
        ({"source": "CURVE", "target": "Path"},
         "curve 'Path' is not where its points put it: 'Path' is scaled to zero (scale (0.0, 0.0, "
         "0.0)), which collapses them; give 'Path' a scale other than 0"),
    ):  # fmt: skip
        with pytest.raises(workflow.ErgoReachError, match=re.escape(words)):
            workflow.bake_reach(bpy.context, **fields)
        assert len(bpy.data.actions) == actions and m.animation_data.action == action
        assert scene.frame_current == 1


def test_bad_input_from_scripts_and_the_command_line_changes_nothing(
    scene, tmp_path, capsys, trial_file
):
    from ergoreach.addon import api, command, workflow

    bpy.ops.ergoreach.add_mannequin()
    bad_targets = tmp_path / "bad.csv"
    for text, words in [("name,x,y,z,duration\na,0.1,0.2,0.3,abc\n", "not a number of seconds"),
                        ("name,x,y\na,0.1,0.2\n", "x, y and z"),
                        ("name,x,y,z\na,0.1,nan,0.3\n", "finite")]:  # fmt: skip
        bad_targets.write_text(text)
        assert command.main(["bake", "--targets", str(bad_targets)]) == 2
        assert words in capsys.readouterr().err
    for argv, words in [(["bake", "--target", "-0.3,-0.4,0.9", "--weights", "a,b,c,d"], "comma-separated"),
                        (["bake", "--targets", str(tmp_path / "none.csv")], "no such file"),
                        (["fit", str(trial_file), "--out", str(tmp_path / "no" / "s.csv")], "there is no folder"),
                        # outputs checked before any work: not an input, in a folder, a folder
                        (["fit", str(trial_file), "--out", str(trial_file)], "one of this command's input files"),
                        (["bake", "--targets", str(bad_targets), "--out", str(bad_targets)], "input files"),
                        (["bake", "--target", "0.3,-0.4,1.0", "--out", str(tmp_path / "no" / "x.blend")], "no folder"),
                        (["bake", "--target", "0.3,-0.4,1.0", "--out", str(tmp_path)], "is a folder"),
                        (["bake", "--target", "0.3,-0.4,1.0", "--render", "last", "--render-dir", str(bad_targets)],
                         "is a file, not a folder"),
                        (["assess", "--out", str(bad_targets)], "is a file, not a folder"),
                        # numbers checked at the parser, frames before the bake (were accepted)
                        (["fit", str(trial_file), "--jobs", "0"], "--jobs '0' must be from 1"),
                        (["bake", "--target", "0.3,-0.4,1.0", "--render", "1,x"], "give frame numbers")]:  # fmt: skip
        before = (trial_file.read_bytes(), bad_targets.read_bytes(), sorted(tmp_path.iterdir()))
        actions = len(bpy.data.actions)
        assert command.main(argv) == 2, argv
        assert (
            trial_file.read_bytes(),
            bad_targets.read_bytes(),
            sorted(tmp_path.iterdir()),
        ) == before
        assert len(bpy.data.actions) == actions, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert err[-1].startswith("error: ") and words in err[-1], err
    with pytest.raises(api.ErgoReachError, match="custom weights"):
        api.bake(target="x", weights="CUSTOM", custom="abc")
    # a folder to export into wrote a sibling file named after it; an empty strategy name was
    # saved and then chosen by strategy=""
    with pytest.raises(api.ErgoReachError, match="is a folder: give the name of the .bvh file"):
        api.export(str(tmp_path))
    assert not tmp_path.with_suffix(".bvh").exists()
    with pytest.raises(api.ErgoReachError, match="a strategy needs a name"):
        api.save_strategy(" ", weights=[1, 1, 1, 1])
    with pytest.raises(RuntimeError, match="keyframes keep"):
        add_target(scene, "T", (-0.25, -0.45, 1.0))
        bpy.ops.ergoreach.bake_reach(target="T", frame_start=20_000_000)
    # a refused import leaves the scene's rate as it was
    scene.render.fps = 24
    broken = tmp_path / "broken.c3d"
    write_paper_c3d(broken, drop="R_WRIST")
    with pytest.raises(RuntimeError):
        bpy.ops.ergoreach.import_trial(filepath=str(broken), adjust_scene=True)
    assert scene.render.fps == 24
    # a corrupt strategies file is set aside, and saving works again
    path = workflow.user_dir() / workflow.STRATEGY_FILE
    path.write_text("{not json")
    with pytest.raises(api.ErgoReachError, match="set aside as"):
        workflow.saved_strategies()
    assert not path.exists() and list(path.parent.glob("strategies.unreadable-*.json"))
    api.save_strategy("after", weights=(1, 2, 3, 4))
    assert [s.name for s in workflow.saved_strategies()] == ["after"]
    for p in path.parent.glob("strategies*.json"):
        p.unlink()


def test_bake_with_auto_and_strategy_model_weights(scene, tmp_path):
    from ergoreach.addon import convert, workflow
    from ergoreach.core.strategy_model import StrategyModel

    bpy.ops.ergoreach.add_mannequin()
    m = bpy.context.object
    up = evaluated_wrist(m) + convert.model_to_world_matrix(m)[:3, :3] @ [0.0, 0.05, 0.3]
    add_target(scene, "Up", tuple(up))
    _, pred, described = workflow.bake_reach(bpy.context, source="TARGET", target="Up",
                                             weights="AUTO", grip="WRIST")  # fmt: skip
    assert "up-down" in described and pred.final_error < 1e-3
    saved = workflow.user_dir() / workflow.STRATEGY_MODEL_FILE
    saved.unlink(missing_ok=True)
    try:
        actions = len(bpy.data.actions)
        with pytest.raises(RuntimeError, match="no strategy model saved"):
            bpy.ops.ergoreach.bake_reach(source="TARGET", target="Up", weights="MODEL")
        assert len(bpy.data.actions) == actions  # refused before any work
        model = StrategyModel(np.log([4.0, 1.0, 2.0, 1.0]), np.zeros((4, 8)), np.zeros(8),
                              np.ones(8), 1.0, 12)  # fmt: skip
        model.save(tmp_path / "model.json")
        assert bpy.ops.ergoreach.load_strategy_model(filepath=str(tmp_path / "model.json")) == {
            "FINISHED"
        }
        _, pred, described = workflow.bake_reach(bpy.context, source="TARGET", target="Up",
                                                 weights="MODEL", grip="WRIST")  # fmt: skip
        assert "strategy model (12 trials)" in described and pred.final_error < 1e-3
        # at the fingertips the model's features are read in the wrist's terms (a prediction
        # of where the wrist ends): the bake still arrives
        _, pred, described = workflow.bake_reach(bpy.context, source="TARGET", target="Up",
                                                 weights="MODEL", grip="FINGERTIPS")  # fmt: skip
        assert "strategy model (12 trials)" in described and pred.final_error < 1e-3
        (tmp_path / "bad.json").write_text(json.dumps({"format": "nope"}))
        with pytest.raises(RuntimeError, match="not an ErgoReach strategy model"):
            bpy.ops.ergoreach.load_strategy_model(filepath=str(tmp_path / "bad.json"))
        assert StrategyModel.load(saved).trials == 12  # the good one stays
    finally:
        saved.unlink(missing_ok=True)


def test_design_check_bakes_each_body_and_reports_reach_and_score(scene):
    from ergoreach.addon import convert, ids, rig, workflow
    from ergoreach.core.linkage import stature_at_percentile

    bpy.ops.ergoreach.add_mannequin()
    ref = bpy.context.object
    from ergoreach.core.linkage import Linkage

    # a shelf ahead and up, farther from L5/S1 than the small woman's arm and torso reach,
    # nearer than the tall man's
    reach = [Linkage.from_percentile(s, p).max_reach for s, p in (("FEMALE", 5), ("MALE", 95))]
    direction = np.array([0.1, 0.8, 0.6]) / np.linalg.norm([0.1, 0.8, 0.6])
    far = convert.model_to_world(ref, direction * np.mean(reach))
    add_target(scene, "Shelf", tuple(np.asarray(far).ravel()))
    before = len(bpy.data.objects)
    rows = workflow.design_check(bpy.context, "Shelf", grip="WRIST")
    assert [r["body"] for r in rows] == ["F5", "M50", "M95"]
    assert [round(r["stature_m"], 4) for r in rows] == [
        round(stature_at_percentile(s, p), 4) for s, p in workflow.DESIGN_CHECK_BODIES
    ]
    # a far shelf: the small woman stops short, the tall man reaches it; each is scored
    assert not rows[0]["reached"] and rows[0]["missing_mm"] > 1.0
    assert rows[2]["reached"] and all(r["rula_max"] >= 1 for r in rows)
    assert all(r["through_torso"] == "" for r in rows)  # the arm stays out of the torso
    assert bpy.context.view_layer.objects.active == ref  # the user's mannequin stays active
    for r in rows:  # every checked body sits where the reference does, back to its back
        obj = bpy.data.objects[r["mannequin"]]
        at = convert.world_to_model(ref, np.array(obj.matrix_world.translation))
        home = convert.world_to_model(ref, np.array(ref.matrix_world.translation))
        ahead = rig.RADIUS[ids.SPINE] * (r["stature_m"] - ref.ergoreach.stature)
        assert np.allclose(at - home, [0.0, ahead, 0.0], atol=1e-6)
    side = workflow.design_check(bpy.context, "Shelf", "F50,M50", layout="SIDE_BY_SIDE")
    a, b = (bpy.data.objects[r["mannequin"]] for r in side)
    assert np.linalg.norm(np.array(b.matrix_world.translation - a.matrix_world.translation)) > 0.9
    assert bpy.ops.ergoreach.design_check(target="Shelf", bodies="M50") == {"FINISHED"}
    n = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match="percentile 1-99"):
        bpy.ops.ergoreach.design_check(target="Shelf", bodies="M50,X3")
    with pytest.raises(RuntimeError, match="not found"):
        bpy.ops.ergoreach.design_check(target="Nope")
    assert len(bpy.data.objects) == n  # a refused check leaves nothing behind
    assert len(bpy.data.objects) > before


def test_a_rig_with_a_bone_deleted_is_named_not_a_traceback(scene, trial_file):
    """forearm.R deleted in Edit Mode: the bake raised KeyError from the pose reader, the fit
    keyed a prediction for the missing bone, and the sidebar's angle fields raised on every
    redraw. Now each operation names the bone and what to do, before any work, and the fields
    read 0."""
    from ergoreach.addon import api

    name = api.import_trial(str(trial_file))
    obj = scene.ergoreach.trials[name].mannequin
    add_target(scene, "T", (0.3, -0.4, 1.0))
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    obj.data.edit_bones.remove(obj.data.edit_bones["forearm.R"])
    bpy.ops.object.mode_set(mode="OBJECT")
    actions = len(bpy.data.actions)
    words = "rig lacks the bone(s) forearm.R"
    with pytest.raises(RuntimeError, match=re.escape(words)):
        bpy.ops.ergoreach.bake_reach(target="T")
    with pytest.raises(api.ErgoReachError, match=re.escape(words)):
        api.fit()
    with pytest.raises(RuntimeError, match=re.escape(words)):
        bpy.ops.ergoreach.assess_action()
    assert len(bpy.data.actions) == actions
    assert obj.ergoreach.theta7 == 0.0
    obj.ergoreach.theta7 = 0.5  # ignored, not an error
    # what needs no pose still works (the rig check refused these too): its range of motion,
    # and a design check placed where it sits
    assert api.get_limits()["limits_deg"] == api.get_limits(obj.name)["limits_deg"]
    api.set_limits("off")
    assert api.get_limits() is None
    assert bpy.ops.ergoreach.reset_range_of_motion() == {"FINISHED"}
    assert api.get_limits() is not None
    from ergoreach.addon import workflow

    (row,) = workflow.design_check(bpy.context, "T", "M50", hand="RIGHT", check_scene=False)
    assert row["reached"], row


def test_importing_onto_a_placed_mannequin_says_it_moved_it(scene, trial_file):
    """A mannequin placed at a workstation is moved to the trial's pelvis by an import onto it:
    that now says so (it was silent, and its baked reaches no longer met their targets)."""
    from ergoreach.addon import workflow

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    obj.location, obj.rotation_euler.z = (2.0, 1.0, 0.0), 1.0
    bpy.context.view_layer.update()
    where = obj.matrix_world.copy()
    _, warnings = workflow.import_trial(bpy.context, str(trial_file))
    (note,) = [w for w in warnings if "was moved" in w]
    assert "import with no mannequin active" in note and obj.matrix_world != where


def test_a_failed_import_onto_a_mannequin_leaves_it_showing_its_action(
    scene, trial_file, monkeypatch
):
    """An import that fails after the measured action is made (here the assessment, its last
    step) removes that action: the mannequin showed no action afterwards, its baked reach
    unassigned. Now it shows the reach again, in its place, the action's fake user as it was."""
    from ergoreach.addon import api, workflow

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "Near", (-0.25, -0.45, 1.0))
    api.bake(target="Near")
    baked = obj.animation_data.action
    fake = baked.use_fake_user
    slot = getattr(obj.animation_data, "action_slot", None)  # Blender 4.4 and later
    where, actions = obj.matrix_basis.copy(), len(bpy.data.actions)

    def fails(*args, **kwargs):
        raise RuntimeError("the assessment failed")

    monkeypatch.setattr(workflow, "assess_action", fails)
    with pytest.raises(RuntimeError, match="the assessment failed"):
        workflow.import_trial(bpy.context, str(trial_file))
    assert obj.animation_data.action == baked and baked.use_fake_user == fake
    assert getattr(obj.animation_data, "action_slot", None) == slot
    assert len(bpy.data.actions) == actions and obj.matrix_basis == where


def test_a_target_that_is_no_place_to_reach_says_why(scene):
    """The mannequin itself, an object not in the scene, and one at an infinite place all gave
    'the hand stops 35 mm short' (or baked, with clamping, toward 3.4e38 m); now each is named
    before anything is made."""
    from ergoreach.addon import api

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    away = bpy.data.objects.new("Away", None)  # in no scene
    far = add_target(scene, "Far", (0.3, -0.4, 1.0))
    far.location.x = float("inf")
    actions = len(bpy.data.actions)
    for target, words in [(obj.name, "is the mannequin itself"), ("Away", "is not in the scene"),
                          ("Far", "not a place to reach")]:  # fmt: skip
        with pytest.raises(api.ErgoReachError, match=words):
            api.bake(target=target, allow_clamp=True)
    assert len(bpy.data.actions) == actions and away.users_scene == ()
    # the mannequin as the character to retarget onto: it said it was 'not an armature'
    add_target(scene, "Near", (-0.25, -0.45, 1.0))
    api.bake(target="Near")
    with pytest.raises(api.ErgoReachError, match="is the mannequin whose motion is to be applied"):
        api.apply_to_character(obj.name)
