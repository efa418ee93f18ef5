"""From marker positions to the seven angles (MODEL.md section 6).

Landmarks, in the lab frame with a known vertical: ``R_ASIS``, ``L_ASIS``, ``SUPRASTERNALE``,
``R_ACROMION``, ``R_ELBOW``, ``R_WRIST`` (arrays (T, 3), metres). L5/S1 is the ASIS midpoint.
One base frame per trial, from the mean ASIS positions: origin L5/S1, X0 the ASIS line
(left -> right) made horizontal, Z0 the lab vertical, Y0 = Z0 x X0. A warning is returned when
the pelvis moves more than :data:`PELVIS_MOTION_WARN_M` from its mean.

The inverse is not unique (MODEL.md section 6): the upper arm (t4, t5) ~ (t4 + pi, pi - t5)
and the forearm (t6, t7) ~ (pi - t6, t7 + pi) give the same joint centres. The first frame
takes the branch nearest a start posture (default: the anatomical posture, all zero), later
frames the branch nearest the previous frame, and every angle is unwrapped in time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import MarkerError
from .linkage import Linkage

LANDMARKS = ("R_ASIS", "L_ASIS", "SUPRASTERNALE", "R_ACROMION", "R_ELBOW", "R_WRIST")
PELVIS_MOTION_WARN_M = 0.02
_TWO_PI = 2.0 * math.pi
#: |cos| of t5 (t6) above which t4 (t7) counts as measured rather than noise (about 15 deg
#: from the singularity).
_WELL_DETERMINED = 0.25
#: |cos t5| below which t4 is held at its last well-determined value (about 3 deg from -90).
_GIMBAL_HOLD = 0.05


@dataclass(frozen=True)
class BaseFrame:
    """``base = rotation @ (lab - origin)``; ``rotation`` rows are X0, Y0, Z0 in lab axes."""

    origin: NDArray[np.float64]
    rotation: NDArray[np.float64]

    def to_base(self, lab: ArrayLike) -> NDArray[np.float64]:
        return (np.asarray(lab, dtype=float) - self.origin) @ self.rotation.T

    def to_lab(self, base: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(base, dtype=float) @ self.rotation + self.origin


@dataclass(frozen=True)
class MeasuredReach:
    """Angles and geometry extracted from one trial.

    ``theta`` (T, 7) rad; ``linkage`` per-trial mean lengths and alpha; ``hand_path`` (T, 3)
    wrist in the base frame, m; ``joints`` (T, 5, 3) the measured joint centres in the base
    frame (L5/S1, suprasternale, acromion, elbow, wrist).
    """

    theta: NDArray[np.float64]
    linkage: Linkage
    hand_path: NDArray[np.float64]
    joints: NDArray[np.float64]
    base_frame: BaseFrame
    warnings: tuple[str, ...] = field(default=())
    #: ``'trial'``: one base frame (``base_frame``); ``'frame'``: one per frame (``base_frame``
    #: is then their mean, for placing a mannequin).
    pelvis: str = "trial"


def _wrap(x: float) -> float:
    return (x + math.pi) % _TWO_PI - math.pi


def _pelvis_rotations(
    r_asis: NDArray[np.float64], l_asis: NDArray[np.float64], vertical: ArrayLike
) -> NDArray[np.float64]:
    """Base-frame rotations (T, 3, 3), rows X0, Y0, Z0, from ASIS positions (T, 3) each."""
    z = np.asarray(vertical, dtype=float)
    z = z / np.linalg.norm(z)
    x = r_asis - l_asis
    x = x - (x @ z)[:, None] * z
    n = np.linalg.norm(x, axis=1)
    if np.any(n < 1e-3):
        where = f" at frame {int(np.argmax(n < 1e-3))}" if len(n) > 1 else ""
        raise MarkerError(
            f"the ASIS line is (nearly) vertical or the two ASIS coincide{where}, so the pelvis "
            "frame is undefined: check the R_ASIS/L_ASIS mapping and the vertical axis"
        )
    x = x / n[:, None]
    y = np.cross(z, x)
    return np.stack([x, y, np.broadcast_to(z, x.shape)], axis=1)


def base_frame_from_pelvis(
    r_asis: ArrayLike, l_asis: ArrayLike, vertical: ArrayLike = (0.0, 0.0, 1.0)
) -> BaseFrame:
    """Base frame from the mean ASIS positions (T, 3) or (3,) and the lab's up direction."""
    r = np.atleast_2d(np.asarray(r_asis, dtype=float)).mean(axis=0)
    left = np.atleast_2d(np.asarray(l_asis, dtype=float)).mean(axis=0)
    rotation = _pelvis_rotations(r[None], left[None], vertical)[0]
    return BaseFrame(origin=(r + left) / 2.0, rotation=rotation)


