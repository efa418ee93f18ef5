"""Range of motion: every limit's anatomical direction by forward kinematics, the active-set
prediction, the grip point, and a seeded grid of workstation targets."""

import csv
import functools
import json
import math

import numpy as np
import pytest

from core import Linkage, forward_kinematics, predict, wrist_position
from core.cli import main
from core.criteria import ReachProblem
from core.errors import ErgoReachError, OutOfReachError
from core.fit import fit_weights
from core.kinematics import step_scalar, wrist_and_jacobian_scalar
from core.linkage import grip_linkage, grip_offset, hand_length
from core.paths import SEATED_POSTURE, minimum_jerk_path
from core.predict import REACH_TOLERANCE_M, geometry, inverse_squared, limited_step
from core.reach import posture_search, reach_target
from core.rom import (
    RangeOfMotion,
    default_rom,
    describe_limit_spans,
    limit_spans,
    load_rom,
    resolve_limits,
    rom_from_dict,
    save_rom,
)
from core.strategies import STRATEGY_PRESETS
from core.synthetic import synthetic_reach

L = Linkage.from_stature(1.75, "MALE")
ROM = default_rom()
SS, ACR, ELB, WR = 1, 2, 3, 4


def joints_at(index, value_rad, base=None):
    th = np.zeros(7) if base is None else np.array(base, dtype=float)
    th[index] = value_rad
    return forward_kinematics(L, th)


def test_the_defaults_in_degrees_and_model_signs():
    assert ROM.limits_deg == [[-80, 15], [-35, 35], [-45, 45], [-60, 180], [-180, 45],
                              [-90, 70], [0, 150]]  # fmt: skip
    assert all("AAOS" in s for s in ROM.sources)
    assert ROM.contains(np.zeros(7)) and ROM.contains(SEATED_POSTURE)
    assert ROM.with_backrest(None).limits_deg[0] == [-80, 25]
    assert ROM.with_backrest(5).limits_deg[0] == [-80, 5]


# One check per limit: pose only that angle at its limit from the zero posture (arm hanging)
# or, for the humeral rotation, from the elbow flexed 90 deg, and look where the joints go.
def _theta1_forward(j):
    assert j[SS, 1] > 0.35 * L.l1 and j[SS, 2] > 0  # suprasternale well in front of L5/S1


def _theta1_back(j):
    assert j[SS, 1] < -0.2 * L.l1  # suprasternale behind L5/S1: leaning back


def _theta2_left(j):
    assert j[SS, 0] < -0.5 * L.l1  # suprasternale to the subject's left (-X)


def _theta2_right(j):
    assert j[SS, 0] > 0.5 * L.l1


def _theta3_back(j):
    assert j[ACR, 1] < -0.1  # right acromion behind the torso axis


def _theta3_forward(j):
    assert j[ACR, 1] > 0.1  # right acromion in front: twisting to the left


def _theta4_back(j):
    assert j[ELB, 1] < j[ACR, 1] - 0.25  # elbow behind the shoulder: extension


def _theta4_up(j):
    assert j[ELB, 2] > j[ACR, 2] + 0.99 * L.l3  # elbow straight above: full flexion


def _theta5_up(j):
    assert j[ELB, 2] > j[ACR, 2] + 0.99 * L.l3  # full abduction ends overhead too


def _theta5_across(j):
    assert j[ELB, 0] < j[ACR, 0] - 0.2  # elbow towards the midline: adduction


def _theta6_external(j):
    assert j[WR, 0] > j[ELB, 0] + 0.9 * L.l4  # hand swings away from the body


def _theta6_internal(j):
    assert j[WR, 0] < j[ELB, 0] - 0.8 * L.l4  # hand swings towards the belly


def _theta7_straight(j):
    assert np.linalg.norm(j[WR] - j[ACR]) == pytest.approx(L.l3 + L.l4)


def _theta7_flexed(j):
    assert np.linalg.norm(j[WR] - j[ACR]) < 0.6 * L.l3 and j[WR, 1] > j[ELB, 1]


ELBOW_90 = np.radians([0, 0, 0, 0, 0, 0, 90])
LIMIT_CHECKS = [
    (0, 0, None, _theta1_forward), (0, 1, None, _theta1_back),
    (1, 0, None, _theta2_left), (1, 1, None, _theta2_right),
    (2, 0, None, _theta3_back), (2, 1, None, _theta3_forward),
    (3, 0, None, _theta4_back), (3, 1, None, _theta4_up),
    (4, 0, None, _theta5_up), (4, 1, None, _theta5_across),
    (5, 0, ELBOW_90, _theta6_external), (5, 1, ELBOW_90, _theta6_internal),
    (6, 0, None, _theta7_straight), (6, 1, None, _theta7_flexed),
]  # fmt: skip


