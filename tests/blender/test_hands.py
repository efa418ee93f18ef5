"""Both hands, the resting arm and the gaze, on the real rig."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from test_workflow import add_target  # noqa: E402


def grip_world(obj, side, grip="palm"):
    """The evaluated grip point of hand ``side`` ('R' or 'L'), world space."""
    from ergoreach.addon import workflow
    from ergoreach.core.linkage import grip_offset

    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    pb = ev.pose.bones[f"hand.{side}"]
    wrist = np.array(ev.matrix_world @ pb.head)
    tip = np.array(ev.matrix_world @ pb.tail)
    off = grip_offset(workflow.mannequin_linkage(obj), grip)
    return wrist + off * (tip - wrist) / np.linalg.norm(tip - wrist)


def model_point(obj, world):
    from ergoreach.addon import convert

    return convert.world_to_model(obj, np.asarray(world, dtype=float))


@pytest.mark.parametrize(
    "goal",
    [(0.30, 0.45, 0.20), (0.55, 0.30, 0.05), (0.15, 0.60, 0.55), (-0.20, 0.50, 0.10)],
)
def test_a_left_hand_reach_is_the_right_hand_reach_mirrored(scene, goal):
    """The left hand to a target and the right hand to its mirror image land within the same
    bound (5 mm at the palm, the bound of the right-hand test), with the same angles."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.65, sex="FEMALE")
    obj = bpy.context.object
    obj.rotation_euler = (0.0, 0.0, 0.4)
    bpy.context.view_layer.update()  # the targets are placed through its new matrix
    right = add_target(scene, "Right", tuple(convert.model_to_world(obj, goal)))
    left_goal = convert.mirror_points(goal)
    left = add_target(scene, "Left", tuple(convert.model_to_world(obj, left_goal)))
    _, pred_l, described = workflow.bake_reach(
        bpy.context, source="TARGET", target="Left", hand="LEFT", frame_start=1
    )
    assert "left hand" in described
    end = 1 + len(pred_l.theta) - 1
    scene.frame_set(end)
    miss_l = np.linalg.norm(grip_world(obj, "L") - np.array(left.location))
    theta_l = convert.get_angles(obj, "LEFT")
    # the resting right hand has not moved to the target
    assert np.linalg.norm(grip_world(obj, "R") - np.array(right.location)) > 0.1
    _, pred_r, _ = workflow.bake_reach(
        bpy.context, source="TARGET", target="Right", hand="RIGHT", frame_start=1
    )
    scene.frame_set(end)
    miss_r = np.linalg.norm(grip_world(obj, "R") - np.array(right.location))
    assert miss_l < 0.005 and miss_r < 0.005, (miss_l, miss_r)
    np.testing.assert_allclose(pred_l.theta, pred_r.theta, atol=1e-6)  # float32 keys
    np.testing.assert_allclose(theta_l, convert.get_angles(obj, "RIGHT"), atol=1e-5)
    # the limits hold on the left arm as on the right
    rom = convert.mannequin_rom(obj, "LEFT")
    assert np.all(rom.contains(pred_l.theta, tol=1e-6))


def test_auto_picks_the_hand_on_the_targets_side(scene):
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "Far left", tuple(convert.model_to_world(obj, [-0.45, 0.40, 0.15])))
    add_target(scene, "Right", tuple(convert.model_to_world(obj, [0.35, 0.40, 0.15])))
    action, _, _ = workflow.bake_reach(bpy.context, target="Far left", hand="AUTO")
    assert action[convert.BAKE_KEY]["hand"] == "LEFT"
    action, _, _ = workflow.bake_reach(bpy.context, target="Right", hand="AUTO")
    assert action[convert.BAKE_KEY]["hand"] == "RIGHT"
    assert bpy.ops.ergoreach.bake_reach(target="Far left", hand="AUTO") == {"FINISHED"}
    with pytest.raises(Exception, match="hand 'BOTH'"):
        workflow.bake_reach(bpy.context, target="Right", hand="BOTH")


