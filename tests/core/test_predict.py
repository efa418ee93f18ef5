import math
import re

import numpy as np
import pytest

from core import (
    ErgoReachError,
    Linkage,
    OutOfReachError,
    ReachProblem,
    minimum_jerk_path,
    predict,
    protocol_paths,
    weighted_pseudoinverse_step,
    wrist_jacobian,
    wrist_position,
)
from core.paths import SEATED_POSTURE
from core.synthetic import posture_reaching, synthetic_reach

L = Linkage.from_stature(1.75, "MALE")
W4 = np.array([3.0, 1.0, 1.5, 1.0])
W7 = W4[[0, 0, 1, 2, 2, 3, 3]]


def reference_open_loop(linkage, theta0, path, w7):
    """eq. 10 written out with the numpy pseudoinverse."""
    th = [np.asarray(theta0, float)]
    for k in range(1, len(path)):
        J = wrist_jacobian(linkage, th[-1])
        th.append(th[-1] + weighted_pseudoinverse_step(J, w7, path[k] - path[k - 1]))
    return np.array(th)


@pytest.mark.parametrize("pp", protocol_paths(L), ids=lambda p: p.code)
def test_open_loop_is_the_papers_recursion(pp):
    th0 = posture_reaching(L, pp.path[0])
    pred = predict(L, th0, pp.path, W4)
    np.testing.assert_allclose(pred.theta, reference_open_loop(L, th0, pp.path, W7), atol=1e-10)
    assert not pred.closed_loop


@pytest.mark.parametrize("pp", protocol_paths(L, duration=1.0, rate=25.0), ids=lambda p: p.code)
def test_closed_loop_keeps_the_hand_on_the_path(pp):
    th0 = posture_reaching(L, pp.path[0])
    open_ = predict(L, th0, pp.path, W4)
    closed = predict(L, th0, pp.path, W4, closed_loop=True)
    assert closed.max_hand_error < 1e-3  # the bound: 1 mm
    assert closed.max_hand_error < 2e-5  # what it actually achieves with the default tolerance
    assert open_.max_hand_error > closed.max_hand_error


def test_path_is_followed_relative_to_the_start_hand():
    path = minimum_jerk_path([0.3, 0.2, 0.1], [0.3, 0.45, 0.2], 1.0, 25)
    pred = predict(L, SEATED_POSTURE, path, W4, closed_loop=True)
    hand0 = wrist_position(L, SEATED_POSTURE)
    np.testing.assert_allclose(pred.target, path - path[0] + hand0)
    np.testing.assert_allclose(pred.hand[-1], hand0 + path[-1] - path[0], atol=2e-5)


def test_out_of_reach_target_raises_with_the_distance_missing():
    hand0 = wrist_position(L, SEATED_POSTURE)
    far = hand0 + np.array([0.0, 1.5, 0.0])
    path = minimum_jerk_path(hand0, far, 1.0, 25)
    with pytest.raises(OutOfReachError) as info:
        predict(L, SEATED_POSTURE, path, W4, closed_loop=True)
    expected = np.linalg.norm(far) - L.max_reach
    assert info.value.shortfall_m == pytest.approx(expected)
    assert f"{expected * 1000:.0f} mm" in str(info.value)
    assert info.value.frame == len(path) - 1


def test_the_edge_of_the_reach_is_reached_and_a_hair_beyond_is_measured():
    """A target put on the boundary by a calculation (3e-10 m beyond it) was "out of reach by
    0 mm"; under a millimetre the message says how far, not 0."""
    hand0 = wrist_position(L, SEATED_POSTURE)
    unit = np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5])
    edge = minimum_jerk_path(hand0, unit * (L.max_reach + 3e-10), 1.0, 25)
    assert predict(L, SEATED_POSTURE, edge, W4, closed_loop=True).final_error < 1e-4
    beyond = minimum_jerk_path(hand0, unit * (L.max_reach + 3e-4), 1.0, 25)
    with pytest.raises(OutOfReachError, match=r"\d\.\d{6} m from L5/S1 but the linkage reaches at "
                       r"most \d\.\d{6} m: out of reach by 0\.3 mm \("):  # fmt: skip
        predict(L, SEATED_POSTURE, beyond, W4, closed_loop=True)


def test_path_points_are_numbered_from_1_in_messages():
    hand0 = wrist_position(L, SEATED_POSTURE)
    path = minimum_jerk_path(hand0, hand0 + [0.0, 0.2, 0.1], 1.0, 25)
    path[2] = np.nan
    with pytest.raises(ErgoReachError, match=r"hand path's point 3 of 26 is missing \(NaN\)"):
        predict(L, SEATED_POSTURE, path, W4)
    # a reach whose hand strays on its way (behind, low, to the left, within the limits)
    from core.reach import reach_target
    from core.rom import default_rom

    r = reach_target(L, SEATED_POSTURE, [-0.3, -0.5, 0.6], [10, 10, 45, 25, 25, 20, 20],
                     limits=default_rom())  # fmt: skip
    worst = int(np.argmax(r.prediction.hand_error))
    assert f"from its path (at its point {worst + 1} of 26) before it arrives" in r.message


