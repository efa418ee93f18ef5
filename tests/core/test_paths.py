import numpy as np
import pytest

from core import (
    PROTOCOL_TRIALS,
    ErgoReachError,
    Linkage,
    minimum_jerk_path,
    protocol_paths,
    protocol_points,
    resample_path,
)
from core.kinematics import forward_kinematics
from core.paths import minimum_jerk_profile, resample_by_arclength

L = Linkage.from_stature(1.75, "FEMALE")


def test_minimum_jerk_shape_and_end_conditions():
    a, b = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.1, 0.5])
    p = minimum_jerk_path(a, b, duration=1.0, rate=100.0)
    assert p.shape == (101, 3)
    np.testing.assert_allclose(p[0], a)
    np.testing.assert_allclose(p[-1], b)
    s = minimum_jerk_profile(1001)
    v = np.gradient(s, 1e-3)
    assert abs(v[0]) < 1e-5 and abs(v[-1]) < 1e-5  # starts and ends at rest
    assert np.argmax(v) == 500 and v.max() == pytest.approx(1.875, rel=1e-5)  # bell, peak 15/8
    np.testing.assert_allclose(s + s[::-1], 1.0, atol=1e-12)  # symmetric
    # straight line
    d = (p - a) / np.linalg.norm(b - a)
    np.testing.assert_allclose(np.cross(d, (b - a) / np.linalg.norm(b - a)), 0.0, atol=1e-12)


def test_a_bowed_minimum_jerk_path_goes_around_its_middle_with_the_same_timing():
    """``bow`` bends the path into a quadratic Bezier curve whose middle lies ``bow`` off the
    chord's; it still starts and ends at the points, and its distance travelled follows the
    minimum-jerk profile (so the hand's speed is the straight path's, scaled by the length);
    no bow (or a zero one) is the straight path."""
    a, b = np.array([0.17, 0.31, -0.03]), np.array([-0.45, 0.30, 0.35])
    bow = np.array([0.0, 0.18, 0.09])
    p = minimum_jerk_path(a, b, 1.0, 1000.0, bow=bow)
    np.testing.assert_allclose(p[0], a, atol=1e-15)
    np.testing.assert_allclose(p[-1], b, atol=1e-15)
    middle = (a + b) / 2 + bow  # the curve's middle (its parameter 0.5)
    assert np.min(np.linalg.norm(p - middle, axis=1)) < 2e-3
    travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    s = minimum_jerk_profile(1001)
    np.testing.assert_allclose(travelled / travelled[-1], s, atol=2e-4)
    assert travelled[-1] > np.linalg.norm(b - a) + 0.05  # longer than the chord
    np.testing.assert_array_equal(minimum_jerk_path(a, b, 1.0, 100.0, bow=np.zeros(3)),
                                  minimum_jerk_path(a, b, 1.0, 100.0))  # fmt: skip


def test_minimum_jerk_rejects_bad_timing():
    with pytest.raises(ErgoReachError, match="duration"):
        minimum_jerk_path([0, 0, 0], [1, 0, 0], 0.0, 25)
    with pytest.raises(ErgoReachError, match="rate"):
        minimum_jerk_path([0, 0, 0], [1, 0, 0], 1.0, -25)


def test_resample_reproduces_a_smooth_path():
    t = np.arange(0, 2.0 + 1e-9, 0.01)  # 100 Hz
    path = np.stack([np.sin(t), np.cos(2 * t), t**2], axis=1)
    nt, np_ = resample_path(t, path, 25.0)
    assert len(nt) == 51 and nt[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(
        np_, np.stack([np.sin(nt), np.cos(2 * nt), nt**2], axis=1), atol=1e-6
    )
    up_t, up = resample_path(nt, np_, 200.0)
    np.testing.assert_allclose(
        up, np.stack([np.sin(up_t), np.cos(2 * up_t), up_t**2], axis=1), atol=2e-5
    )
    with pytest.raises(ErgoReachError, match="increase"):
        resample_path(t[::-1], path, 25.0)


def test_arclength_resampling_follows_a_polyline():
    poly = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.0]])
    pts = resample_by_arclength(poly, 21)
    np.testing.assert_allclose(pts[0], poly[0])
    np.testing.assert_allclose(pts[-1], poly[-1])
    np.testing.assert_allclose(pts[10], [1, 0, 0], atol=1e-12)  # halfway in arc length


def test_protocol_geometry():
    pts = protocol_points(L)
    shoulder = forward_kinematics(L, np.zeros(7))[2]
    arm = L.l3 + L.l4
    for code in (1, 2, 3, 4):
        assert pts[code][2] == pytest.approx(shoulder[2])
        horizontal = np.linalg.norm(pts[code][:2] - shoulder[:2])
        assert horizontal == pytest.approx((0.6 if code in (1, 2) else 1.2) * arm)
    for code in (5, 6, 7, 8):
        assert pts[code][2] == pytest.approx(0.0)
    # 45 deg points lie towards the subject's right (+X0)
    assert pts[2][0] > pts[1][0] and pts[2][0] - shoulder[0] == pytest.approx(
        pts[2][1] - shoulder[1]
    )
    paths = {p.code: p for p in protocol_paths(L)}
    assert tuple(paths) == PROTOCOL_TRIALS
    assert all(p.path.shape == (25, 3) for p in paths.values())
    ap = paths["AP13"].path
    np.testing.assert_allclose(ap[:, [0, 2]] - ap[0, [0, 2]], 0.0, atol=1e-15)  # AP: only y moves
    ud = paths["UD15"].path
    np.testing.assert_allclose(ud[:, :2] - ud[0, :2], 0.0, atol=1e-15)  # up-down: only z moves
    assert all(np.linalg.norm(p.path, axis=1).max() < L.max_reach for p in paths.values())