def test_a_left_hand_reach_is_assessed_and_reported_as_the_left_arm(scene):
    """The assessment reads the reaching arm: a left-hand reach and its mirror score the same."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "L", tuple(convert.model_to_world(obj, [-0.30, 0.55, 0.45])))
    add_target(scene, "R", tuple(convert.model_to_world(obj, [0.30, 0.55, 0.45])))
    a_l, _, _ = workflow.bake_reach(bpy.context, target="L", hand="LEFT")
    a_r, _, _ = workflow.bake_reach(bpy.context, target="R", hand="RIGHT")
    s_l, s_r = dict(a_l[workflow.ASSESSMENT_KEY]), dict(a_r[workflow.ASSESSMENT_KEY])
    assert s_l["rula_max"] == s_r["rula_max"] and s_l["worst_joint"] == s_r["worst_joint"]
    _, th_l = convert.action_angles(a_l)
    _, th_r = convert.action_angles(a_r)
    np.testing.assert_allclose(th_l, th_r, atol=1e-5)


def leg_line(obj, side):
    """The resting hand's track in the model frame (rig.rest_track: the rest point, above the
    knee, over the kneecap and down the shin), for arm ``side``."""
    from ergoreach.addon import convert, rig

    p = obj.ergoreach
    corners = rig.rest_track(workflow_linkage(obj), p.stature, p.seat_height)
    return [c if side == "R" else convert.mirror_points(c) for c in corners]


def workflow_linkage(obj):
    from ergoreach.addon import workflow

    return workflow.mannequin_linkage(obj)


def distance_to_polyline(p, corners):
    best = np.inf
    for a, b in zip(corners[:-1], corners[1:]):
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + t * (b - a)))))
    return best


def test_the_resting_hand_stays_on_the_thigh_while_the_torso_moves(scene):
    """A right-hand reach far to the left bends and turns the torso; the left fingertips stay
    on the left leg (within 2 cm of their track, rig.rest_track, sliding toward the knee as
    the torso leans forward; how far the hand's skin lies off the leg's is test_own_body's) and the left elbow stays out of the torso."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.8)
    obj = bpy.context.object
    add_target(scene, "Far", tuple(convert.model_to_world(obj, [-0.50, 0.45, 0.10])))
    _, pred, _ = workflow.bake_reach(bpy.context, target="Far", hand="RIGHT", duration=1.2)
    assert np.degrees(np.ptp(pred.theta[:, :2], axis=0)).max() > 15  # the torso really moves
    s = obj.ergoreach.stature
    line = leg_line(obj, "L")
    worst, slid = 0.0, 0.0
    for f in range(1, len(pred.theta) + 1):
        scene.frame_set(f)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        tip = model_point(obj, ev.matrix_world @ ev.pose.bones["hand.L"].tail)
        elbow = model_point(obj, ev.matrix_world @ ev.pose.bones["forearm.L"].head)
        worst = max(worst, distance_to_polyline(tip, line))
        slid = max(slid, float(tip[1] - line[0][1]))
        # the elbow beside the torso: farther from its axis (through L5/S1, along the posed
        # torso) than the torso's half depth
        th = pred.theta[f - 1]
        axis = np.array(
            [np.sin(th[1]), -np.sin(th[0]) * np.cos(th[1]), np.cos(th[0]) * np.cos(th[1])]
        )
        radial = elbow - np.dot(elbow, axis) * axis
        assert np.linalg.norm(radial) > 0.075 * s, (f, elbow)
    assert worst < 0.02, worst
    assert slid > 0.02  # it slid forward with the torso


def test_the_head_looks_at_the_target_and_can_be_switched_off(scene):
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    # on the desk ahead and to the left: within the neck's range (the eyes are not modelled)
    goal = add_target(scene, "Desk", tuple(convert.model_to_world(obj, [-0.20, 0.55, 0.25])))
    _, pred, _ = workflow.bake_reach(bpy.context, target="Desk", hand="AUTO", duration=1.0)
    scene.frame_set(len(pred.theta))
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    head = ev.pose.bones["head"]
    m = np.array(ev.matrix_world @ head.matrix)
    forward = m[:3, 2] / np.linalg.norm(m[:3, 2])
    eye = np.array(ev.matrix_world @ head.head) + 0.55 * (
        np.array(ev.matrix_world @ head.tail) - np.array(ev.matrix_world @ head.head)
    )
    to_goal = np.array(goal.location) - eye
    angle = math.degrees(math.acos(np.dot(forward, to_goal) / np.linalg.norm(to_goal)))
    assert angle < 2.0, angle  # the eyes lead; 1.1 deg seen
    # the neck turned left, the head looked down (a turn about the bone's +X, its left)
    neck, head_rot = obj.pose.bones["neck"].rotation_euler, obj.pose.bones["head"].rotation_euler
    assert neck[1] > math.radians(5) and head_rot[0] > math.radians(5)
    # off: the head keeps its pose
    obj.pose.bones["neck"].rotation_euler = (0.0, 0.0, 0.0)
    obj.pose.bones["head"].rotation_euler = (0.0, 0.0, 0.0)
    action, _, _ = workflow.bake_reach(bpy.context, target="Desk", gaze=False, frame_start=1)
    paths = {fc.data_path for fc in convert.read_fcurves(action)}
    assert 'pose.bones["neck"].rotation_euler' not in paths


def test_a_bake_appended_to_another_turns_the_head_from_where_it_was(scene):
    """Left, then right, baked into one action from the next frame: the arms went on from
    where they were, the head snapped 57 deg at the seam (its gaze started straight ahead)."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 24
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "Left", tuple(convert.model_to_world(obj, [-0.45, 0.45, 0.25])))
    add_target(scene, "Right", tuple(convert.model_to_world(obj, [0.35, 0.50, 0.25])))
    _, first, _ = workflow.bake_reach(bpy.context, target="Left", frame_start=1,
                                      check_scene=False)  # fmt: skip
    seam = len(first.theta)
    workflow.bake_reach(bpy.context, target="Right", frame_start=seam, replace=True,
                        check_scene=False)  # fmt: skip
    yaw = []
    for f in range(seam - 3, seam + 4):
        scene.frame_set(f)
        yaw.append(math.degrees(obj.pose.bones["neck"].rotation_euler[1]))
    assert yaw[0] > 20.0  # looking left at the first target
    assert np.abs(np.diff(yaw)).max() < 15.0, yaw  # 57 deg before


def test_the_gaze_stays_within_the_necks_range(scene):
    """A target behind the shoulder: the head turns to its 60 deg limit and no further."""
    from ergoreach.addon import convert, workflow
    from ergoreach.core.rest_arm import GAZE_YAW_DEG

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "Behind", tuple(convert.model_to_world(obj, [0.55, -0.05, 0.30])))
    action, pred, _ = workflow.bake_reach(bpy.context, target="Behind", allow_clamp=True)
    fc = {(c.data_path, c.array_index): c for c in convert.read_fcurves(action)}
    yaw = sum(
        np.array([k.co[1] for k in fc[(f'pose.bones["{b}"].rotation_euler', 1)].keyframe_points])
        for b in ("neck", "head")
    )
    assert math.degrees(yaw.min()) >= GAZE_YAW_DEG[0] - 1e-3
    assert math.degrees(yaw.min()) < -50  # it turned right, most of the way


def test_command_line_bakes_with_the_left_hand(scene, capsys):
    from ergoreach.addon import command

    bpy.ops.ergoreach.add_mannequin()
    rc = command.main(["bake", "--target", "0.35,-0.45,0.75", "--hand", "auto", "--no-gaze"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "left hand" in out
    # a value that starts with '-' needs no '=' (world -x is the subject's right here)
    assert command.main(["bake", "--target", "-0.35,-0.45,0.75", "--hand", "auto"]) == 0
    assert "left hand" not in capsys.readouterr().out


def write_left_arm_c3d(path):
    """The paper's synthetic reach done with the left arm: every marker reflected through the
    pelvis' sagittal plane (the pelvis turned in the lab), the arm's labels L_..., the two ASIS
    swapped."""
    from ergoreach.core import Linkage, protocol_paths
    from ergoreach.core.markers import BaseFrame
    from ergoreach.core.synthetic import landmarks_from_angles, synthetic_reach
    from ergoreach.core.writers import write_c3d

    L = Linkage.from_stature(1.75)
    reach = synthetic_reach(L, protocol_paths(L, 1.2, 25.0)[0].path, [3, 1, 1.5, 1])
    origin = np.array([0.2, -0.3, 0.55])
    c, s = math.cos(0.6), math.sin(0.6)  # the pelvis turned 0.6 rad in the lab
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([-1.0, -1.0, 1.0])
    marks = landmarks_from_angles(L, reach.theta, BaseFrame(origin, turn))
    mirror = {"R_ASIS": "L_ASIS", "L_ASIS": "R_ASIS", "R_ACROMION": "L_ACROMION",
              "R_ELBOW": "L_ELBOW", "R_WRIST": "L_WRIST"}  # fmt: skip
    normal = turn[0]  # the body's left-right axis in the lab (base = turn (lab - origin))
    out = {}
    for k, v in marks.items():
        w = v - 2.0 * ((v - origin) @ normal)[:, None] * normal
        out[mirror.get(k, k)] = w
    write_c3d(path, 25.0, out)
    return out


def test_a_left_arm_trial_moves_the_left_arm_on_its_markers(scene, tmp_path):
    """Imported with side left, the trial is fitted as the mirrored right-arm model (as before)
    but shown on the left arm, at the markers where they were measured."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    path = tmp_path / "left.c3d"
    marks = write_left_arm_c3d(path)
    item, _ = workflow.import_trial(bpy.context, str(path), side="left", markers="paper")
    obj = item.mannequin
    root = bpy.data.objects["left"]
    wrist = next(o for o in root.children if o.name.endswith("R_WRIST"))  # the model's name
    for k in (0, 15, 30):
        scene.frame_set(item.start_frame + k)
        dg = bpy.context.evaluated_depsgraph_get()
        hand = convert.evaluated_bone_head_world(obj, "hand.L", dg)
        marker = np.array(wrist.matrix_world.translation)
        assert np.linalg.norm(marker - marks["L_WRIST"][k]) < 1e-5  # shown where measured
        assert np.linalg.norm(hand - marker) < 0.005, k
    assert convert.action_hand(item.measured_action) == "LEFT"
    workflow.fit_trial(bpy.context, item.name)
    assert convert.action_hand(item.predicted_action) == "LEFT"
    # a bake following the trial with AUTO takes the trial's own (left) hand
    action, _, _ = workflow.bake_reach(bpy.context, obj.name, source="TRIAL", trial=item.name,
                                       hand="AUTO", grip="WRIST", frame_start=item.start_frame,
                                       weights="TRIAL")  # fmt: skip
    assert convert.action_hand(action) == "LEFT"


def test_one_action_with_both_hands_reads_each_reach_on_its_own_arm(scene):
    """Reaches of both hands appended into one action: each frame is read (and assessed) on the
    arm that reaches there, and the arm that stops reaching settles onto the thigh smoothly."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "R", tuple(convert.model_to_world(obj, [0.35, 0.45, 0.20])))
    add_target(scene, "L", tuple(convert.model_to_world(obj, [-0.35, 0.45, 0.20])))
    _, pr, _ = workflow.bake_reach(bpy.context, target="R", hand="RIGHT", frame_start=1)
    second = len(pr.theta) + 5
    action, pl, _ = workflow.bake_reach(bpy.context, target="L", hand="LEFT",
                                        frame_start=second, replace=True)  # fmt: skip
    frames, theta = convert.action_angles(action)
    np.testing.assert_allclose(theta[frames == 1][0], pr.theta[0], atol=1e-5)
    np.testing.assert_allclose(theta[frames == len(pr.theta)][0], pr.theta[-1], atol=1e-5)
    np.testing.assert_allclose(theta[frames == second + len(pl.theta) - 1][0], pl.theta[-1],
                               atol=1e-5)  # fmt: skip
    # the right arm comes down from its target to the thigh in SETTLE_S, without a jump
    right = []
    for f in range(second, second + len(pl.theta)):
        scene.frame_set(f)
        right.append(convert.get_angles(obj, "RIGHT"))
    right = np.array(right)
    np.testing.assert_allclose(right[0, 2:], pr.theta[-1, 2:], atol=1e-5)
    assert np.abs(np.diff(right[:, 3:], axis=0)).max() < math.radians(12)
    scene.frame_set(second + len(pl.theta) - 1)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    tip = model_point(obj, ev.matrix_world @ ev.pose.bones["hand.R"].tail)
    assert distance_to_polyline(tip, leg_line(obj, "R")) < 0.02


def test_a_mannequin_from_before_the_left_chain_keeps_its_left_arm(scene):
    """Rigs built before the mirrored left arm (rig version 0 in their files) cannot reach with
    the left hand: LEFT is refused with what to do, AUTO takes the right hand, and a bake
    leaves their left arm alone."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    assert obj.ergoreach.rig_version == convert.MIRRORED_LEFT_RIG
    obj.ergoreach.rig_version = 0  # as read from an older file
    add_target(scene, "L", tuple(convert.model_to_world(obj, [-0.35, 0.45, 0.20])))
    before = len(bpy.data.actions)
    with pytest.raises(Exception, match="add a new mannequin"):
        workflow.bake_reach(bpy.context, target="L", hand="LEFT")
    assert len(bpy.data.actions) == before
    action, _, _ = workflow.bake_reach(bpy.context, target="L", hand="AUTO")
    assert convert.action_hand(action) == "RIGHT"
    paths = {fc.data_path for fc in convert.read_fcurves(action)}
    assert not any("upper_arm.L" in p or "forearm.L" in p for p in paths)


def test_appending_to_an_action_without_the_hand_channel_keeps_its_frames_on_their_arm(scene):
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    add_target(scene, "R", tuple(convert.model_to_world(obj, [0.35, 0.45, 0.20])))
    add_target(scene, "L", tuple(convert.model_to_world(obj, [-0.35, 0.45, 0.20])))
    action, pr, _ = workflow.bake_reach(bpy.context, target="R", hand="RIGHT", frame_start=1)
    bag = convert._channel_fcurves(obj, action)  # as an action from an older version
    bag.remove(next(fc for fc in bag if convert.REACHING_HAND_KEY in fc.data_path))
    second = len(pr.theta) + 5
    workflow.bake_reach(bpy.context, target="L", hand="LEFT", frame_start=second, replace=True)
    frames, theta = convert.action_angles(action)
    np.testing.assert_allclose(theta[frames == len(pr.theta)][0], pr.theta[-1], atol=1e-5)


def test_the_sidebar_angle_fields_pose_either_arm(scene):
    """With Arm set to Left, the seven fields show and pose the left arm in the mirrored model's
    signs, and stop at its (mirrored) limits."""
    from ergoreach.addon import convert

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    p = obj.ergoreach
    right_before = convert.get_angles(obj, "RIGHT")[2:]
    p.pose_hand = "LEFT"
    p.theta4 = math.radians(70.0)  # left shoulder flexion: the left hand goes forward and up
    np.testing.assert_allclose(convert.get_angles(obj, "LEFT")[3], math.radians(70.0), atol=1e-6)
    np.testing.assert_allclose(convert.get_angles(obj, "RIGHT")[2:], right_before, atol=1e-6)
    assert p.theta4 == pytest.approx(math.radians(70.0), abs=1e-6)
    p.limit_lower[1] = math.radians(-10.0)  # the body bends left at most 10 deg
    p.theta2 = math.radians(30.0)  # in the left arm's model +θ2 bends the body left: stops
    assert p.theta2 == pytest.approx(math.radians(10.0), abs=1e-6)
    assert convert.get_angles(obj, "RIGHT")[1] == pytest.approx(math.radians(-10.0), abs=1e-6)
    p.theta2 = math.radians(-30.0)  # bending the body right 30 deg: within its 35
    assert convert.get_angles(obj, "RIGHT")[1] == pytest.approx(math.radians(30.0), abs=1e-6)


def test_a_bake_that_takes_the_arm_through_the_torso_says_so(scene):
    """A left-hand reach across the lap to the right hip takes the forearm into the torso (the
    model has no body): the bake's warnings name the arm and the scene frames, from the skin's
    check (its forearm) or, with the scene check off, from the model's test of the torso's
    core (the arm). A desk reach says nothing of the kind."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75)
    obj = bpy.context.object
    add_target(scene, "Lap", tuple(convert.model_to_world(obj, [0.35, 0.25, 0.0])))
    add_target(scene, "Desk", tuple(convert.model_to_world(obj, [0.30, 0.45, 0.20])))
    scene.frame_set(10)
    for check, who in ((True, "forearm"), (False, "arm")):
        scene.frame_set(10)
        _, pred, _ = workflow.bake_reach(bpy.context, target="Lap", hand="LEFT", duration=1.0,
                                         check_scene=check, replace=True, avoid_body=False)  # fmt: skip
        lines = [w for w in pred.warnings if "passes through the torso" in w]
        assert len(lines) == 1 and lines[0].startswith(
            f"the left {who} passes through the torso in frames"
        )
        first = int(lines[0].split("frames ")[1].split("-")[0].split(" ")[0].rstrip(","))
        assert 10 < first <= 10 + len(pred.theta) - 1  # scene frames, after the start
    scene.frame_set(10)
    _, pred, _ = workflow.bake_reach(
        bpy.context, target="Desk", hand="RIGHT", duration=1.0, replace=True
    )
    assert not [w for w in pred.warnings if "torso" in w]
    # the Design Check says it per body
    rows = workflow.design_check(bpy.context, "Lap", "M50", hand="LEFT", avoid_body=False)
    assert rows[0]["through_torso"].startswith("the left forearm passes through the torso")
    assert workflow.design_check(bpy.context, "Desk", "M50", hand="RIGHT")[0]["through_torso"] == ""