@pytest.mark.parametrize("index, side, base, check", LIMIT_CHECKS,
                         ids=lambda v: v.__name__ if callable(v) else None)  # fmt: skip
def test_each_limit_points_the_way_its_name_says(index, side, base, check):
    value = (ROM.lower, ROM.upper)[side][index]
    check(joints_at(index, value, base))
    # and the name says so too
    assert ROM.names[index][side]


def test_limited_step_is_the_free_step_away_from_limits_and_stays_inside():
    q = inverse_squared(STRATEGY_PRESETS["AP"].weights)
    geom = geometry(L)
    th = list(SEATED_POSTURE)
    jr = wrist_and_jacobian_scalar(th, *geom)
    small = limited_step(jr, q, 0.001, 0.002, -0.001, 0.0, th, ROM.lower, ROM.upper)
    np.testing.assert_allclose(small, step_scalar(jr, q, 0.001, 0.002, -0.001, 0.0), atol=1e-15)
    rng = np.random.default_rng(3)
    lo, hi = np.array(ROM.lower), np.array(ROM.upper)
    for _ in range(300):
        th = list(lo + (hi - lo) * rng.random(7))
        jr = wrist_and_jacobian_scalar(th, *geom)
        d = rng.normal(0, 0.2, 3)
        step = limited_step(jr, q, *d, 1e-6, th, ROM.lower, ROM.upper)
        new = np.array(th) + step
        assert np.all(new >= lo - 1e-12) and np.all(new <= hi + 1e-12)


def test_limited_step_at_zero_damping_stays_small_and_moves_the_hand_the_right_way():
    # The paper's open loop has no damping; once angles are held the rest of the chain can be
    # close to singular. Seeded postures on and near the limits, hand steps up to 5 mm.
    geom = geometry(L)
    rng = np.random.default_rng(7)
    lo, hi = np.array(ROM.lower), np.array(ROM.upper)
    worst, wrong_way = 0.0, 0
    for _ in range(20000):
        th = lo + (hi - lo) * rng.random(7)
        pick = rng.random(7)
        th = np.where(pick < 0.25, lo, np.where(pick < 0.5, hi, th)).tolist()
        dr = rng.normal(size=3)
        dr *= rng.uniform(1e-4, 5e-3) / np.linalg.norm(dr)
        w = np.repeat(rng.uniform(1, 20, 4), [2, 1, 2, 2])
        q = tuple((1 / w**2 / np.max(1 / w**2)).tolist())
        jr = wrist_and_jacobian_scalar(th, *geom)
        step = np.array(limited_step(jr, q, *dr, 0.0, th, ROM.lower, ROM.upper))
        worst = max(worst, float(np.abs(step).max()))
        J = np.array(jr[3:]).reshape(7, 3).T
        wrong_way += float(np.dot(J @ step, dr)) < -1e-12  # the hand never moves against dr
    assert worst < 0.5, worst
    assert wrong_way == 0


def test_a_limit_holds_the_angle_and_the_others_take_over():
    # Lean back against the backrest: theta1 stops at 15 deg, the hand still gets there.
    start = np.radians([10, 0, 0, 15, -10, 0, 80])
    hand = wrist_position(L, start)
    path = minimum_jerk_path(hand, hand + [0, -0.15, 0.05], 1.0, 25)
    free = predict(L, start, path, [1, 4, 4, 4], closed_loop=True)
    assert np.degrees(free.theta[:, 0].max()) > 20  # without limits it leans through
    held = predict(L, start, path, [1, 4, 4, 4], closed_loop=True, limits=ROM)
    assert np.degrees(held.theta[:, 0].max()) == pytest.approx(15.0, abs=1e-9)
    assert held.final_error < 1e-4
    assert held.limit_state[-1, 0] == 1 and held.limit_state[0, 0] == 0
    lines = describe_limit_spans(held.limit_state, ROM, first_frame=101)
    assert any(line.startswith("θ1 at its limit (torso extension") for line in lines)
    # From frame 109 on it stays at the limit to the end while the arm takes over.
    assert lines == ["θ1 at its limit (torso extension (leaning back, capped by the backrest)) "
                     "in frames 109-126"]  # fmt: skip


