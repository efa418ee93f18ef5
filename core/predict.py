"""Posture prediction along a hand path (eqs 9-10) with a weighted pseudoinverse.

Two forms:

* **open loop** (the paper's model, MODEL.md section 4): ``Theta_t = Theta_{t-1} +
  Wo^-1 [J(Theta_{t-1}) Wo^-1]^# (r*_t - r*_{t-1})``. Only the path's increments are used; the
  predicted hand drifts from the path by the linearisation error. The fitting criteria measure
  this form.
* **closed loop** (for animation): each frame steps towards the path point itself,
  ``r*_t - r(Theta_{t-1})``, and repeats the step until the hand is within ``tolerance`` of it,
  so errors never accumulate.

The path is followed relative to the start: it is shifted so that its first point is the hand
of the start posture (for a measured trial the two differ by marker noise and link-length
averaging; for a designed reach they coincide).

**Range of motion** (``limits``, a :class:`~core.rom.RangeOfMotion`). The paper has no joint
limits; we add them the way the paper already holds an angle still. A held angle is an
infinite weight (``q = 1/w^2 = 0``): it takes no part in the step. Each step is solved with
every angle free; if that would carry angles past a limit, the one that would cross first
(the smallest fraction of its step) is moved exactly onto its limit and held, the hand
increment it still delivered is subtracted, and the step is solved again for the others: an
active set, at most seven solves, restarted every step so that an angle leaves its limit as
soon as the free solution moves it back inside. Every predicted posture therefore lies within
the limits, open and closed loop. A joint held at a limit can leave the remaining chain unable
to follow the path; closed loop then ends short of the target, and ``predict`` refuses the
reach (``OutOfReachError``, with the distance missing and the angles at their limits) or, with
``on_unreachable='clamp'``, returns it with a warning. No limits: every output is unchanged.
A damped ramp before the limits (Chan & Dubey 1995) is not used: the held-at-the-limit rule is
what the criteria of a fit with limits measure, and it keeps a joint's free motion the paper's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ErgoReachError, OutOfReachError
from .kinematics import safe_step, wrist_and_jacobian_scalar, wrist_position
from .linkage import Linkage
from .rom import RangeOfMotion

#: Damping (metres, for weights normalised to a smallest weight of 1) that the closed-loop form
#: uses by default. It only matters within a few millimetres of the straight-arm singularity.
DEFAULT_CLOSED_LOOP_DAMPING = 1e-3
#: Largest hand correction (m) one closed-loop step may take; larger errors take several steps.
MAX_CORRECTION_M = 0.05
#: Unreachable targets are pulled in to this fraction below the maximum reach.
CLAMP_MARGIN = 0.01
#: A closed-loop reach with limits counts as reached when its last frame is this close (m).
REACH_TOLERANCE_M = 1e-3
#: A closed-loop reach that strays farther than this (m) from its path says so.
STRAY_WARNING_M = 0.01
#: Extra corrections the last frame of a closed-loop reach with limits may take to settle.
SETTLE_CORRECTIONS = 40
#: Once an angle is held at a limit, the rest of the chain can be close to singular (a straight
#: arm with the torso held): the re-solves are damped at least this much (m) and their angle
#: increments capped (rad), so that a millimetre of hand motion never swings an angle across
#: its range. The step then delivers less than asked; closed loop corrects it.
HELD_DAMPING = 1e-2
HELD_MAX_STEP_RAD = 0.2
#: A step that would carry an angle less than this (rad) past a limit puts it onto the limit
#: without holding it. The capped steps make ties: an angle stepped 0.2 rad off a limit is
#: often stepped exactly 0.2 back, and whether the rounding left it one ulp past or short of
#: the limit decided whether it was held, and with it the rest of a clamped reach (a torso at
#: its 15 deg backrest limit on one NumPy, flexed 48 deg forward on another).
LIMIT_SLACK_RAD = 1e-12

Bounds = tuple[tuple[float, ...], tuple[float, ...]]


@dataclass(frozen=True)
class Prediction:
    """Predicted postures along a path.

    ``theta`` (T, 7) rad; ``hand`` (T, 3) predicted wrist in the base frame, m; ``target``
    (T, 3) the path the hand was asked to follow (shifted to start at the hand), m;
    ``hand_error`` (T,) distance between the two, m.
    """

    theta: NDArray[np.float64]
    hand: NDArray[np.float64]
    target: NDArray[np.float64]
    hand_error: NDArray[np.float64]
    closed_loop: bool
    warnings: tuple[str, ...] = field(default=())
    #: With limits: (T, 7) int8, -1 / +1 where an angle sits at its lower / upper limit.
    limit_state: NDArray[np.int8] | None = None

    @property
    def max_hand_error(self) -> float:
        return float(self.hand_error.max()) if len(self.hand_error) else 0.0

    @property
    def final_error(self) -> float:
        """Distance (m) between the hand and the path's last point at the last frame."""
        return float(self.hand_error[-1]) if len(self.hand_error) else 0.0