def test_a_posture_move_takes_every_angle_along_one_profile_within_the_limits():
    from core.paths import minimum_jerk_profile
    from core.predict import posture_move
    from core.rom import default_rom

    rom = default_rom()
    end = np.radians([-20.0, 10.0, 20.0, 90.0, -30.0, 10.0, 40.0])
    move = posture_move(L, SEATED_POSTURE, end, 21, rom)
    np.testing.assert_allclose(move.theta[[0, -1]], [SEATED_POSTURE, end], atol=1e-15)
    s = minimum_jerk_profile(21)[:, None]
    np.testing.assert_allclose(move.theta, SEATED_POSTURE + s * (end - SEATED_POSTURE), atol=1e-15)
    np.testing.assert_allclose(move.hand, wrist_position(L, move.theta))
    assert move.max_hand_error == 0.0 and np.all(rom.contains(move.theta))
    assert move.limit_state is not None and not move.limit_state.any()
    # at a limit at the end: said there
    at = end.copy()
    at[6] = rom.upper[6]
    assert posture_move(L, SEATED_POSTURE, at, 5, rom).limit_state[-1, 6] == 1
    for args, words in (
        ((SEATED_POSTURE, end[:6], 5), "end posture must be 7 finite angles"),
        ((SEATED_POSTURE, end, 1), "at least 2 frames"),
        ((SEATED_POSTURE, np.radians([0, 0, 0, 0, 0, 0, -10.0]), 5),
         "the end posture is outside the range of motion (θ7 = -10.0 deg"),
    ):  # fmt: skip
        with pytest.raises(ErgoReachError, match=re.escape(words)):
            posture_move(L, *args, limits=rom)


def test_clamped_out_of_reach_stays_finite_and_reports():
    hand0 = wrist_position(L, SEATED_POSTURE)
    far = hand0 + np.array([0.0, 1.5, 0.0])
    path = minimum_jerk_path(hand0, far, 1.0, 25)
    pred = predict(L, SEATED_POSTURE, path, W4, closed_loop=True, on_unreachable="clamp")
    assert np.all(np.isfinite(pred.theta))
    assert pred.warnings and "out of reach" in pred.warnings[0]
    # which point of the path (counted from 1: "frame 24" was an index), and how short the
    # hand stops, measured (it said only "stops short", after a shortfall of the target's)
    far_point = int(np.argmax(np.linalg.norm(path - path[0] + hand0, axis=1))) + 1
    assert pred.warnings[0].startswith(f"the hand path's point {far_point} of {len(path)} is ")
    assert pred.warnings[0].endswith(
        f"; the hand stops {pred.hand_error[far_point - 1] * 1000:.0f} mm short there"
    )
    # a path that leaves the reach and comes back: the shortfall where it is farthest out
    out_and_back = np.vstack([path, path[::-1][1:]])
    back = predict(L, SEATED_POSTURE, out_and_back, W4, closed_loop=True, on_unreachable="clamp")
    assert back.warnings[0].startswith(f"the hand path's point {far_point} of {len(out_and_back)}")
    assert back.hand_error[far_point - 1] > 0.7 and back.hand_error[-1] < 0.01
    assert back.warnings[0].endswith(
        f"stops {back.hand_error[far_point - 1] * 1000:.0f} mm short there"
    )
    # the hand stops at most a few millimetres short of the linkage's full reach
    assert np.linalg.norm(pred.hand[-1]) > L.max_reach - 0.02
    assert pred.hand_error[-1] == pytest.approx(
        np.linalg.norm(far) - np.linalg.norm(pred.hand[-1]), abs=0.01
    )


def test_path_through_the_straight_arm_singularity_does_not_explode():
    straight = np.radians([0, 0, 0, 90, 0, 0, 0])  # arm straight forward
    hand0 = wrist_position(L, straight)
    path = minimum_jerk_path(hand0, hand0 + [0.0, 0.0, 0.05], 1.0, 25)  # upwards through it
    for closed in (False, True):
        pred = predict(L, straight, path, W4, closed_loop=closed)
        assert np.all(np.isfinite(pred.theta))
        assert np.abs(np.diff(pred.theta, axis=0)).max() < math.radians(20)


def test_bad_inputs_are_clear_errors():
    path = np.zeros((5, 3))
    with pytest.raises(ValueError, match="4 values"):
        predict(L, SEATED_POSTURE, path, [1, 2, 3])
    with pytest.raises(ValueError, match="positive"):
        predict(L, SEATED_POSTURE, path, [1, 0, 1, 1])
    with pytest.raises(ValueError, match="NaN"):
        predict(L, SEATED_POSTURE, np.full((5, 3), np.nan), W4)
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        predict(L, SEATED_POSTURE, np.zeros((5, 2)), W4)


