"""Re-solving a reach on another body: link frames, bone rotations, start blending, bone maps."""

import math

import numpy as np
import pytest

from core import retarget as rt
from core.errors import ErgoReachError
from core.kinematics import forward_kinematics, wrist_position
from core.linkage import Linkage, grip_linkage
from core.paths import SEATED_POSTURE, minimum_jerk_path
from core.predict import predict
from core.rom import default_rom

RNG = np.random.default_rng(7)


def postures(n):
    return RNG.uniform(-1.2, 1.2, (n, 7))


def test_link_frames_run_along_the_links_of_forward_kinematics():
    L = Linkage.from_stature(1.75)
    th = postures(50)
    R = rt.link_frames(th)
    p = forward_kinematics(L, th)
    assert np.allclose(R[:, 0, :, 2] * L.l1, p[:, 1] - p[:, 0], atol=1e-12)
    clav = np.array([math.sin(L.alpha), 0.0, math.cos(L.alpha)]) * L.l2
    assert np.allclose(R[:, 1] @ clav, p[:, 2] - p[:, 1], atol=1e-12)
    assert np.allclose(R[:, 2, :, 0] * L.l3, p[:, 3] - p[:, 2], atol=1e-12)
    assert np.allclose(R[:, 3, :, 0] * L.l4, p[:, 4] - p[:, 3], atol=1e-12)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)


def test_link_rotations_carry_the_reference_links_to_the_posture():
    L = Linkage.from_stature(1.6, "FEMALE")
    ref, th = postures(1)[0], postures(20)
    D = rt.link_rotations(th, ref)
    p0, p = forward_kinematics(L, ref), forward_kinematics(L, th)
    for k in range(4):
        assert np.allclose(D[:, k] @ (p0[k + 1] - p0[k]), p[:, k + 1] - p[:, k], atol=1e-12)
    assert np.allclose(rt.link_rotations(ref[None], ref), np.eye(3), atol=1e-12)


def test_bone_rotations_compose_to_the_link_rotations_down_the_chain():
    """A chain of five bones (rest orientations arbitrary, parents in CHAIN order) posed with
    the local rotations turns each bone by its link's rotation in armature space."""
    D = rt.link_rotations(postures(6), postures(1)[0])
    M = rt.MIRROR @ np.linalg.qr(RNG.normal(size=(3, 3)))[0]  # any orthonormal map, even improper
    rest = [np.linalg.qr(RNG.normal(size=(3, 3)))[0] for _ in range(5)]
    rest = [r * np.sign(np.linalg.det(r)) for r in rest]
    ref_local = [np.linalg.qr(RNG.normal(size=(3, 3)))[0] for _ in range(5)]
    ref_local = [r * np.sign(np.linalg.det(r)) for r in ref_local]

    def pose(local):
        out, parent = [], np.eye(3)
        for b in range(5):
            parent = parent @ rest[b] @ local[b]
            out.append(parent)
            parent = parent @ rest[b].T
        return out

    ref_pose = pose(ref_local)
    E = np.array([ref_pose[b] @ ref_local[b].T for b in range(5)])
    local = rt.bone_basis_rotations(D, M, E)
    for t in range(len(D)):
        posed = pose([local[t, b] @ ref_local[b] for b in range(5)])
        for b, (_, k, _) in enumerate(rt.CHAIN):
            Dk = M @ D[t, k] @ M.T
            assert np.allclose(posed[b], Dk @ ref_pose[b], atol=1e-10)


def test_blend_start_keeps_timing_and_ends_on_the_path():
    path = minimum_jerk_path([0.2, 0.3, 0.3], [0.3, 0.6, 0.4], 1.0, 25)
    hand0 = np.array([0.25, 0.1, 0.05])
    b = rt.blend_start(path, hand0)
    assert b.shape == path.shape
    assert np.allclose(b[0], hand0) and np.allclose(b[-1], path[-1], atol=1e-15)
    # the offset fades smoothly: no step larger than the path's own plus the blend's
    assert np.max(np.linalg.norm(np.diff(b, axis=0), axis=1)) < 0.06
    with pytest.raises(ErgoReachError, match="shape"):
        rt.blend_start(np.zeros((3, 2)), hand0)


def character_joints(L, theta):
    return forward_kinematics(L, theta)


def test_retarget_reaches_the_mannequins_target_on_another_body():
    man = Linkage.from_stature(1.75)
    char = Linkage.from_stature(1.55, "FEMALE")
    theta0 = np.array(SEATED_POSTURE)
    path = minimum_jerk_path(wrist_position(grip_linkage(man, "palm"), theta0),
                             [0.25, 0.4, 0.3], 1.0, 25)  # fmt: skip
    ref = np.radians([-5.0, 2.0, 3.0, 10.0, -30.0, 5.0, 20.0])
    res = rt.retarget_reach(character_joints(char, ref), theta0, path, np.ones(7),
                            grip="palm", limits=default_rom())  # fmt: skip
    assert res.linkage.l3 == pytest.approx(char.l3) and res.linkage.alpha == pytest.approx(
        char.alpha
    )
    assert np.allclose(res.theta_ref, ref, atol=1e-9)
    assert res.grip_offset == pytest.approx(0.3 * 0.108 / 0.146 * char.l4)
    assert len(res.prediction.theta) == len(path)
    assert res.final_error < 1e-3
    hand = wrist_position(res.grip_linkage, res.prediction.theta[-1])
    assert np.linalg.norm(hand - path[-1]) < 1e-3
    # the start is the character's own hand at the mannequin's start angles
    assert np.allclose(res.path[0], wrist_position(res.grip_linkage, theta0))
    assert np.allclose(res.rotations[0], rt.link_rotations(theta0[None], ref)[0])