_CHUNK = 1 << 16


def _all_branch_candidates(u2: NDArray[np.float64], f3: NDArray[np.float64]) -> NDArray:
    """The four (t4, t5, t6, t7) solutions of every frame: (T, 4, 4).

    ``u2`` (T, 3) is the unit upper-arm vector in frame [2], ``f3`` (T, 3) the unit forearm
    vector in frame [3] of the principal upper-arm branch (|t5| <= pi/2). The other upper-arm
    branch turns frame [3] by pi about its x axis, so its forearm vector is (f_x, -f_y, -f_z).
    Each upper-arm branch has two forearm solutions (t6, t7) and (pi - t6, t7 + pi).
    """
    t5 = np.arcsin(np.clip(-u2[:, 0], -1.0, 1.0))
    t4 = np.arctan2(u2[:, 1], -u2[:, 2])
    out = np.empty((len(u2), 4, 4))
    for b, (a4, a5, sign) in enumerate(((t4, t5, 1.0), (t4 + math.pi, math.pi - t5, -1.0))):
        t6 = np.arcsin(np.clip(-sign * f3[:, 2], -1.0, 1.0))
        t7 = np.arctan2(sign * f3[:, 1], f3[:, 0])
        for i, angles in enumerate(((a4, a5, t6, t7), (a4, a5, math.pi - t6, t7 + math.pi))):
            for j, angle in enumerate(angles):
                out[:, 2 * b + i, j] = angle
    return out


# Rotations of every frame are (3, 3, T) arrays, entries first: built, multiplied and applied
# entry by entry on contiguous (T,) rows (numpy's batched 3x3 products and stacks along a last
# axis of 3 take seconds for a million frames).


def _matrices(rows: list[list]) -> NDArray[np.float64]:
    """(3, 3, T) from three rows of three entries, each (T,) or a number."""
    n = next(len(e) for row in rows for e in row if np.ndim(e))
    out = np.empty((3, 3, n))
    for i, row in enumerate(rows):
        for j, entry in enumerate(row):
            out[i, j] = entry
    return out


