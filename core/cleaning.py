"""Cleaning landmark trajectories: gap filling, zero-lag low-pass filtering, resampling."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.signal import butter, sosfiltfilt

from .errors import MarkerError, shown

DEFAULT_MAX_GAP = 10
DEFAULT_CUTOFF_HZ = 6.0
DEFAULT_ORDER = 4


@dataclass(frozen=True)
class Gap:
    """A run of missing samples: ``start`` frame (0-based), ``length`` frames."""

    landmark: str
    start: int
    length: int
    filled: bool


def runs_of_true(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """``(start, length)`` of each run of True in a 1-D boolean array."""
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a), int(b - a)) for a, b in zip(edges[::2], edges[1::2])]


def find_gaps(x: NDArray[np.float64]) -> list[tuple[int, int]]:
    """``(start, length)`` of each run of missing (non-finite) samples in ``x`` (T, 3)."""
    return runs_of_true(~np.all(np.isfinite(x), axis=1))


def fill_gaps(
    landmarks: Mapping[str, NDArray[np.float64]],
    rate: float,
    max_gap: int = DEFAULT_MAX_GAP,
    cut: bool = False,
) -> tuple[dict[str, NDArray[np.float64]], list[Gap], slice]:
    """Fill interior gaps up to ``max_gap`` frames by cubic interpolation of each coordinate.

    A longer gap, or one at the start or end of the trial, cannot be filled. Then either
    :class:`MarkerError` names the landmark, the frames and the seconds, or with ``cut=True``
    the trial is cut to its longest stretch in which every landmark is present; the returned
    slice says which frames remain (of the input).
    """
    out: dict[str, NDArray[np.float64]] = {}
    gaps: list[Gap] = []
    unfillable: list[Gap] = []
    for name, x in landmarks.items():
        x = np.array(x, dtype=float)
        n = len(x)
        ok = np.all(np.isfinite(x), axis=1)
        if not ok.any():
            raise MarkerError(f"landmark {name} is missing in every frame")
        for start, length in find_gaps(x):
            interior = start > 0 and start + length < n
            if interior and length <= max_gap:
                gaps.append(Gap(name, start, length, True))
            else:
                g = Gap(name, start, length, False)
                gaps.append(g)
                unfillable.append(g)
        t = np.flatnonzero(ok)
        # A spline through every present sample, built only for a landmark with a gap to fill
        # (on a long trial it is most of the cleaning's time).
        if len(t) >= 2 and any(g.landmark == name and g.filled for g in gaps):
            spline = CubicSpline(t, x[ok], axis=0) if len(t) >= 4 else None
            for g in gaps:
                if g.landmark == name and g.filled:
                    idx = np.arange(g.start, g.start + g.length)
                    if spline is not None:
                        x[idx] = spline(idx)
                    else:
                        for k in range(3):
                            x[idx, k] = np.interp(idx, t, x[ok, k])
        out[name] = x
    n = len(next(iter(out.values())))
    if not unfillable:
        return out, gaps, slice(0, n)
    if not cut:
        worst = max(unfillable, key=lambda g: g.length)
        where = (
            "at the start"
            if worst.start == 0
            else "at the end"
            if worst.start + worst.length == n
            else "inside the trial"
        )
        raise MarkerError(
            f"landmark {worst.landmark} is missing for {worst.length} frames "
            f"({worst.length / rate:.2f} s) {where}, from frame {worst.start + 1}; gaps of up to "
            f"{max_gap} frames are filled. Allow longer gaps (--max-gap) or cut the trial to "
            "its longest clean stretch (--cut)"
        )
    present = np.all([np.all(np.isfinite(v), axis=1) for v in out.values()], axis=0)
    best_start, best_len = max(runs_of_true(present), key=lambda r: r[1], default=(0, 0))
    if best_len < 2:
        raise MarkerError("no stretch of 2 or more frames has every landmark present")
    keep = slice(best_start, best_start + best_len)
    return {k: v[keep] for k, v in out.items()}, gaps, keep


#: The lowest corrected cutoff, as a share of the Nyquist frequency, a Butterworth is designed for.
MIN_CUTOFF_SHARE = 1e-4


def _up3(x: float) -> float:
    """``x`` rounded up to 3 significant digits: a least value shown never below itself."""
    step = 10.0 ** (math.floor(math.log10(x)) - 2)
    return math.ceil(x / step - 1e-9) * step


def lowpass(
    x: NDArray[np.float64],
    rate: float,
    cutoff: float = DEFAULT_CUTOFF_HZ,
    order: int = DEFAULT_ORDER,
) -> NDArray[np.float64]:
    """Zero-lag Butterworth low-pass along axis 0.

    ``order`` is the order of the whole zero-lag filter: a Butterworth of half that order runs
    forwards and backwards (``sosfiltfilt``), its cutoff raised by Winter's correction
    ``1 / (2**(1/2) - 1)**(1/4)`` so that the double pass is -3 dB at ``cutoff``.
    """
    if order < 2 or order % 2:
        raise MarkerError(f"filter order must be an even number >= 2 (zero-lag), got {order}")
    if not (cutoff > 0 and math.isfinite(cutoff)):
        raise MarkerError(f"filter cutoff must be a positive number of Hz, got {shown(cutoff)}")
    corrected = cutoff / (2.0 ** (1.0 / 2.0) - 1.0) ** 0.25
    nyquist = rate / 2.0
    if corrected < MIN_CUTOFF_SHARE * nyquist:
        # Butterworth design is numerically singular this far below the Nyquist frequency.
        raise MarkerError(
            f"a {cutoff:g} Hz low-pass is too low for a {rate:g} Hz trial (at least "
            f"{_up3(MIN_CUTOFF_SHARE * nyquist * (2.0**0.5 - 1.0) ** 0.25):g} Hz); raise it or "
            "switch the filter off (--filter off)"
        )
    if corrected >= nyquist:
        raise MarkerError(
            f"a {cutoff:g} Hz low-pass needs a rate above {2 * corrected:.1f} Hz; this trial is "
            f"{rate:g} Hz. Lower the cutoff or switch the filter off (--filter off)"
        )
    sos = butter(order // 2, corrected / nyquist, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), len(x) - 1)
    if padlen < 1:
        return np.array(x, dtype=float)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def resample(x: NDArray[np.float64], rate: float, new_rate: float) -> NDArray[np.float64]:
    """Cubic-spline resampling of (T, D) samples from ``rate`` to ``new_rate`` Hz."""
    from .paths import resample_path

    t = np.arange(len(x)) / rate
    return resample_path(t, x, new_rate)[1]
