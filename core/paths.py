"""Hand paths: minimum-jerk point-to-point reaches, resampling, and the paper's protocol."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline

from .errors import ErgoReachError, real_number, shown
from .kinematics import forward_kinematics
from .linkage import Linkage


def max_frames() -> int:
    """The most frames a trial or a reach may have: 1,000,000 (over 11 hours at 25 Hz), or the
    ``ERGOREACH_MAX_FRAMES`` environment variable. Checked before any work is done."""
    import os

    text = os.environ.get("ERGOREACH_MAX_FRAMES", "1000000")
    try:
        limit = int(text)
    except ValueError:
        limit = 0
    if limit < 2:
        raise ErgoReachError(
            f"ERGOREACH_MAX_FRAMES={text!r}: give a whole number of frames, at least 2 (or unset "
            "it for the default 1000000)"
        )
    return limit


def check_frames(frames: float, what: str) -> None:
    """Refuse ``frames`` over :func:`max_frames`, saying how to raise the limit."""
    limit = max_frames()
    if not frames <= limit:
        raise ErgoReachError(
            f"{what} would have {frames:.4g} frames; the limit is {limit} (lower the rate or the "
            "duration, or set ERGOREACH_MAX_FRAMES)"
        )


def frame_count(duration: float, rate: float) -> int:
    """Frames for a movement of ``duration`` seconds sampled at ``rate`` Hz, both ends included."""
    if not (real_number(duration) and duration > 0 and math.isfinite(duration)):
        raise ErgoReachError(
            f"duration must be a positive number of seconds, got {shown(duration)}"
        )
    if not (rate > 0 and math.isfinite(rate)):
        raise ErgoReachError(f"frame rate must be a positive number of Hz, got {shown(rate)}")
    check_frames(duration * rate + 1, f"a {duration:g} s reach at {rate:g} Hz")
    if duration * rate < 0.5:  # its two frames would lie 1 / rate apart, far longer than it
        raise ErgoReachError(
            f"a {duration:g} s reach at {rate:g} Hz is shorter than half a frame (a frame is "
            f"{1.0 / rate:.4g} s): raise the rate to at least {0.5 / duration:.4g} Hz or "
            f"lengthen the duration to at least {0.5 / rate:.4g} s"
        )
    return max(1, int(round(duration * rate))) + 1  # half a frame, rounded to even: one step


def rate_from_times(times: ArrayLike, default: float = 25.0) -> float:
    """Sample rate (Hz) of strictly increasing sample ``times`` (s): the median step's inverse;
    ``default`` for a single sample."""
    t = np.asarray(times, dtype=float)
    if len(t) < 2:
        return default
    steps = np.diff(t)
    if not np.all(steps > 0) or not np.all(np.isfinite(steps)):
        bad = int(np.argmax(~(steps > 0))) + 1
        raise ErgoReachError(f"sample times must increase strictly; sample {bad + 1} does not")
    return float(1.0 / np.median(steps))


def minimum_jerk_profile(n: int) -> NDArray[np.float64]:
    """``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` at ``n`` evenly spaced tau in [0, 1]."""
    tau = np.linspace(0.0, 1.0, n)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def minimum_jerk_path(
    start: ArrayLike, end: ArrayLike, duration: float, rate: float, bow: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Straight minimum-jerk path (Flash & Hogan 1985) from ``start`` to ``end`` (3,), metres.

    Returns (T, 3) with ``T = round(duration * rate) + 1`` frames, first and last exactly at the
    two points. ``bow`` (3,) m bends it: the quadratic Bezier curve whose middle lies ``bow``
    off the straight line's, travelled with the same minimum-jerk profile along its length.
    """
    a = np.asarray(start, dtype=float)
    b = np.asarray(end, dtype=float)
    s = minimum_jerk_profile(frame_count(duration, rate))
    if bow is None or not np.any(np.asarray(bow, dtype=float)):
        return np.asarray(a + np.outer(s, b - a), dtype=np.float64)
    control = (a + b) / 2 + 2.0 * np.asarray(bow, dtype=float)

    def curve(u: NDArray[np.float64]) -> NDArray[np.float64]:
        return (1 - u) ** 2 * a + 2 * u * (1 - u) * control + u**2 * b

    u = np.linspace(0.0, 1.0, 513)[:, None]
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve(u), axis=0), axis=1))])
    out = curve(np.interp(s * length[-1], length, u[:, 0])[:, None])
    out[0], out[-1] = a, b
    return np.asarray(out, dtype=np.float64)


def resample_path(times: ArrayLike, path: ArrayLike, rate: float) -> tuple[NDArray, NDArray]:
    """Resample a path (T, D) sampled at ``times`` (T,) s to ``rate`` Hz.

    Cubic spline through the samples (linear below 4 samples). Returns ``(new_times, new_path)``
    from the first time to the last sample that fits at the new rate.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(path, dtype=float)
    if t.ndim != 1 or len(t) != len(p) or len(t) < 2:
        raise ErgoReachError(
            f"need at least 2 samples with matching times, got {t.shape}, {p.shape}"
        )
    if np.any(np.diff(t) <= 0):
        raise ErgoReachError("sample times must increase strictly")
    if not (rate > 0 and math.isfinite(rate)):
        raise ErgoReachError(f"frame rate must be a positive number of Hz, got {shown(rate)}")
    check_frames((t[-1] - t[0]) * rate + 1, f"resampling {t[-1] - t[0]:.4g} s to {rate:g} Hz")
    n = int(math.floor((t[-1] - t[0]) * rate + 1e-9)) + 1
    new_t = t[0] + np.arange(n) / rate
    spline = make_interp_spline(t, p, k=3 if len(t) >= 4 else 1, axis=0)
    return new_t, spline(new_t)


def resample_by_arclength(path: ArrayLike, n: int) -> NDArray[np.float64]:
    """``n`` points along a polyline (T, 3) at minimum-jerk spacing in arc length."""
    p = np.asarray(path, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(p[:1], n, axis=0)
    want = minimum_jerk_profile(n) * s[-1]
    return np.stack([np.interp(want, s, p[:, k]) for k in range(3)], axis=1)


# The paper's protocol (MODEL.md section 8).
#: Seated start posture: torso upright, upper arm slightly forward and out, elbow flexed. Rad.
SEATED_POSTURE = tuple(math.radians(v) for v in (0.0, 0.0, 0.0, 15.0, -10.0, 0.0, 80.0))
#: Point codes -> (height, offset angle deg, distance as a fraction of arm length).
PROTOCOL_POINTS = {
    1: ("shoulder", 0.0, 0.6), 3: ("shoulder", 0.0, 1.2),
    2: ("shoulder", 45.0, 0.6), 4: ("shoulder", 45.0, 1.2),
    5: ("hip", 0.0, 0.6), 7: ("hip", 0.0, 1.2),
    6: ("hip", 45.0, 0.6), 8: ("hip", 45.0, 1.2),
}  # fmt: skip
PROTOCOL_TRIALS = ("AP13", "AP24", "AP57", "AP68", "ML12", "ML34", "ML56", "ML78",
                   "UD15", "UD26", "UD37", "UD48")  # fmt: skip


@dataclass(frozen=True)
class ProtocolPath:
    """One of the paper's 12 hand paths: ``code`` like ``'AP13'``, ``path`` (T, 3) m."""

    code: str
    movement: str
    path: NDArray[np.float64]


def protocol_points(linkage: Linkage, hip_height: float = 0.0) -> dict[int, NDArray[np.float64]]:
    """The 8 crossing points in the base frame, metres.

    Heights: the acromion of the upright zero posture (shoulder) or ``hip_height`` (base-frame
    z; the default 0 puts it at L5/S1, the ASIS level). Distance: horizontal, from the right
    acromion, 60% or 120% of the arm length ``l3 + l4``; offset 0 deg straight ahead, 45 deg
    towards the subject's right.
    """
    shoulder = forward_kinematics(linkage, np.zeros(7))[2]
    out = {}
    for code, (height, angle, frac) in PROTOCOL_POINTS.items():
        d = frac * linkage.arm_length
        a = math.radians(angle)
        z = shoulder[2] if height == "shoulder" else hip_height
        out[code] = np.array([shoulder[0] + d * math.sin(a), shoulder[1] + d * math.cos(a), z])
    return out


def protocol_paths(
    linkage: Linkage, duration: float = 0.96, rate: float = 25.0, hip_height: float = 0.0
) -> list[ProtocolPath]:
    """The 12 protocol paths (AP13 ... UD48) as minimum-jerk reaches between crossing points.

    The defaults give 25 frames at the paper's 25 Hz.
    """
    pts = protocol_points(linkage, hip_height)
    return [
        ProtocolPath(code, code[:2], minimum_jerk_path(pts[int(code[2])], pts[int(code[3])],
                                                       duration, rate))
        for code in PROTOCOL_TRIALS
    ]  # fmt: skip