def test_a_one_ulp_change_of_the_path_does_not_decide_which_limits_hold():
    """The capped re-solves after a hold often step an angle exactly back onto its limit: a
    path point's rounding (NumPy 2 rounds tau**3 one ulp otherwise at this frame) then decided
    whether the straight elbow was held, and with it the clamped reach's torso (at its 15 deg
    backrest limit with one rounding, flexed 69 deg forward with the other; 84 deg apart on
    NumPy 1.26 and 2.3 alike). An angle within LIMIT_SLACK_RAD of a limit is put onto it and
    not held: the path moved one ulp either way gives the same posture."""
    from core.predict import LIMIT_SLACK_RAD

    assert LIMIT_SLACK_RAD == 1e-12
    for sex, pct, grip, off, az, w in [("MALE", 95, "fingertips", -0.05, 90, "EQUAL"),
                                       ("MALE", 95, "wrist", -0.001, 90, "ML")]:  # fmt: skip
        chain = grip_linkage(Linkage.from_percentile(sex, pct), grip)
        d, a = chain.max_reach + off, math.radians(az)
        goal = np.array([d * math.sin(a), d * math.cos(a), 0.0])
        path = minimum_jerk_path(wrist_position(chain, np.array(SEATED_POSTURE)), goal, 1.0, 25.0)
        for direction in (math.inf, -math.inf):
            other = path.copy()
            other[19, 0] = np.nextafter(path[19, 0], direction)  # one ulp
            ends = [predict(chain, SEATED_POSTURE, p, STRATEGY_PRESETS[w].weights,
                            closed_loop=True, on_unreachable="clamp",
                            limits=default_rom()).theta[-1]
                    for p in (path, other)]  # fmt: skip
            assert np.abs(ends[0] - ends[1]).max() < 1e-9, (grip, np.degrees(ends))


def test_limit_spans_reads_runs():
    s = np.zeros((6, 7), np.int8)
    s[1:3, 1] = -1
    s[4, 1] = 1
    s[5, 6] = 1
    assert limit_spans(s) == [(1, -1, 1, 2), (1, 1, 4, 4), (6, 1, 5, 5)]


def test_open_loop_with_limits_stays_inside_and_matches_without_when_far_from_them():
    hand = wrist_position(L, SEATED_POSTURE)
    near = minimum_jerk_path(hand, hand + [0.02, 0.05, 0.03], 1.0, 25)
    a = predict(L, SEATED_POSTURE, near, STRATEGY_PRESETS["ML"].weights)
    b = predict(L, SEATED_POSTURE, near, STRATEGY_PRESETS["ML"].weights, limits=ROM)
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-14)
    far = minimum_jerk_path(hand, [-0.55, 0.4, 0.18], 1.2, 25)
    c = predict(L, SEATED_POSTURE, far, STRATEGY_PRESETS["AP"].weights, limits=ROM)
    assert np.all(ROM.contains(c.theta))
    assert not np.all(
        ROM.contains(predict(L, SEATED_POSTURE, far, STRATEGY_PRESETS["AP"].weights).theta)
    )


def test_start_outside_the_limits_is_refused_with_the_angle_named():
    start = np.radians([0, 50, 0, 15, -10, 0, 80])
    path = np.tile(wrist_position(L, start), (5, 1))
    with pytest.raises(ErgoReachError, match=r"θ2 = 50.0 deg is outside -35..35 deg"):
        predict(L, start, path, [1, 1, 1, 1], limits=ROM)


def test_a_target_beyond_the_limits_is_refused_or_clamped_with_the_distance():
    # Far to the left at head height: the straight chain reaches it, the range of motion does
    # not (the torso would have to bend and twist beyond 35 and 45 deg).
    target = np.array([-0.64, 0.63, 0.55])
    assert np.linalg.norm(target) < L.max_reach
    hand = wrist_position(L, SEATED_POSTURE)
    path = minimum_jerk_path(hand, target, 1.0, 25)
    with pytest.raises(OutOfReachError, match="within the range of motion the hand stops") as info:
        predict(L, SEATED_POSTURE, path, [1, 1, 1, 1], closed_loop=True, limits=ROM)
    assert info.value.shortfall_m > REACH_TOLERANCE_M
    clamped = predict(L, SEATED_POSTURE, path, [1, 1, 1, 1], closed_loop=True, limits=ROM,
                      on_unreachable="clamp")  # fmt: skip
    assert clamped.final_error == pytest.approx(info.value.shortfall_m)
    assert clamped.warnings and "mm short" in clamped.warnings[0]
    assert np.all(ROM.contains(clamped.theta))
    _, best = posture_search(L, target, ROM, starts=20)
    assert 0.03 < best <= clamped.final_error  # no posture within the limits gets there either