def test_retarget_says_how_far_short_a_small_body_stops():
    char = Linkage.from_stature(1.2, "FEMALE")
    theta0 = np.array(SEATED_POSTURE)
    goal = np.array([0.2, 0.9, 0.3])
    path = minimum_jerk_path(wrist_position(char, theta0), goal, 1.0, 25)
    res = rt.retarget_reach(character_joints(char, np.zeros(7)), theta0, path, np.ones(7),
                            grip="wrist")  # fmt: skip
    short = np.linalg.norm(goal) - char.max_reach
    assert short > 0.1 and res.final_error >= short - 1e-6
    assert any("out of reach" in w for w in res.warnings)


def test_a_body_like_the_model_re_solves_to_the_models_own_prediction():
    """The character's joints of the model's own linkage: the retargeted reach is the closed-loop
    prediction itself. (The left hand is the same solve in the mirrored frame; the Blender test
    bakes a real left-hand reach.)"""
    L = Linkage.from_stature(1.75)
    theta0 = np.array(SEATED_POSTURE)
    right = forward_kinematics(L, theta0)
    path = minimum_jerk_path(right[4], [0.3, 0.4, 0.3], 1.0, 25)
    a = rt.retarget_reach(right, theta0, path, np.ones(7), grip="wrist")
    direct = predict(L, theta0, path, np.ones(7), closed_loop=True)
    assert np.allclose(a.prediction.theta, direct.theta, atol=1e-12)


def test_model_frame_from_the_shoulders():
    o, C = rt.model_frame([0, 0, 1], [-0.2, 0.0, 1.5], [0.2, 0.005, 1.6])
    # a character facing -Y (Blender's convention): its right is -X
    assert np.allclose(C[:, 0], [-1, 0, 0], atol=0.02) and np.allclose(C[:, 2], [0, 0, 1])
    assert np.allclose(C[:, 1], np.cross(C[:, 2], C[:, 0])) and np.isclose(np.linalg.det(C), 1)
    with pytest.raises(ErgoReachError, match="left-right"):
        rt.model_frame([0, 0, 0], [0, 0, 1.5], [0, 0, 1.6])


def test_character_hand_length_from_fingers_or_proportion():
    assert rt.character_hand_length([0, 0, 0], [[0, 0.1, 0], [0, 0.19, 0.01]], 0.25)[0] == \
        pytest.approx(math.hypot(0.19, 0.01))  # fmt: skip
    length, where = rt.character_hand_length([0, 0, 0], np.zeros((0, 3)), 0.25)
    assert length == pytest.approx(0.108 / 0.146 * 0.25) and "Drillis" in where


def test_bone_maps_resolve_validate_and_round_trip(tmp_path):
    names = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:RightShoulder", "mixamorig:RightArm",
             "mixamorig:RightHand", "mixamorig:LeftArm"]  # fmt: skip
    with pytest.raises(ErgoReachError) as err:
        rt.resolve_bones(rt.PRESETS["MIXAMO"], "RIGHT", names)
    msg = str(err.value)
    assert "RightForeArm" in msg and "MIXAMO" in msg and "RightArm" not in msg.split("MIXAMO")[0]
    chain = rt.resolve_bones(rt.PRESETS["MIXAMO"], "RIGHT", names + ["mixamorig:RightForeArm"])
    assert (
        chain["upper_arm"] == "mixamorig:RightArm"
        and chain["other_upper_arm"] == "mixamorig:LeftArm"
    )
    left = rt.resolve_bones(rt.PRESETS["RIGIFY_METARIG"], "LEFT",
                            ["spine", "shoulder.L", "upper_arm.L", "forearm.L", "hand.L", "upper_arm.R"])  # fmt: skip
    assert left["hand"] == "hand.L" and left["other_upper_arm"] == "upper_arm.R"
    with pytest.raises(ErgoReachError, match="unknown role"):
        rt.BoneMap("x", {"elbow.R": "a"})
    with pytest.raises(ErgoReachError, match="need a bone name"):
        rt.BoneMap("x", {"hand.R": ""})
    mine = rt.BoneMap.from_dict(
        {"name": "Mine", "bones": {"spine": "s", "hand.R": "h"},
         "switches": [{"bone": "arm", "property": "IK_FK", "value": 1, "side": "R"}]}
    )  # fmt: skip
    path = tmp_path / "bone_maps.json"
    rt.save_bone_maps(path, [mine, rt.PRESETS["RIGIFY"]])
    back = rt.load_bone_maps(path)
    assert back[0] == mine and back[1] == rt.PRESETS["RIGIFY"]
    path.write_text("{}")
    with pytest.raises(ErgoReachError, match="not an ErgoReach bone maps file"):
        rt.load_bone_maps(path)
    with pytest.raises(ErgoReachError, match="switch needs"):
        rt.BoneMap.from_dict({"name": "y", "bones": {}, "switches": [{"bone": "a"}]})
