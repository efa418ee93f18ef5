"""Finding reach movements in a long recording from the hand speed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .cleaning import lowpass
from .errors import MarkerError

DEFAULT_FRACTION = 0.05
DEFAULT_PEAK_FRACTION = 0.3
DEFAULT_MIN_DISTANCE_M = 0.05


@dataclass(frozen=True)
class Segment:
    """A movement from frame ``start`` to ``end`` (0-based, inclusive) of the trial."""

    index: int
    start: int
    end: int
    rate: float
    peak_speed: float
    distance: float

    @property
    def start_time(self) -> float:
        return self.start / self.rate

    @property
    def end_time(self) -> float:
        return self.end / self.rate

    def describe(self) -> str:
        return (
            f"segment {self.index}: frames {self.start + 1}-{self.end + 1} "
            f"({self.start_time:.2f}-{self.end_time:.2f} s), hand travels {self.distance * 100:.0f} cm, "
            f"peak {self.peak_speed:.2f} m/s"
        )


def hand_speed(
    hand: NDArray[np.float64], rate: float, smooth_hz: float | None = 6.0
) -> NDArray[np.float64]:
    """Hand speed (T,) m/s from positions (T, 3), low-passed first (zero lag) if ``smooth_hz``;
    zero for a single frame (no movement to measure)."""
    x = hand
    if len(x) < 2:
        return np.zeros(len(x))
    if smooth_hz and len(x) > 6 and rate > 2.6 * smooth_hz:
        x = lowpass(x, rate, smooth_hz)
    return np.linalg.norm(np.gradient(x, 1.0 / rate, axis=0), axis=1)


def find_reaches(
    hand: NDArray[np.float64],
    rate: float,
    fraction: float = DEFAULT_FRACTION,
    peak_fraction: float = DEFAULT_PEAK_FRACTION,
    min_distance: float = DEFAULT_MIN_DISTANCE_M,
) -> list[Segment]:
    """Movements of the hand: each speed peak above ``peak_fraction`` of the trial's fastest,
    from where the speed last rose above ``fraction`` of that peak to where it next falls below
    it. Movements shorter than ``min_distance`` of hand travel are dropped. Numbered from 1."""
    if not 0 < fraction < peak_fraction <= 1:
        raise MarkerError("need 0 < fraction < peak_fraction <= 1")
    v = hand_speed(hand, rate)
    if len(v) < 3 or not np.isfinite(v).all() or v.max() <= 0:
        return []
    out: list[Segment] = []
    taken = np.zeros(len(v), bool)
    order = np.argsort(v)[::-1]
    lowest_peak = peak_fraction * v.max()
    for peak in order:
        if v[peak] < lowest_peak:
            break  # the order is by falling speed: no later frame can be a peak
        if taken[peak]:
            continue
        level = fraction * v[peak]
        s = peak
        while s > 0 and v[s - 1] > level and not taken[s - 1]:
            s -= 1
        e = peak
        while e < len(v) - 1 and v[e + 1] > level and not taken[e + 1]:
            e += 1
        taken[s : e + 1] = True
        dist = float(np.sum(np.linalg.norm(np.diff(hand[s : e + 1], axis=0), axis=1)))
        if dist >= min_distance and e > s:
            out.append(Segment(0, int(s), int(e), rate, float(v[peak]), dist))
    out.sort(key=lambda g: g.start)
    return [
        Segment(i + 1, g.start, g.end, g.rate, g.peak_speed, g.distance) for i, g in enumerate(out)
    ]
