import math

import numpy as np
import pytest

from core.kinematics import forward_kinematics
from core.linkage import Linkage, grip_linkage
from core.rest_arm import (
    GAZE_PITCH_DEG,
    GAZE_YAW_DEG,
    gaze_angles,
    looking_direction,
    resting_arm,
)
from core.rom import default_rom

L = Linkage.from_stature(1.75)
THIGH_POINT = np.array([0.095, -0.02 + 0.8 * 0.245, -0.07 + 0.054]) * 1.75


def torso_axes(t1, t2):
    s1, c1, s2, c2 = math.sin(t1), math.cos(t1), math.sin(t2), math.cos(t2)
    return np.array([[c2, 0, s2], [s1 * s2, c1, -s1 * c2], [-c1 * s2, s1, c1 * c2]])


def test_the_resting_fingertips_stay_on_their_point_within_the_limits():
    rng = np.random.default_rng(3)
    torso = np.radians(np.column_stack([rng.uniform(-45, 10, 200), rng.uniform(-25, 25, 200)]))
    rom = default_rom()
    theta = resting_arm(L, torso, THIGH_POINT, rom)
    np.testing.assert_array_equal(theta[:, :2], torso)
    assert np.all(theta[:, 2] == 0.0)  # the clavicle stays
    assert np.all(rom.contains(theta, tol=1e-9))
    tips = forward_kinematics(grip_linkage(L, "fingertips"), theta)[:, 4]
    miss = np.linalg.norm(tips - THIGH_POINT, axis=1)
    # the preference pulls a few millimetres off the point; it never lets go of it
    assert np.median(miss) < 0.006 and miss.max() < 0.02, (np.median(miss), miss.max())
    # upright, a natural rest: elbow bent 60-100 deg, upper arm near the side
    up = resting_arm(L, np.zeros((1, 2)), THIGH_POINT, rom)[0]
    assert 60 < math.degrees(up[6]) < 100 and -35 < math.degrees(up[3]) < 10
    # smooth in the torso: nearby torsos, nearby arms
    path = np.radians(np.column_stack([np.linspace(0, -40, 50), np.linspace(0, 20, 50)]))
    arm = resting_arm(L, path, THIGH_POINT, rom)
    assert np.abs(np.diff(arm[:, 3:], axis=0)).max() < math.radians(3)


def test_the_head_looks_where_it_can_and_stops_at_the_necks_limits():
    rng = np.random.default_rng(7)
    neck, eye = 0.09, 0.12
    for _ in range(100):
        t1, t2 = np.radians(rng.uniform(-40, 10)), np.radians(rng.uniform(-25, 25))
        posture = np.zeros((40, 7))
        posture[:, 0], posture[:, 1] = t1, t2
        target = rng.uniform([-0.8, -0.3, -0.4], [0.8, 0.9, 1.2])
        look = gaze_angles(L, posture, target, neck, eye, rate=25.0)
        assert np.all(np.degrees(look[:, 0]) >= GAZE_PITCH_DEG[0] - 1e-9)
        assert np.all(np.degrees(look[:, 0]) <= GAZE_PITCH_DEG[1] + 1e-9)
        assert np.all(np.degrees(np.abs(look[:, 1])) <= GAZE_YAW_DEG[1] + 1e-9)
        pitch, yaw = look[-1]
        inside = abs(pitch) < np.radians(44.0) and abs(yaw) < np.radians(59.0)
        if inside:  # settled after 1.6 s: the eye's line of sight passes through the target
            R = torso_axes(t1, t2)
            up = np.array([math.sin(pitch) * math.sin(yaw), -math.sin(pitch) * math.cos(yaw),
                           math.cos(pitch)])  # fmt: skip
            eye_at = (L.l1 + neck) * R[:, 2] + eye * (R @ up)
            want = (target - eye_at) / np.linalg.norm(target - eye_at)
            got = R @ looking_direction(look[-1:])[0]
            assert math.degrees(math.acos(min(1.0, float(got @ want)))) < 0.1


def test_the_gaze_checks_its_input_and_does_not_flip_behind():
    posture = np.zeros((30, 7))
    with pytest.raises(ValueError, match="rate"):
        gaze_angles(L, posture, [0, 1, 0], 0.09, 0.12, rate=0.0)
    with pytest.raises(ValueError, match="finite"):
        gaze_angles(L, posture, [0, np.nan, 0], 0.09, 0.12, rate=25.0)
    # a target passing behind the head from the left to the right: the yaw stays at one limit
    xs = np.linspace(-0.05, 0.05, 30)
    target = np.column_stack([xs, np.full(30, -0.6), np.full(30, 0.7)])
    yaw = np.degrees(gaze_angles(L, posture, target, 0.09, 0.12, rate=25.0)[:, 1])
    assert np.all(yaw >= -1e-6) or np.all(yaw <= 1e-6), yaw
    assert abs(yaw[-1]) == pytest.approx(60.0)


def test_the_gaze_is_damped_from_straight_ahead():
    """A critically damped follow: it starts straight ahead, never overshoots, and is within 5%
    of the direction after about 4.7 time constants."""
    posture = np.zeros((50, 7))
    look = gaze_angles(L, posture, [-0.3, 0.4, 0.0], 0.09, 0.0, rate=100.0, time_constant=0.1)
    yaw = look[:, 1]
    final = math.atan2(0.3, 0.4)
    assert abs(yaw[0]) < final * 0.1
    assert np.all(np.diff(yaw) >= -1e-12) and yaw.max() <= final + 1e-12
    assert abs(yaw[int(0.5 * 100) - 1] - final) < 0.05 * final
    with pytest.raises(ValueError):
        resting_arm(L, np.zeros((3, 3)), THIGH_POINT)