def test_criteria_match_their_definitions():
    pp = protocol_paths(L)[5]
    prob = synthetic_reach(L, pp.path, W4, noise_deg=0.5, rng=7)
    w = np.array([1.0, 2.0, 1.0, 0.7])
    w7 = w[[0, 0, 1, 2, 2, 3, 3]]
    pred = reference_open_loop(L, prob.theta[0], prob.hand_path, w7)
    c1 = np.degrees(np.mean(np.abs(pred[1:] - prob.theta[1:])))
    c3 = np.degrees(np.mean(np.abs(pred[-1] - prob.theta[-1])))
    steps = np.array(
        [
            weighted_pseudoinverse_step(
                wrist_jacobian(L, prob.theta[t - 1]), w7, prob.hand_path[t] - prob.hand_path[t - 1]
            )
            for t in range(1, prob.frames)
        ]
    )
    c2 = np.degrees(np.mean(np.abs(steps - np.diff(prob.theta, axis=0))))
    got = prob.criteria(w)
    assert got["C1"] == pytest.approx(c1, rel=1e-10)
    assert got["C2"] == pytest.approx(c2, rel=1e-10)
    assert got["C3"] == pytest.approx(c3, rel=1e-10)
    for name in ("C1", "C2", "C3"):
        assert prob.criterion(name, w) == got[name]
    with pytest.raises(ValueError, match="C4"):
        prob.criterion("C4", w)


def test_synthetic_round_trip_recovers_with_true_weights_only():
    for pp in protocol_paths(L):
        prob = synthetic_reach(L, pp.path, W4)
        assert prob.criteria(W4)["C1"] < 1e-9
        assert prob.criteria(W7 * 3.1)["C1"] < 1e-9  # scale invariance
        for other in ([1, 1, 1, 1], [1, 3, 1.5, 1], [3, 1, 1.5, 4]):
            assert prob.criteria(other)["C1"] > 0.1, (pp.code, other)


def test_reach_problem_rejects_malformed_input():
    with pytest.raises(ValueError, match="at least 2"):
        ReachProblem(L, np.zeros((1, 7)), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="equal T"):
        ReachProblem(L, np.zeros((4, 7)), np.zeros((3, 3)))


def test_an_infinite_weight_holds_its_angle():
    # One representation of a held angle everywhere: inf (q = 0), as the paper's Wo says.
    path = minimum_jerk_path(wrist_position(L, SEATED_POSTURE), [0.3, 0.45, 0.25], 1.0, 25)
    w = [1, 1, math.inf, 1, 1, 1, 1]  # theta3 held
    pred = predict(L, SEATED_POSTURE, path, w, closed_loop=True)
    np.testing.assert_allclose(pred.theta[:, 2], SEATED_POSTURE[2], atol=0)
    assert pred.final_error < 1e-4
    with pytest.raises(Exception, match="not all of them"):
        predict(L, SEATED_POSTURE, path, [math.inf] * 4)


def test_fewer_than_three_free_angles_are_refused_before_any_step():
    """With one or two free angles ``J W^-1 J^T`` is singular in every posture: the steps were
    rounding noise (with only the forearm's roll free, a first step of -0.556 rad with NumPy
    1.24.3 where 1.26.4 gave -0.031 rad, on the same weights). Weights and scenarios that leave
    fewer than three free are refused, naming how many are held; three are allowed."""
    from core.fit import Scenario, fit_fast

    path = minimum_jerk_path(wrist_position(L, SEATED_POSTURE), [0.3, 0.45, 0.25], 1.0, 25)
    with pytest.raises(ErgoReachError, match=r"hold 5 of the 7 angles \(inf\).*at least 3"):
        predict(L, SEATED_POSTURE, path, [math.inf, math.inf, 1.0, math.inf])  # clavicle, arm
    with pytest.raises(ErgoReachError, match="hold 6 of the 7 angles"):
        predict(L, SEATED_POSTURE, path, [math.inf] * 6 + [1.0])
    three = [math.inf, math.inf, math.inf, 1.0, 1.0, 1.0, math.inf]  # shoulder and elbow only
    pred = predict(L, SEATED_POSTURE, path, three)
    assert np.all(np.isfinite(pred.theta))
    assert np.all(pred.theta[:, [0, 1, 2, 6]] == pred.theta[0, [0, 1, 2, 6]])
    with pytest.raises(ErgoReachError, match=r"hold 5 of the 7 angles \(-1\).*at least 3"):
        Scenario.parse("-1,-1,-1,0,1,-1,-1")
    problem = synthetic_reach(L, path, [1.0, 1.0, 1.0, 1.0], noise_deg=0.0, rng=0)
    assert math.isfinite(fit_fast(problem, scenario="-1,-1,-1,0,0,1,-1", starts=1).value)


def test_criterion_c2_is_eq_12_from_the_one_step_increments():
    from core import criterion_c2
    from core.predict import inverse_squared

    problem = synthetic_reach(L, protocol_paths(L)[0].path, W4, noise_deg=0.5, rng=3)
    q = inverse_squared(W4)
    steps = np.array(problem.one_step_increments(q))
    assert criterion_c2(steps, np.diff(problem.theta, axis=0)) == pytest.approx(
        problem.c2(q), rel=1e-12
    )