#: Angles that must be free (a finite weight) for the hand's three-component step to be solved.
MIN_FREE = 3


def expand_weights(weights: ArrayLike) -> NDArray[np.float64]:
    """Seven per-angle weights from 7 values, or from 4 segment weights (eq. 14).

    A weight of ``inf`` holds its angle still (``q = 1/w^2 = 0``, the paper's held angle).
    Raises :class:`ErgoReachError` unless all weights are positive, none is NaN and at least
    :data:`MIN_FREE` are finite: with fewer free angles ``J W^-1 J^T`` is singular in every
    posture (rank at most 2), so the paper's step is undefined and any kernel's step is
    rounding noise (it differed between NumPy 1.24 and 1.26 on the same weights).
    """
    w = np.asarray(weights, dtype=float).ravel()
    if w.shape == (4,):
        w = w[[0, 0, 1, 2, 2, 3, 3]]
    if w.shape != (7,):
        raise ErgoReachError(
            f"weights need 4 values (torso, clavicle, upper arm, forearm) or 7 (one per angle), "
            f"got {w.size}"
        )
    if np.any(np.isnan(w)) or not np.all(w > 0) or not np.any(np.isfinite(w)):
        raise ErgoReachError(
            f"weights must be positive numbers (inf holds an angle, not all of them), got {w.tolist()}"
        )
    free = int(np.count_nonzero(np.isfinite(w)))
    if free < MIN_FREE:
        raise ErgoReachError(
            f"weights hold {7 - free} of the 7 angles (inf), got {w.tolist()}: at least "
            f"{MIN_FREE} must be free, as the hand's step has three components"
        )
    return w


def inverse_squared(weights: ArrayLike) -> tuple[float, ...]:
    """``q = 1/w**2`` normalised so that ``max(q) = 1`` (only weight ratios matter)."""
    w = expand_weights(weights)
    with np.errstate(over="ignore", under="ignore"):  # 1e300 against 1e-300: that joint is held
        w = w / w[np.isfinite(w)].min()
        return tuple((1.0 / (w * w)).tolist())  # inf -> 0: held


def geometry(linkage: Linkage) -> tuple[float, float, float, float, float]:
    """``(l1, l2 sin(alpha), l2 cos(alpha), l3, l4)`` for the scalar kernels."""
    return (
        linkage.l1,
        linkage.l2 * math.sin(linkage.alpha),
        linkage.l2 * math.cos(linkage.alpha),
        linkage.l3,
        linkage.l4,
    )


def limited_step(
    jr: tuple[float, ...],
    q: tuple[float, ...],
    dx: float,
    dy: float,
    dz: float,
    lam2: float,
    th: list[float],
    lower: tuple[float, ...],
    upper: tuple[float, ...],
) -> list[float]:
    """:func:`~core.kinematics.step_scalar` with the range of motion as an active set.

    ``th`` (7 floats, rad) is the posture the step starts from, ``lower``/``upper`` the limits.
    An angle the free step would carry past a limit is moved onto it and held (``q = 0``, the
    paper's infinite weight); the first to cross goes first, and the rest of the step is solved
    again for the others. Returns the 7 increments; ``th + step`` is within the limits.
    """
    qq = list(q)
    out = [0.0] * 7
    held = [False] * 7
    lam2_now = lam2
    for _ in range(7):
        d = safe_step(jr, qq, dx, dy, dz, lam2_now)
        if lam2_now != lam2:
            big = max(abs(v) for i, v in enumerate(d) if not held[i])
            if big > HELD_MAX_STEP_RAD:
                k = HELD_MAX_STEP_RAD / big
                d = tuple(v * k for v in d)
        worst = -1
        first = 2.0
        for i in range(7):
            if held[i]:
                continue
            new = th[i] + d[i]
            if new > upper[i] + LIMIT_SLACK_RAD:
                f = (upper[i] - th[i]) / d[i] if d[i] > 0.0 else 0.0
            elif new < lower[i] - LIMIT_SLACK_RAD:
                f = (lower[i] - th[i]) / d[i] if d[i] < 0.0 else 0.0
            else:
                continue
            if f < first:
                first, worst = f, i
        if worst < 0:
            for i in range(7):
                if not held[i]:  # within the slack of a limit: onto it, not held
                    out[i] = min(max(th[i] + d[i], lower[i]), upper[i]) - th[i]
            return out
        i = worst
        delta = (upper[i] if th[i] + d[i] > upper[i] else lower[i]) - th[i]
        out[i] = delta
        held[i] = True
        qq[i] = 0.0
        c = 3 + 3 * i
        dx -= jr[c] * delta
        dy -= jr[c + 1] * delta
        dz -= jr[c + 2] * delta
        lam2_now = max(lam2, HELD_DAMPING**2)
    return out