def test_grip_points_lengthen_the_forearm_by_the_hand():
    assert hand_length(L) == pytest.approx(0.108 * 1.75)
    assert grip_offset(L, "wrist") == 0.0
    assert grip_offset(L, "palm") == pytest.approx(0.3 * 0.108 * 1.75)
    assert grip_offset(L, "fingertips") == pytest.approx(0.108 * 1.75)
    with pytest.raises(ErgoReachError, match="wrist, palm, fingertips"):
        grip_offset(L, "thumb")
    target = np.array([0.3, 0.45, 0.25])
    r = reach_target(
        L, SEATED_POSTURE, target, STRATEGY_PRESETS["AP"].weights, grip="palm", limits=ROM
    )
    assert r.status == "reached" and r.missing_m == 0.0
    j = forward_kinematics(L, r.prediction.theta[-1])
    palm = j[WR] + grip_offset(L, "palm") * (j[WR] - j[ELB]) / L.l4
    assert np.linalg.norm(palm - target) < REACH_TOLERANCE_M
    assert np.linalg.norm(j[WR] - target) == pytest.approx(grip_offset(L, "palm"), abs=2e-3)
    np.testing.assert_allclose(wrist_position(grip_linkage(L, "palm"), r.prediction.theta[-1]),
                               palm, atol=1e-12)  # fmt: skip