def _matmul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Frame by frame ``a @ b`` of (3, 3, T) rotations."""
    return _matrices(
        [
            [a[i, 0] * b[0, k] + a[i, 1] * b[1, k] + a[i, 2] * b[2, k] for k in range(3)]
            for i in range(3)
        ]
    )


def _apply_transposed(r: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Frame by frame ``r.T @ v``: lab vectors (T, 3) in the frame of rotations (3, 3, T)."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return np.stack([r[0, i] * x + r[1, i] * y + r[2, i] * z for i in range(3)], axis=1)


def _rot01(t1: NDArray[np.float64], t2: NDArray[np.float64]) -> NDArray[np.float64]:
    s1, c1, s2, c2 = np.sin(t1), np.cos(t1), np.sin(t2), np.cos(t2)
    # R01 = Rx(t1) Ry(t2).
    return _matrices([[c2, 0.0, s2], [s1 * s2, c1, -s1 * c2], [-c1 * s2, s1, c1 * c2]])


def _rz(t: NDArray[np.float64]) -> NDArray[np.float64]:
    s, c = np.sin(t), np.cos(t)
    return _matrices([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _r23(t4: NDArray[np.float64], t5: NDArray[np.float64]) -> NDArray[np.float64]:
    s4, c4, s5, c5 = np.sin(t4), np.cos(t4), np.sin(t5), np.cos(t5)
    return _matrices([[-s5, 0.0, c5], [s4 * c5, c4, s4 * s5], [-c4 * c5, s4, -c4 * s5]])


#: Margins that keep the vectorised pass exact: it takes a frame's choice only when the best
#: candidate beats the others by more than this (in the squared-angle distance, rad^2) ...
_CHOICE_MARGIN = 1e-9
#: ... and every cosine it thresholds (gimbal hold, anchors) is farther than this from its
#: threshold, so rounding (NumPy's cosine against the math module's, an ulp apart) cannot
#: change a decision.
_THRESHOLD_MARGIN = 1e-9
#: Frames of the per-frame rule after a frame the vectorised pass could not take.
_SEQUENTIAL_RUN = 32
#: Block sizes of the vectorised pass: from the first after a fallback, doubling to the last.
_BLOCK_MIN, _BLOCK_MAX = 64, 1 << 16


def _wrap_array(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return (x + math.pi) % _TWO_PI - math.pi


class _BranchChooser:
    """Chooses each frame's branch among its four candidates and unwraps the angles in time.

    The rule (MODEL.md section 6) is sequential: a frame's choice depends on the chosen
    angles of the two frames before it and on the last well-determined t4 and t7. It is
    written once, frame by frame, in :meth:`sequential`. :meth:`run` gives the same angles
    faster: far from the singular postures the choice cannot change from frame to frame, so
    a block of frames is computed on the hypothesis that every frame keeps the previous
    frame's candidate, then each frame's choice is recomputed from those angles, all at once.
    The block is taken up to the first frame where the recomputed choice differs, is nearly
    a tie, or is near a threshold (gimbal hold, anchors); from there the per-frame rule runs
    for :data:`_SEQUENTIAL_RUN` frames. By induction over the frames taken, the result is the
    per-frame rule's to the bit: both write an unwrapped angle as the frame's value plus 2 pi
    times a whole number, in the same expression. (When the per-frame rule stepped by the
    wrapped difference instead, the two passes drifted an ulp apart, and a frame exactly on
    the gimbal-hold threshold after a block could then be held by one and not the other.)
    """

    def __init__(
        self,
        cands: NDArray[np.float64],
        fixed: NDArray[np.float64],
        uf: NDArray[np.float64],
        ref: list[float],
    ) -> None:
        self.cands, self.fixed, self.uf = cands, fixed, uf
        self.out = np.empty((len(cands), 7))
        self.prev: list[float] = ref
        self.before: list[float] = ref
        # Last values of t4 and t7 taken while the markers determined them well.
        self.anchor4, self.anchor7 = ref[3], ref[6]
        self.choice = 0  # the candidate the last frame took

    def sequential(self, start: int, stop: int) -> None:
        """The per-frame rule for frames ``start`` to ``stop - 1``, a chunk at a time (lists
        are fast to index but large)."""
        for t0 in range(start, stop, _CHUNK):
            t1 = min(stop, t0 + _CHUNK)
            self.out[t0:t1] = self._frames(
                t0, self.cands[t0:t1].tolist(), self.fixed[t0:t1].tolist()
            )

    def _frames(self, t0: int, cands: list, fixed: list) -> list[list[float]]:
        pi, two_pi, cos, floor = math.pi, _TWO_PI, math.cos, math.floor
        prev, before, anchor4, anchor7 = self.prev, self.before, self.anchor4, self.anchor7
        choice = self.choice
        rows: list[list[float]] = []
        for k in range(len(cands)):
            t = t0 + k
            # The guess the branches are compared with. t5 and t6 by constant velocity: where
            # the arm passes a singularity it tells "passes through" from "bounces back", which
            # the previous frame alone cannot. t4 and t7 from their anchors: inside a singular
            # zone their values are marker noise and must not steer the choice on the way out.
            if t >= 2:
                g5, g6 = 2.0 * prev[4] - before[4], 2.0 * prev[5] - before[5]
            else:
                g5, g6 = prev[4], prev[5]
            # Each angle counts as much as the markers determine it: t4 not at all when the
            # upper arm lies on its axis (cos t5 = 0), t7 not when the forearm lies on its
            # (cos t6 = 0).
            c5, c6 = cos(g5), cos(g6)
            w4, w7 = c5 * c5, c6 * c6
            best = cands[k][0]
            best_d = math.inf
            for i, cand in enumerate(cands[k]):
                d0 = (cand[0] - anchor4 + pi) % two_pi - pi
                d1 = (cand[1] - g5 + pi) % two_pi - pi
                d2 = (cand[2] - g6 + pi) % two_pi - pi
                d3 = (cand[3] - anchor7 + pi) % two_pi - pi
                d = w4 * d0 * d0 + d1 * d1 + d2 * d2 + w7 * d3 * d3
                if d < best_d - 1e-12:
                    best, best_d, choice = cand, d, i
            # Each angle the value of this frame's that lies within pi of the previous frame's,
            # as v - 2 pi K with K whole (as the vectorised pass writes it: the same bits).
            f1, f2, f3_ = fixed[k]
            b4, b5, b6, b7 = best
            p1, p2, p3, p4, p5, p6, p7 = prev
            cur = [
                f1 - two_pi * floor((f1 - p1 + pi) / two_pi),
                f2 - two_pi * floor((f2 - p2 + pi) / two_pi),
                f3_ - two_pi * floor((f3_ - p3 + pi) / two_pi),
                b4 - two_pi * floor((b4 - p4 + pi) / two_pi),
                b5 - two_pi * floor((b5 - p5 + pi) / two_pi),
                b6 - two_pi * floor((b6 - p6 + pi) / two_pi),
                b7 - two_pi * floor((b7 - p7 + pi) / two_pi),
            ]
            if abs(cos(cur[4])) < _GIMBAL_HOLD:
                # Gimbal lock: the upper arm lies on the t4 axis, t4 is marker noise. Hold it and
                # solve the forearm in the frame that gives (the elbow moves by ~l3 * 0.05 * dt4).
                cur[3] = anchor4
                f1_, f2_, f3__ = (np.array([v]) for v in fixed[k])
                r03 = _matmul(_r02(f1_, f2_, f3__), _r23(np.array([cur[3]]), np.array([cur[4]])))
                r03 = r03[:, :, 0]
                fx, fy, fz = (r03.T @ self.uf[t]).tolist()
                t6 = math.asin(max(-1.0, min(1.0, -fz)))
                t7 = math.atan2(fy, fx)
                pair = min(
                    ((t6, t7), (math.pi - t6, t7 + math.pi)),
                    key=lambda c: _wrap(c[0] - prev[5]) ** 2 + _wrap(c[1] - prev[6]) ** 2,
                )
                cur[5] = prev[5] + _wrap(pair[0] - prev[5])
                cur[6] = prev[6] + _wrap(pair[1] - prev[6])
            rows.append(cur)
            if abs(cos(cur[4])) > _WELL_DETERMINED:
                anchor4 = cur[3]
            if abs(cos(cur[5])) > _WELL_DETERMINED:
                anchor7 = cur[6]
            before, prev = prev, cur
        self.prev, self.before, self.anchor4, self.anchor7 = prev, before, anchor4, anchor7
        self.choice = choice
        return rows

    def run(self) -> NDArray[np.float64]:
        """All frames: vectorised blocks where they are exact, the per-frame rule elsewhere."""
        n = len(self.cands)
        t = min(n, 2)  # the first two frames have no velocity guess
        self.sequential(0, t)
        size = _BLOCK_MIN
        while t < n:
            stop = min(n, t + size)
            taken = self._block(t, stop)
            t += taken
            if t < stop:
                run_to = min(n, t + _SEQUENTIAL_RUN)
                self.sequential(t, run_to)
                t, size = run_to, _BLOCK_MIN
            else:
                size = min(2 * size, _BLOCK_MAX)
        return self.out

    def _block(self, start: int, stop: int) -> int:
        """Frames ``start`` to ``stop - 1`` on the hypothesis that each keeps the previous
        frame's candidate; returns how many of them (from ``start``) the per-frame rule would
        also give, and takes those into ``out`` and the state."""
        two_pi = _TWO_PI
        cands = self.cands[start:stop]  # (B, 4, 4)
        raw = np.concatenate([self.fixed[start:stop], cands[:, self.choice]], axis=1)  # (B, 7)
        prev, before = np.array(self.prev), np.array(self.before)
        # Unwrapped in time: cur = raw + 2 pi K with integer K, each frame's K the one that
        # brings it within pi of the frame before, as the per-frame rule finds it (the first
        # frame's by the very same expression, so that the two passes agree to the bit).
        k0 = -np.floor((raw[0] - prev + math.pi) / two_pi)
        steps = (np.diff(raw, axis=0) + math.pi) / two_pi
        jumps = np.floor(steps)
        turns = np.concatenate([k0[None], k0 - np.cumsum(jumps, axis=0)])
        cur = raw + two_pi * turns
        ambiguous = np.concatenate(
            [[False], np.any(np.abs(steps - np.round(steps)) < _THRESHOLD_MARGIN, axis=1)]
        )
        # The state each frame's choice is made from: the two frames before and the anchors.
        p = np.concatenate([prev[None], cur[:-1]])
        b = np.concatenate([before[None], prev[None], cur[:-2]])[: len(cur)]
        g5, g6 = 2.0 * p[:, 4] - b[:, 4], 2.0 * p[:, 5] - b[:, 5]
        cos5, cos6 = np.abs(np.cos(cur[:, 4])), np.abs(np.cos(cur[:, 5]))
        anchor4 = self._anchor(cur[:, 3], cos5 > _WELL_DETERMINED, self.anchor4)
        anchor7 = self._anchor(cur[:, 6], cos6 > _WELL_DETERMINED, self.anchor7)
        w4, w7 = np.cos(g5) ** 2, np.cos(g6) ** 2
        d0 = _wrap_array(cands[:, :, 0] - anchor4[:-1, None])
        d1 = _wrap_array(cands[:, :, 1] - g5[:, None])
        d2 = _wrap_array(cands[:, :, 2] - g6[:, None])
        d3 = _wrap_array(cands[:, :, 3] - anchor7[:-1, None])
        d = w4[:, None] * d0 * d0 + d1 * d1 + d2 * d2 + w7[:, None] * d3 * d3  # (B, 4)
        ranked = np.sort(d, axis=1)
        bad = (
            (np.argmin(d, axis=1) != self.choice)
            | (ranked[:, 1] - ranked[:, 0] <= _CHOICE_MARGIN)
            | (cos5 < _GIMBAL_HOLD + _THRESHOLD_MARGIN)
            | (np.abs(cos5 - _WELL_DETERMINED) < _THRESHOLD_MARGIN)
            | (np.abs(cos6 - _WELL_DETERMINED) < _THRESHOLD_MARGIN)
            | ambiguous
        )
        taken = int(np.argmax(bad)) if bad.any() else len(cur)
        if taken:
            self.out[start : start + taken] = cur[:taken]
            self.before = (cur[taken - 2] if taken >= 2 else prev).tolist()
            self.prev = cur[taken - 1].tolist()
            self.anchor4 = float(anchor4[taken])
            self.anchor7 = float(anchor7[taken])
        return taken

    @staticmethod
    def _anchor(
        values: NDArray[np.float64], determined: NDArray[np.bool_], incoming: float
    ) -> NDArray[np.float64]:
        """(B + 1,) the anchor each frame of a block is compared with, and the one after it:
        the last ``values`` where ``determined``, before the frame; ``incoming`` before any."""
        idx = np.where(determined, np.arange(len(values)), -1)
        last = np.concatenate([[-1], np.maximum.accumulate(idx)])
        return np.where(last >= 0, values[np.maximum(last, 0)], incoming)


_SEGMENT_NAMES = (
    "torso (L5/S1 to suprasternale)",
    "clavicle (suprasternale to acromion)",
    "upper arm (acromion to elbow)",
    "forearm (elbow to wrist)",
)


def _r02(t1: NDArray[np.float64], t2: NDArray[np.float64], t3: NDArray[np.float64]) -> NDArray:
    """(3, 3, T): frame [2] (after t1, t2, t3) in the base frame."""
    return _matmul(_rot01(t1, t2), _rz(t3))


def _geometry(units: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
    """From unit segment vectors (T, 4, 3) (torso, clavicle, upper arm, forearm): the branch
    candidates (T, 4, 4) of :func:`_all_branch_candidates`, t1..t3 (T, 3) and the angle
    between torso and clavicle (T,), rad."""
    ut, uc, uu, uf = units[:, 0], units[:, 1], units[:, 2], units[:, 3]
    t2 = np.arcsin(np.clip(ut[:, 0], -1.0, 1.0))
    t1 = np.arctan2(-ut[:, 1], ut[:, 2])
    c1 = _apply_transposed(_rot01(t1, t2), uc)  # clavicle in frame [1]
    t3 = np.arctan2(c1[:, 1], c1[:, 0])
    torso_clavicle = np.arccos(np.clip(np.sum(ut * uc, axis=1), -1.0, 1.0))
    r02 = _r02(t1, t2, t3)
    u2 = _apply_transposed(r02, uu)
    t5p = np.arcsin(np.clip(-u2[:, 0], -1.0, 1.0))
    t4p = np.arctan2(u2[:, 1], -u2[:, 2])
    f3 = _apply_transposed(_matmul(r02, _r23(t4p, t5p)), uf)
    return _all_branch_candidates(u2, f3), np.stack([t1, t2, t3], axis=1), torso_clavicle


def angles_from_joints(
    joints: ArrayLike, start: ArrayLike | None = None, *, sequential: bool = False
) -> tuple[NDArray[np.float64], Linkage]:
    """Angles (T, 7) rad and the mean linkage from joint centres (T, 5, 3) in the base frame.

    ``start`` (7,) is the posture the first frame's branch is chosen against (default zeros).
    ``sequential=True`` chooses every frame's branch with the per-frame rule alone (the
    reference the default, mostly vectorised, pass is tested against; the same angles to the
    bit, slower: about 10 us a frame).
    """
    p = np.asarray(joints, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (5, 3):
        raise MarkerError(f"joint centres must have shape (T, 5, 3), got {p.shape}")
    n = len(p)
    # Segment lengths (4, T): torso, clavicle, upper arm, forearm.
    lengths = np.empty((4, n))
    for a in range(0, n, _CHUNK):
        lengths[:, a : a + _CHUNK] = np.linalg.norm(np.diff(p[a : a + _CHUNK], axis=1), axis=2).T
    for name, row in zip(_SEGMENT_NAMES, lengths):
        if np.any(row < 1e-6):
            frame = int(np.argmax(row < 1e-6))
            raise MarkerError(
                f"the {name} has zero length at frame {frame}: two landmarks coincide"
            )
    # The geometry a chunk of frames at a time: its temporaries stay small (and in cache).
    cands = np.empty((n, 4, 4))
    fixed = np.empty((n, 3))
    uf = np.empty((n, 3))
    torso_clavicle = np.empty(n)
    for a in range(0, n, _CHUNK):
        units = np.diff(p[a : a + _CHUNK], axis=1) / lengths[:, a : a + _CHUNK].T[:, :, None]
        cands[a : a + _CHUNK], fixed[a : a + _CHUNK], torso_clavicle[a : a + _CHUNK] = _geometry(
            units
        )
        uf[a : a + _CHUNK] = units[:, 3]
    alpha = float(np.mean(torso_clavicle))
    ref = [0.0] * 7 if start is None else [float(v) for v in np.asarray(start, dtype=float)]
    chooser = _BranchChooser(cands, fixed, uf, ref)
    if sequential:
        chooser.sequential(0, n)
    out = chooser.out if sequential else chooser.run()
    l1, l2, l3, l4 = (float(np.mean(row)) for row in lengths)
    return out, Linkage(l1, l2, l3, l4, alpha=alpha)


def angles_from_landmarks(
    landmarks: Mapping[str, ArrayLike],
    vertical: ArrayLike = (0.0, 0.0, 1.0),
    start: ArrayLike | None = None,
    pelvis: str = "auto",
) -> MeasuredReach:
    """The seven angles and the trial's linkage from lab-frame landmarks (each (T, 3), m).

    ``pelvis='trial'``: one base frame from the mean ASIS positions (the model's assumption of a
    still, seated pelvis). ``'frame'``: a base frame per frame, so the angles are relative to the
    moving pelvis (standing or walking trials). ``'auto'`` (default): per trial unless the pelvis
    moves more than :data:`PELVIS_MOTION_WARN_M`, per frame then; a warning says which.
    """
    if pelvis not in ("auto", "trial", "frame"):
        raise MarkerError(f"pelvis={pelvis!r}: use auto, trial or frame")
    missing = [name for name in LANDMARKS if name not in landmarks]
    if missing:
        raise MarkerError(
            f"missing landmark(s) {', '.join(missing)}; the trial has {', '.join(sorted(landmarks))}"
        )
    arrays = {k: np.asarray(landmarks[k], dtype=float) for k in LANDMARKS}
    n = len(arrays["R_WRIST"])
    for name, arr in arrays.items():
        if arr.shape != (n, 3):
            raise MarkerError(f"landmark {name} has shape {arr.shape}, expected ({n}, 3)")
        bad = int(np.sum(~np.all(np.isfinite(arr), axis=1)))
        if bad:
            raise MarkerError(
                f"landmark {name} is missing in {bad} of {n} frames; fill or cut the gaps first"
            )
    if n < 1:
        raise MarkerError("the trial has no frames")
    frame = base_frame_from_pelvis(arrays["R_ASIS"], arrays["L_ASIS"], vertical)
    warnings = []
    mid = (arrays["R_ASIS"] + arrays["L_ASIS"]) / 2.0
    motion = float(np.max(np.linalg.norm(mid - frame.origin, axis=1)))
    mode = pelvis
    if pelvis == "auto":
        mode = "frame" if motion > PELVIS_MOTION_WARN_M else "trial"
    if motion > PELVIS_MOTION_WARN_M:
        how = (
            "so each frame gets its own pelvis frame (angles relative to the moving pelvis)"
            if mode == "frame"
            else "but one base frame per trial is used, as asked"
        )
        warnings.append(
            f"the pelvis (ASIS midpoint) moves up to {motion * 100:.1f} cm from its mean; the model "
            f"assumes a still pelvis, {how}"
        )
    order = ("SUPRASTERNALE", "R_ACROMION", "R_ELBOW", "R_WRIST")
    if mode == "trial":
        joints = np.stack([frame.to_base(mid)] + [frame.to_base(arrays[k]) for k in order], axis=1)
    else:
        # One base frame per frame, origin the frame's ASIS midpoint: all frames at once.
        rot = _pelvis_rotations(arrays["R_ASIS"], arrays["L_ASIS"], vertical)
        joints = np.zeros((n, 5, 3))
        for j, k in enumerate(order, start=1):
            joints[:, j] = np.einsum("tij,tj->ti", rot, arrays[k] - mid)
    # L5/S1 is the base origin by definition; measure from it.
    joints[:, 0] = 0.0
    theta, linkage = angles_from_joints(joints, start)
    return MeasuredReach(theta, linkage, joints[:, 4].copy(), joints, frame, tuple(warnings), mode)