def open_loop_angles(
    theta0: list[float],
    increments: list[tuple[float, float, float]],
    q: tuple[float, ...],
    geom: tuple[float, float, float, float, float],
    lam2: float = 0.0,
    bounds: Bounds | None = None,
) -> list[list[float]]:
    """The paper's recursion in plain floats: ``T = len(increments) + 1`` postures.

    ``theta0`` 7 floats (rad); ``increments`` the path steps ``r*_t - r*_{t-1}`` (m). This is
    the hot loop of every fit, so it takes and returns Python lists. ``bounds`` (lower, upper)
    keeps every posture within a range of motion (:func:`limited_step`).
    """
    if bounds is not None:
        return _open_loop_limited(theta0, increments, q, geom, lam2, bounds)
    l1, l2s, l2c, l3, l4 = geom
    th = list(theta0)
    out = [th]
    kernel = wrist_and_jacobian_scalar
    for dx, dy, dz in increments:
        jr = kernel(th, l1, l2s, l2c, l3, l4)
        d = safe_step(jr, q, dx, dy, dz, lam2)
        th = [
            th[0] + d[0],
            th[1] + d[1],
            th[2] + d[2],
            th[3] + d[3],
            th[4] + d[4],
            th[5] + d[5],
            th[6] + d[6],
        ]
        out.append(th)
    return out


def _open_loop_limited(theta0, increments, q, geom, lam2, bounds: Bounds) -> list[list[float]]:
    l1, l2s, l2c, l3, l4 = geom
    lower, upper = bounds
    th = list(theta0)
    out = [th]
    kernel = wrist_and_jacobian_scalar
    for dx, dy, dz in increments:
        jr = kernel(th, l1, l2s, l2c, l3, l4)
        d = limited_step(jr, q, dx, dy, dz, lam2, th, lower, upper)
        th = [a + b for a, b in zip(th, d)]
        out.append(th)
    return out


#: A path point this little (m) beyond the linkage's reach is on its boundary, not out of reach.
REACH_ROUNDING_M = 1e-6


def millimetres(metres: float) -> str:
    """A distance in mm: whole ones, and under 1 mm to two significant digits (not "0 mm")."""
    mm = metres * 1000.0
    return f"{mm:.0f} mm" if abs(mm) >= 1.0 or mm == 0.0 else f"{mm:.2g} mm"


def _check_reach(linkage: Linkage, target: NDArray[np.float64]) -> tuple[int, float]:
    """Frame and amount (m) of the worst overshoot of the linkage's reach; (-1, 0) if none (or
    none past :data:`REACH_ROUNDING_M`: a point put on the boundary by a calculation)."""
    dist = np.linalg.norm(target, axis=1)
    worst = int(np.argmax(dist))
    short = float(dist[worst] - linkage.max_reach)
    return (worst, short) if short > REACH_ROUNDING_M else (-1, 0.0)