def workstation_targets(n=420, seed=0):
    """Seeded targets over the issue's box (m from L5/S1), within the straight chain's reach."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-0.65, 0.05, -0.30]), np.array([0.75, 0.85, 0.95])
    out = []
    while len(out) < n:
        p = lo + (hi - lo) * rng.random(3)
        if np.linalg.norm(p) <= L.max_reach:
            out.append(p)
    return np.array(out)


GRID = workstation_targets()


@functools.cache
def reachable_within_limits(index: int) -> bool:
    """Whether any posture within the limits puts the wrist on grid target ``index`` (1 mm); the
    strategies refuse mostly the same targets, so each is searched once per session."""
    return posture_search(L, GRID[index], ROM, starts=12, rng=index)[1] <= REACH_TOLERANCE_M


@pytest.mark.parametrize("strategy", ["AP", "ML", "UD", "EQUAL"])
def test_workstation_grid_within_limits(strategy):
    w = STRATEGY_PRESETS[strategy].weights
    results = [reach_target(L, SEATED_POSTURE, p, w, duration=1.2, limits=ROM) for p in GRID]
    refused = []
    for i, r in enumerate(results):
        if r.prediction is not None:
            assert np.all(ROM.contains(r.prediction.theta))  # every frame, every angle
        if r.status == "reached":
            assert r.prediction.final_error <= REACH_TOLERANCE_M
        else:
            assert r.status == "unreachable" and r.missing_m > REACH_TOLERANCE_M
            refused.append(i)
    share = 1 - len(refused) / len(GRID)
    # Measured on this grid: 98.8% reached for every strategy (wrist as the grip point).
    assert share > 0.95, share
    local_misses = sum(reachable_within_limits(i) for i in refused)
    assert local_misses < 0.05 * len(GRID)


def test_fit_with_limits_is_an_option_and_off_by_default():
    hand = wrist_position(L, SEATED_POSTURE)
    path = minimum_jerk_path(hand, [-0.45, 0.45, 0.2], 1.0, 25)
    truth = synthetic_reach(L, path, [2, 1, 1.5, 1], start=SEATED_POSTURE)
    assert truth.limits is None
    limited = ReachProblem(L, truth.theta, truth.hand_path, limits=ROM)
    assert not np.all(ROM.contains(truth.theta))  # the unlimited truth bends too far
    loose = RangeOfMotion((-math.pi,) * 7, (math.pi,) * 7, ROM.names, ROM.sources)
    wide = ReachProblem(L, truth.theta, truth.hand_path, limits=loose)
    assert wide.criteria([2, 1, 1.5, 1])["C1"] < 1e-9  # no limit touched: the same criteria
    assert limited.criteria([2, 1, 1.5, 1])["C1"] > 0.1
    assert np.all(ROM.contains(limited.predict_open_loop([1, 1, 1, 1])))
    fit = fit_weights(limited, "C1", "4", "fast", rng=0)
    assert np.isfinite(fit.value) and fit.value <= limited.criteria([1, 1, 1, 1])["C1"]
    outside = truth.theta.copy()
    outside[0, 1] = math.radians(60)
    with pytest.raises(ErgoReachError, match="measured first posture is outside"):
        ReachProblem(L, outside, truth.hand_path, limits=ROM)


def test_a_target_behind_the_limits_hold_the_path_from_says_a_posture_reaches_it():
    """Behind and low on the left, the straight path from the seated posture is held at the
    limits 41 mm short, and the reach said so as if the range of motion kept the hand from the
    target: a posture within it reaches the target."""
    r = reach_target(L, SEATED_POSTURE, [-0.3, -0.2, 0.3], [3, 1, 1.5, 1], limits=ROM)
    assert r.status == "unreachable" and r.missing_m > 0.03
    hint = "; but a posture within the range of motion reaches it: "
    assert hint in r.message and "start from nearer that posture (θ1..θ7 " in r.message
    shown = r.message.split("reach --start=")[1].rstrip(")")
    posture = np.radians([float(v) for v in shown.split(",")])
    assert np.all(ROM.contains(posture))
    assert np.linalg.norm(wrist_position(L, posture) - [-0.3, -0.2, 0.3]) < 0.01  # rounded
    # the far-left target of the test above: no posture does, and nothing is added
    far = reach_target(L, SEATED_POSTURE, [-0.64, 0.63, 0.55], [1, 1, 1, 1], limits=ROM)
    assert far.status == "unreachable" and "a posture within" not in far.message
    # bad arguments are the package's errors, not numpy's or scipy's
    for call, words in (
        (lambda: reach_target(L, SEATED_POSTURE[:6], [0.3, 0.4, 0.2], [1, 1, 1, 1]), "7 finite"),
        (lambda: reach_target(L, SEATED_POSTURE, [0.3, 0.4], [1, 1, 1, 1]), "3 finite"),
        (lambda: posture_search(L, [math.nan, 0.4, 0.2], ROM), "3 finite"),
    ):
        with pytest.raises(ErgoReachError, match=words):
            call()


def test_a_limit_named_by_its_default_value_is_renamed_when_it_has_another():
    """An elbow limited at -5 deg was shown as "elbow straight (no hyperextension)", a trunk
    allowed 25 deg back as "capped by the backrest"; a mirrored table saved and loaded came
    back with the right arm's names."""
    data = ROM.as_dict()
    data["limits_deg"][0], data["limits_deg"][6] = [-80, 25], [-5, 150]
    table = rom_from_dict(data)
    assert table.names[0][1] == "torso extension (leaning back)"
    assert table.names[6][0] == "elbow extension"
    assert ROM.with_limits_deg(6, -5, 150).names[6][0] == "elbow extension"
    assert rom_from_dict(ROM.as_dict()).names == ROM.names  # the defaults keep theirs
    # a backrest of any recline caps the lean, also after another angle is set, and saved
    reclined = ROM.with_backrest(10)
    capped = "torso extension (leaning back, capped by the backrest)"
    assert reclined.with_limits_deg(3, -50, 170).names[0][1] == capped
    assert rom_from_dict(reclined.as_dict()).names[0][1] == capped
    left = ROM.mirrored()
    assert rom_from_dict(left.as_dict()).names == left.names != ROM.names


def test_rom_json_round_trip_and_errors(tmp_path):
    path = tmp_path / "rom.json"
    save_rom(path, ROM.with_limits_deg(2, -30, 30))
    data = json.loads(path.read_text())
    assert set(data) == {"limits_deg", "names", "sources"} and data["limits_deg"][2] == [-30, 30]
    back = load_rom(path)
    assert back.limits_deg == ROM.with_limits_deg(2, -30, 30).limits_deg
    assert resolve_limits("off") is None and resolve_limits("default") == ROM
    assert resolve_limits(str(path)).limits_deg[2] == [-30, 30]
    for bad, words in [({"limits_deg": [[0, 1]] * 6}, "7 pairs"),
                       ({"limits_deg": [[10, -10]] + [[-1, 1]] * 6}, "must be below"),
                       ({"limits_deg": [["a", 1]] * 7}, "numbers"),
                       ({"limits_deg": [[-400, 1]] + [[-1, 1]] * 6}, "-180..180"),
                       ([], "limits_deg")]:  # fmt: skip
        path.write_text(json.dumps(bad))
        with pytest.raises(ErgoReachError, match=words):
            load_rom(path)
    with pytest.raises(ErgoReachError, match="no such range-of-motion file"):
        load_rom(tmp_path / "nope.json")
    with pytest.raises(ErgoReachError, match="below"):
        RangeOfMotion((0.0,) * 7, (0.0,) * 7, ROM.names, ROM.sources)