def test_the_gaze_follows_from_where_the_head_looked():
    """A bake from the end of another starts with the head where that one left it: the gaze
    started straight ahead, and the head snapped 57 deg in one frame at the seam."""
    posture = np.zeros((80, 7))
    start = [math.radians(-10.0), math.radians(50.0)]
    look = gaze_angles(L, posture, [0.3, 0.4, 0.0], 0.09, 0.0, rate=100.0, time_constant=0.1,
                       start=start)  # fmt: skip
    assert np.degrees(np.abs(look[0] - start)).max() < 1.0
    final = math.atan2(-0.3, 0.4)  # the new target on the right: yaw < 0
    assert abs(look[-1, 1] - final) < 0.05 * abs(final)
    assert np.degrees(np.abs(np.diff(look[:, 1]))).max() < 5.0  # 100 fps: no jump
    ahead = gaze_angles(L, posture, [0.3, 0.4, 0.0], 0.09, 0.0, rate=100.0, time_constant=0.1)
    np.testing.assert_allclose(
        ahead, gaze_angles(L, posture, [0.3, 0.4, 0.0], 0.09, 0.0, rate=100.0, time_constant=0.1,
                           start=[0.0, 0.0]), atol=1e-12)  # fmt: skip


def test_the_mirrored_range_of_motion():
    rom = default_rom().with_limits_deg(1, -20, 30).with_limits_deg(2, -45, 10)
    m = rom.mirrored()
    assert m.limits_deg[1] == pytest.approx([-30, 20])
    assert m.names[1] == (rom.names[1][1], rom.names[1][0])
    # a twist to the left limited to 10 deg stays 10 deg for the left arm, where it is θ3 < 0
    assert rom.names[2][1].endswith("(torso twist left)")
    assert m.limits_deg[2] == pytest.approx([-10, 45])
    assert m.names[2] == ("left shoulder back (torso twist left)",
                          "left shoulder forward (torso twist right)")  # fmt: skip
    back = m.mirrored()
    assert back.lower == pytest.approx(rom.lower) and back.names == rom.names
    assert m.limits_deg[3:] == rom.limits_deg[3:]


def test_the_resting_point_slides_along_the_leg_as_the_torso_leans_forward():
    from core.rest_arm import SLIDE_SHARE, resting_points

    knee = np.array([0.166, 0.39, -0.03])
    ankle = np.array([0.166, 0.45, -0.40])
    lean = np.radians(np.column_stack([np.linspace(0.0, -80.0, 9), np.zeros(9)]))
    pts = resting_points(L, lean, THIGH_POINT, knee, ankle)
    np.testing.assert_allclose(pts[0], THIGH_POINT, atol=1e-12)  # upright: on the point
    posture = np.zeros((9, 7))
    posture[:, :2] = lean
    ahead = forward_kinematics(L, posture)[:, 2, 1] - forward_kinematics(L, np.zeros(7))[2, 1]
    # the path length travelled is the share of the shoulder's forward travel (until the ankle)
    travelled = np.minimum(np.linalg.norm(pts - THIGH_POINT, axis=1), SLIDE_SHARE * ahead)
    on_thigh = np.linalg.norm(knee - THIGH_POINT)
    length = np.where(
        SLIDE_SHARE * ahead <= on_thigh,
        np.linalg.norm(pts - THIGH_POINT, axis=1),
        on_thigh + np.linalg.norm(pts - knee, axis=1),
    )
    np.testing.assert_allclose(length, SLIDE_SHARE * ahead, atol=1e-9)
    assert np.all(np.diff(pts[:, 1]) >= -1e-12) and travelled[-1] > 0
    # leaning back does not move it
    back = resting_points(L, np.radians([[10.0, 0.0]]), THIGH_POINT, knee, ankle)
    np.testing.assert_allclose(back[0], THIGH_POINT, atol=1e-12)


def test_the_resting_point_follows_a_track_of_several_corners_and_stops_at_its_end():
    """Over the knee the track turns twice (up over the kneecap, then down the shin): the
    point's path length along the corners is the share of the shoulder's forward travel, and
    it stops at the last corner."""
    from core.rest_arm import SLIDE_SHARE, resting_points

    corners = np.array(
        [THIGH_POINT, [0.166, 0.39, -0.03], [0.166, 0.41, 0.0], [0.166, 0.42, -0.06]]
    )
    lean = np.radians(np.column_stack([np.linspace(0.0, -90.0, 13), np.zeros(13)]))
    pts = resting_points(L, lean, *corners)
    posture = np.zeros((13, 7))
    posture[:, :2] = lean
    ahead = forward_kinematics(L, posture)[:, 2, 1] - forward_kinematics(L, np.zeros(7))[2, 1]
    spans = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    ends = np.concatenate([[0.0], np.cumsum(spans)])
    for p, want in zip(pts, np.minimum(SLIDE_SHARE * ahead, ends[-1])):
        k = min(int(np.searchsorted(ends, want, side="right")) - 1, len(spans) - 1)
        on = corners[k] + (want - ends[k]) / spans[k] * (corners[k + 1] - corners[k])
        np.testing.assert_allclose(p, on, atol=1e-9)
    assert SLIDE_SHARE * ahead[-1] > ends[-1]  # the last lean goes past the track's end
    np.testing.assert_allclose(pts[-1], corners[-1], atol=1e-9)
    assert np.any((SLIDE_SHARE * ahead > ends[1]) & (SLIDE_SHARE * ahead < ends[2]))  # on the knee
