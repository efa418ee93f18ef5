import numpy as np
import pytest

from core import MarkerError
from core.cleaning import fill_gaps, find_gaps, lowpass, resample
from core.paths import minimum_jerk_path
from core.segments import find_reaches, hand_speed

RATE = 100.0


def smooth(n=200):
    t = np.arange(n) / RATE
    return np.stack([np.sin(2 * t), np.cos(3 * t), 0.5 * t], axis=1)


def test_short_gaps_are_filled_by_interpolation_and_reported():
    x = smooth()
    holes = x.copy()
    holes[50:58] = np.nan  # 8 frames
    holes[120:130, 1] = np.nan  # 10 frames, one coordinate
    out, gaps, keep = fill_gaps({"R_WRIST": holes}, RATE, max_gap=10)
    assert [(g.start, g.length, g.filled) for g in gaps] == [(50, 8, True), (120, 10, True)]
    assert keep == slice(0, 200)
    np.testing.assert_allclose(out["R_WRIST"], x, atol=1e-4)  # 0.1 mm over a 0.1 s gap


def test_long_gap_is_an_error_naming_the_landmark_or_is_cut():
    x = smooth()
    holes = x.copy()
    holes[60:75] = np.nan  # 15 frames
    with pytest.raises(
        MarkerError,
        match=r"R_ELBOW is missing for 15 frames \(0.15 s\) inside the trial, from frame 61",
    ):
        fill_gaps({"R_WRIST": x, "R_ELBOW": holes}, RATE, max_gap=10)
    out, gaps, keep = fill_gaps({"R_WRIST": x, "R_ELBOW": holes}, RATE, max_gap=10, cut=True)
    assert keep == slice(75, 200) and len(out["R_WRIST"]) == 125
    out, gaps, keep = fill_gaps({"R_ELBOW": holes}, RATE, max_gap=15)
    assert gaps[0].filled and np.all(np.isfinite(out["R_ELBOW"]))


def test_gaps_at_the_ends_cannot_be_filled():
    x = smooth()
    x[:3] = np.nan
    assert find_gaps(x) == [(0, 3)]
    with pytest.raises(MarkerError, match="at the start"):
        fill_gaps({"R_WRIST": x}, RATE)
    out, _, keep = fill_gaps({"R_WRIST": x}, RATE, cut=True)
    assert keep == slice(3, 200)


def test_butterworth_is_zero_lag_and_minus_3_db_at_the_cutoff():
    n = 2000
    t = np.arange(n) / RATE
    for f, expected in ((1.0, 1.0), (6.0, 2**-0.5), (20.0, 0.0)):
        x = np.sin(2 * np.pi * f * t)[:, None]
        y = lowpass(x, RATE, 6.0)[:, 0]
        mid = slice(500, 1500)
        gain = np.sqrt(np.mean(y[mid] ** 2) / np.mean(x[mid, 0] ** 2))
        assert gain == pytest.approx(expected, abs=0.02), f
        if f == 1.0:
            lag = np.argmax(np.correlate(y[mid], x[mid, 0], "full")) - (1000 - 1)
            assert lag == 0
    with pytest.raises(MarkerError, match="rate above"):
        lowpass(np.zeros((50, 3)), 10.0, 6.0)
    with pytest.raises(MarkerError, match="even"):
        lowpass(np.zeros((50, 3)), 100.0, 6.0, order=3)


def test_resample_to_the_papers_rate():
    x = smooth(201)
    y = resample(x, RATE, 25.0)
    assert len(y) == 51
    np.testing.assert_allclose(y, x[::4], atol=1e-6)


def test_reach_segmentation_finds_each_movement():
    rest = np.zeros((60, 3))
    a = minimum_jerk_path([0, 0, 0], [0, 0.4, 0], 1.0, RATE)
    b = minimum_jerk_path([0, 0.4, 0], [0.2, 0.4, 0.3], 0.8, RATE)
    hand = np.vstack([rest, a, np.tile(a[-1], (50, 1)), b, np.tile(b[-1], (40, 1))])
    segs = find_reaches(hand, RATE)
    assert [s.index for s in segs] == [1, 2]
    assert abs(segs[0].start - 60) <= 12 and abs(segs[0].end - 160) <= 12
    assert abs(segs[1].start - 211) <= 12 and abs(segs[1].end - 291) <= 12
    assert segs[0].distance == pytest.approx(0.4, rel=0.05)
    assert hand_speed(hand, RATE).max() == pytest.approx(
        1.875 * np.sqrt(0.13) / 0.8, rel=0.02
    )  # the 2nd
    # small fidgets are not reaches
    assert (
        find_reaches(rest + 0.001 * np.sin(np.arange(60))[:, None], RATE, min_distance=0.05) == []
    )