def test_cli_rom_and_reach(tmp_path, capsys):
    out = tmp_path / "rom.json"
    assert main(["rom", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "torso flexion (leaning forward)" in text and "AAOS" in text
    assert json.loads(out.read_text())["limits_deg"][6] == [0, 150]
    targets = tmp_path / "targets.csv"
    targets.write_text("name,x,y,z\ndesk left,-0.55,0.40,0.18\nfar left,-0.64,0.63,0.55\n"
                       "button,0.35,0.45,0.25\n")  # fmt: skip
    summary = tmp_path / "s.json"
    argv = ["reach", "--targets", str(targets), "--out-dir", str(tmp_path / "r"), "--json",
            str(summary)]  # fmt: skip
    assert main(argv) == 2  # one unreachable target
    # standard JSON (strict parsers, JavaScript's and jq, refuse NaN): the unreachable target
    # followed no path, and its error_m is null
    data = json.loads(summary.read_text(), parse_constant=lambda c: pytest.fail(f"JSON has {c}"))
    assert {t["name"]: t["error_m"] for t in data["targets"]}["far left"] is None
    assert set(data["linkage"]) == {"l1", "l2", "l3", "l4", "alpha"}
    status = {t["name"]: t for t in data["targets"]}
    assert status["desk left"]["status"] == "reached" and status["button"]["status"] == "reached"
    assert status["far left"]["status"] == "unreachable" and status["far left"]["csv"] is None
    assert status["far left"]["missing_m"] > 0.001
    with open(status["button"]["csv"], newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == (["frame", "time"] + [f"theta{i}" for i in range(1, 8)]
                       + ["wrist_x", "wrist_y", "wrist_z"])  # fmt: skip
    assert len(rows) == 1 + 26 and float(rows[-1][1]) == pytest.approx(1.0)
    last = np.array([float(v) for v in rows[-1][2:]])
    assert np.linalg.norm(wrist_position(L, np.radians(last[:7])) - last[7:]) < 1e-5
    assert main(argv + ["--clamp"]) == 0
    assert json.loads(summary.read_text())["targets"][1]["status"] == "clamped"
    one = tmp_path / "one.csv"
    assert main(["reach", "--target=0.3,0.4,0.2", "--out", str(one), "--limits", "off",
                 "--preset", "UD", "--sex", "female", "--stature", "1.6", "--grip", "palm"]) == 0  # fmt: skip
    with one.open(newline="") as fh:
        rows = list(csv.reader(fh))
    female = Linkage.from_stature(1.6, "FEMALE")
    wrist = np.array([float(v) for v in rows[-1][-3:]])
    # the palm, not the wrist, is on the target: the wrist stops a palm offset short of it
    assert np.linalg.norm(wrist - [0.3, 0.4, 0.2]) == pytest.approx(grip_offset(female, "palm"),
                                                                    abs=1e-3)  # fmt: skip
    capsys.readouterr()
    assert main(["reach", "--target", "1,2", "--out", str(one)]) == 2
    assert "3 finite comma-separated numbers" in capsys.readouterr().err


def test_json_files_saved_with_a_byte_order_mark_are_read(tmp_path):
    """Windows editors and Excel save UTF-8 with a byte-order mark; json refused those files
    ("Unexpected UTF-8 BOM"): the range of motion and strategies here (the strategy models
    and bone maps are read the same way)."""
    from core.rom import default_rom, load_rom, save_rom
    from core.strategies import STRATEGY_PRESETS, load_strategies, save_strategies

    def with_bom(path):
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
        return path

    rom = default_rom()
    save_rom(tmp_path / "rom.json", rom)
    assert load_rom(with_bom(tmp_path / "rom.json")).lower == rom.lower
    presets = list(STRATEGY_PRESETS.values())
    save_strategies(tmp_path / "s.json", presets)
    assert load_strategies(with_bom(tmp_path / "s.json"))[0].name == presets[0].name