def predict(
    linkage: Linkage,
    theta0: ArrayLike,
    path: ArrayLike,
    weights: ArrayLike,
    *,
    closed_loop: bool = False,
    damping: float | None = None,
    tolerance: float = 1e-5,
    max_corrections: int = 4,
    on_unreachable: str = "raise",
    limits: RangeOfMotion | None = None,
) -> Prediction:
    """Predict the postures that move the hand along ``path``.

    ``theta0`` (7,) start posture, rad; ``path`` (T, 3) hand positions in the base frame, m;
    ``weights`` 4 segment or 7 per-angle weights (the diagonal of ``Wo``). ``damping`` in metres
    (default 0 open loop, :data:`DEFAULT_CLOSED_LOOP_DAMPING` closed loop). Closed loop repeats
    each frame's step up to ``max_corrections`` times until the hand is within ``tolerance`` (m).

    A path point farther from L5/S1 than :attr:`Linkage.max_reach` raises
    :class:`OutOfReachError` naming the frame and the distance missing, unless
    ``on_unreachable='clamp'``: then the hand goes as far towards it as the linkage allows
    (the closed-loop form with damped, capped steps; ``hand_error`` shows the gap and a
    warning says so).

    ``limits`` keeps every posture within a range of motion (see the module docstring); the
    start posture must lie within it. Closed loop then also refuses (or, with
    ``on_unreachable='clamp'``, reports) a reach whose last frame ends more than
    :data:`REACH_TOLERANCE_M` from the target because angles sit at their limits.
    ``Prediction.limit_state`` marks the frames where each angle is at a limit.
    """
    th0 = np.asarray(theta0, dtype=float)
    if th0.shape != (7,) or not np.all(np.isfinite(th0)):
        raise ErgoReachError(
            f"start posture must be 7 finite angles in radians, got {th0.tolist()}"
        )
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 1:
        raise ErgoReachError(f"hand path must have shape (T, 3) with T >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        bad = int(np.argwhere(~np.isfinite(p))[0, 0])
        raise ErgoReachError(
            f"hand path's point {bad + 1} of {len(p)} is missing (NaN): fill gaps first"
        )
    if on_unreachable not in ("raise", "clamp"):
        raise ErgoReachError(f"on_unreachable={on_unreachable!r}: use 'raise' or 'clamp'")
    bounds: Bounds | None = None
    if limits is not None:
        bad_start = limits.violations(th0)
        if bad_start:
            raise ErgoReachError(
                "the start posture is outside the range of motion: "
                + "; ".join(bad_start)
                + " (pose it within the limits, or turn the limits off)"
            )
        bounds = (limits.lower, limits.upper)
    q = inverse_squared(weights)
    geom = geometry(linkage)
    hand0 = wrist_position(linkage, th0)
    target = p - p[0] + hand0
    warnings: list[str] = []
    frame, short = _check_reach(linkage, target)
    if frame >= 0:
        # the point's number counts from 1 (a caller knows which frame the path starts at)
        digits = 3 if short >= 5e-4 else 6  # else the two distances read the same
        msg = (
            f"the hand path's point {frame + 1} of {len(target)} is "
            f"{np.linalg.norm(target[frame]):.{digits}f} m from L5/S1 but the linkage reaches at "
            f"most {linkage.max_reach:.{digits}f} m: out of reach by {millimetres(short)}"
        )
        if on_unreachable == "raise":
            raise OutOfReachError(
                msg + " (move the target closer, or let the hand stop short)", frame, short
            )
        if damping is None or damping <= 0.0:
            damping = DEFAULT_CLOSED_LOOP_DAMPING
        closed_loop = True
    if damping is None:
        damping = DEFAULT_CLOSED_LOOP_DAMPING if closed_loop else 0.0
    lam2 = float(damping) ** 2

    if not closed_loop:
        inc = [tuple(row) for row in np.diff(target, axis=0).tolist()]
        thetas = np.array(open_loop_angles(th0.tolist(), inc, q, geom, lam2, bounds))
    else:
        goal = target
        if frame >= 0:
            # Aim at the nearest point the straight chain could touch; the hand stops short of it.
            radius = np.linalg.norm(target, axis=1, keepdims=True)
            limit = linkage.max_reach * (1.0 - CLAMP_MARGIN)
            goal = np.where(radius > limit, target * (limit / np.maximum(radius, 1e-12)), target)
        thetas = np.array(
            _closed_loop(
                th0.tolist(),
                goal.tolist(),
                q,
                geom,
                lam2,
                tolerance,
                max_corrections,
                MAX_CORRECTION_M,
                bounds,
            )
        )
    hand = wrist_position(linkage, thetas)
    err = np.linalg.norm(hand - target, axis=1)
    state = None if limits is None else limits.limit_state(thetas)
    if frame >= 0:
        warnings.append(f"{msg}; the hand stops {millimetres(err[frame])} short there")
    if closed_loop and frame < 0:
        warnings += _arrival(err, limits, state, on_unreachable)
    return Prediction(thetas, hand, target, err, closed_loop, tuple(warnings), state)


def _arrival(
    err: NDArray[np.float64],
    limits: RangeOfMotion | None,
    state: NDArray[np.int8] | None,
    on_unreachable: str,
) -> list[str]:
    """Whenever a closed-loop hand ends away from its target, say so (never a silent wrong
    answer): raise :class:`OutOfReachError` or, clamping, return the warning; also warn of a
    path strayed from on the way."""
    missing = float(err[-1])
    if missing > REACH_TOLERANCE_M:
        if limits is not None and state is not None:
            held = [
                f"θ{i + 1} {limits.names[i][0 if side < 0 else 1]}"
                for i, side in enumerate(state[-1])
                if side != 0
            ]
            msg = (
                f"within the range of motion the hand stops {missing * 1000:.0f} mm short of the "
                f"target (at their limits: {', '.join(held) or 'none; the path leads it astray'})"
            )
            advice = " (move the target, allow stopping short, or turn the limits off)"
        else:
            msg = (
                f"the hand ends {missing * 1000:.0f} mm from the path's end: at the edge of the "
                "reach the straight arm cannot be solved exactly"
            )
            advice = " (move the target a little closer, or allow stopping short)"
        if on_unreachable == "raise":
            raise OutOfReachError(msg + advice, len(err) - 1, missing)
        return [msg]
    if float(err.max()) > STRAY_WARNING_M:
        worst = int(np.argmax(err))
        return [
            f"the hand strays up to {err[worst] * 1000:.0f} mm from its path (at its point "
            f"{worst + 1} of {len(err)}) before it arrives"
        ]
    return []


def _closed_loop(
    theta0: list[float],
    targets: list[list[float]],
    q: tuple[float, ...],
    geom: tuple[float, float, float, float, float],
    lam2: float,
    tol: float,
    max_corr: int,
    max_step: float,
    bounds: Bounds | None = None,
) -> list[list[float]]:
    l1, l2s, l2c, l3, l4 = geom
    th = list(theta0)
    out = [th]
    kernel = wrist_and_jacobian_scalar
    tol2 = tol * tol
    max_step2 = max_step * max_step
    last = len(targets) - 1
    for k, (tx, ty, tz) in enumerate(targets[1:], start=1):
        # With limits, progress near a limit is slower: let the last frame settle on the target.
        tries = 1 + max_corr + (SETTLE_CORRECTIONS if bounds is not None and k == last else 0)
        for _ in range(tries):
            jr = kernel(th, l1, l2s, l2c, l3, l4)
            d0, d1, d2 = tx - jr[0], ty - jr[1], tz - jr[2]
            e2 = d0 * d0 + d1 * d1 + d2 * d2
            if e2 <= tol2:
                break
            if e2 > max_step2:
                # A linearised step is only good for small moves: cap the correction.
                k_ = max_step / math.sqrt(e2)
                d0, d1, d2 = d0 * k_, d1 * k_, d2 * k_
            d: Sequence[float] = (
                safe_step(jr, q, d0, d1, d2, lam2)
                if bounds is None
                else limited_step(jr, q, d0, d1, d2, lam2, th, bounds[0], bounds[1])
            )
            th = [a + b for a, b in zip(th, d)]
        out.append(th)
    return out


def posture_move(
    linkage: Linkage,
    start: ArrayLike,
    end: ArrayLike,
    frames: int,
    limits: RangeOfMotion | None = None,
) -> Prediction:
    """Every angle from posture ``start`` to ``end`` (7,) rad over ``frames`` frames along the
    minimum-jerk profile, all starting and stopping together: a return to a rest posture, which
    following the hand's path back to its rest does not give (the pseudoinverse's postures
    drift: the demo's hand, back over the desk after a reach to the shelf, kept its elbow 16 cm
    higher than before). ``target`` is where the move takes the hand (``hand_error`` 0). With
    ``limits`` both postures must lie within them, and so does every one between (a box is
    convex); ``limit_state`` then says where an angle sits at a limit."""
    from .paths import minimum_jerk_profile

    a, b = (np.asarray(p, dtype=float) for p in (start, end))
    for name, p in (("start", a), ("end", b)):
        if p.shape != (7,) or not np.all(np.isfinite(p)):
            raise ErgoReachError(f"{name} posture must be 7 finite angles in radians")
    if frames < 2:
        raise ErgoReachError(f"a move takes at least 2 frames, got {frames}")
    if limits is not None:
        for name, p in (("start", a), ("end", b)):
            bad = limits.violations(p)
            if bad:
                raise ErgoReachError(
                    f"the {name} posture is outside the range of motion ({'; '.join(bad)}): "
                    "widen the limits, or move without them"
                )
    theta = a + minimum_jerk_profile(frames)[:, None] * (b - a)
    state = None if limits is None else limits.limit_state(theta)
    hand = wrist_position(linkage, theta)
    return Prediction(theta, hand, hand.copy(), np.zeros(len(theta)), False, (), state)
