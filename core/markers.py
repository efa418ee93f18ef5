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


def base_frame_from_pelvis(
    r_asis: ArrayLike, l_asis: ArrayLike, vertical: ArrayLike = (0.0, 0.0, 1.0)
) -> BaseFrame:
    """Base frame from the mean ASIS positions (T, 3) or (3,) and the lab's up direction."""
    r = np.atleast_2d(np.asarray(r_asis, dtype=float)).mean(axis=0)
    left = np.atleast_2d(np.asarray(l_asis, dtype=float)).mean(axis=0)
    z = np.asarray(vertical, dtype=float)
    z = z / np.linalg.norm(z)
    x = r - left
    x = x - np.dot(x, z) * z
    n = np.linalg.norm(x)
    if n < 1e-3:
        raise MarkerError(
            "the ASIS line is (nearly) vertical or the two ASIS coincide, so the pelvis frame is "
            "undefined: check the R_ASIS/L_ASIS mapping and the vertical axis"
        )
    x = x / n
    y = np.cross(z, x)
    return BaseFrame(origin=(r + left) / 2.0, rotation=np.stack([x, y, z]))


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
        out[:, 2 * b] = np.stack([a4, a5, t6, t7], axis=1)
        out[:, 2 * b + 1] = np.stack([a4, a5, math.pi - t6, t7 + math.pi], axis=1)
    return out


def _rot01(t1: NDArray[np.float64], t2: NDArray[np.float64]) -> NDArray[np.float64]:
    s1, c1, s2, c2 = np.sin(t1), np.cos(t1), np.sin(t2), np.cos(t2)
    z = np.zeros_like(t1)
    # Rows of R01 = Rx(t1) Ry(t2), shape (T, 3, 3).
    return np.stack(
        [
            np.stack([c2, z, s2], -1),
            np.stack([s1 * s2, c1, -s1 * c2], -1),
            np.stack([-c1 * s2, s1, c1 * c2], -1),
        ],
        axis=1,
    )


def _rz(t: NDArray[np.float64]) -> NDArray[np.float64]:
    s, c, z, o = np.sin(t), np.cos(t), np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], 1)


def _r23(t4: NDArray[np.float64], t5: NDArray[np.float64]) -> NDArray[np.float64]:
    s4, c4, s5, c5 = np.sin(t4), np.cos(t4), np.sin(t5), np.cos(t5)
    z = np.zeros_like(t4)
    return np.stack(
        [
            np.stack([-s5, z, c5], -1),
            np.stack([s4 * c5, c4, s4 * s5], -1),
            np.stack([-c4 * c5, s4, -c4 * s5], -1),
        ],
        axis=1,
    )


def _unit(v: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-6):
        frame = int(np.argmax(n[:, 0] < 1e-6))
        raise MarkerError(f"the {name} has zero length at frame {frame}: two landmarks coincide")
    return v / n


def angles_from_joints(
    joints: ArrayLike, start: ArrayLike | None = None
) -> tuple[NDArray[np.float64], Linkage]:
    """Angles (T, 7) rad and the mean linkage from joint centres (T, 5, 3) in the base frame.

    ``start`` (7,) is the posture the first frame's branch is chosen against (default zeros).
    """
    p = np.asarray(joints, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (5, 3):
        raise MarkerError(f"joint centres must have shape (T, 5, 3), got {p.shape}")
    torso = p[:, 1] - p[:, 0]
    clav = p[:, 2] - p[:, 1]
    upper = p[:, 3] - p[:, 2]
    fore = p[:, 4] - p[:, 3]
    ut = _unit(torso, "torso (L5/S1 to suprasternale)")
    uc = _unit(clav, "clavicle (suprasternale to acromion)")
    uu = _unit(upper, "upper arm (acromion to elbow)")
    uf = _unit(fore, "forearm (elbow to wrist)")
    t2 = np.arcsin(np.clip(ut[:, 0], -1.0, 1.0))
    t1 = np.arctan2(-ut[:, 1], ut[:, 2])
    r01 = _rot01(t1, t2)
    c1 = np.einsum("tji,tj->ti", r01, uc)  # clavicle in frame [1]
    t3 = np.arctan2(c1[:, 1], c1[:, 0])
    alpha = float(np.mean(np.arccos(np.clip(np.sum(ut * uc, axis=1), -1.0, 1.0))))
    r02 = r01 @ _rz(t3)
    u2 = np.einsum("tji,tj->ti", r02, uu)
    t5p = np.arcsin(np.clip(-u2[:, 0], -1.0, 1.0))
    t4p = np.arctan2(u2[:, 1], -u2[:, 2])
    r03 = r02 @ _r23(t4p, t5p)
    f3 = np.einsum("tji,tj->ti", r03, uf)

    ref = [0.0] * 7 if start is None else [float(v) for v in np.asarray(start, dtype=float)]
    prev = before = ref
    # Last values of t4 and t7 taken while the markers determined them well.
    anchor4, anchor7 = ref[3], ref[6]
    # The four branch candidates of every frame at once (_all_branch_candidates), as lists:
    # the loop below only chooses among them, frame by frame.
    all_cands = _all_branch_candidates(u2, f3)
    all_fixed = np.stack([t1, t2, t3], axis=1)
    pi, two_pi, cos = math.pi, _TWO_PI, math.cos
    rows: list[list[float]] = []
    cands: list[list[list[float]]] = []
    fixed: list[list[float]] = []
    for t in range(len(p)):
        if t % _CHUNK == 0:  # Python lists are fast to index but large: a chunk at a time
            cands = all_cands[t : t + _CHUNK].tolist()
            fixed = all_fixed[t : t + _CHUNK].tolist()
        k = t % _CHUNK
        # The guess the branches are compared with. t5 and t6 by constant velocity: where the
        # arm passes a singularity it tells "passes through" from "bounces back", which the
        # previous frame alone cannot. t4 and t7 from their anchors: inside a singular zone
        # their values are marker noise and must not steer the choice on the way out.
        if t >= 2:
            g5, g6 = 2.0 * prev[4] - before[4], 2.0 * prev[5] - before[5]
        else:
            g5, g6 = prev[4], prev[5]
        # Each angle counts as much as the markers determine it: t4 not at all when the upper
        # arm lies on its axis (cos t5 = 0), t7 not when the forearm lies on its (cos t6 = 0).
        c5, c6 = cos(g5), cos(g6)
        w4, w7 = c5 * c5, c6 * c6
        best = cands[k][0]
        best_d = math.inf
        for cand in cands[k]:
            d0 = (cand[0] - anchor4 + pi) % two_pi - pi
            d1 = (cand[1] - g5 + pi) % two_pi - pi
            d2 = (cand[2] - g6 + pi) % two_pi - pi
            d3 = (cand[3] - anchor7 + pi) % two_pi - pi
            d = w4 * d0 * d0 + d1 * d1 + d2 * d2 + w7 * d3 * d3
            if d < best_d - 1e-12:
                best, best_d = cand, d
        f1, f2, f3_ = fixed[k]
        b4, b5, b6, b7 = best
        p1, p2, p3, p4, p5, p6, p7 = prev
        cur = [
            p1 + (f1 - p1 + pi) % two_pi - pi,
            p2 + (f2 - p2 + pi) % two_pi - pi,
            p3 + (f3_ - p3 + pi) % two_pi - pi,
            p4 + (b4 - p4 + pi) % two_pi - pi,
            p5 + (b5 - p5 + pi) % two_pi - pi,
            p6 + (b6 - p6 + pi) % two_pi - pi,
            p7 + (b7 - p7 + pi) % two_pi - pi,
        ]
        if abs(cos(cur[4])) < _GIMBAL_HOLD:
            # Gimbal lock: the upper arm lies on the t4 axis, t4 is marker noise. Hold it and
            # solve the forearm in the frame that gives (the elbow moves by ~l3 * 0.05 * dt4).
            cur[3] = anchor4
            r03 = r02[t] @ _r23(np.array([cur[3]]), np.array([cur[4]]))[0]
            fx, fy, fz = (r03.T @ uf[t]).tolist()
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
    out = np.array(rows, dtype=float).reshape(len(p), 7)
    l1, l2, l3, l4 = (float(np.mean(np.linalg.norm(v, axis=1))) for v in (torso, clav, upper, fore))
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
        rows = []
        for t in range(n):
            ft = base_frame_from_pelvis(arrays["R_ASIS"][t], arrays["L_ASIS"][t], vertical)
            rows.append(np.stack([ft.to_base(mid[t])] + [ft.to_base(arrays[k][t]) for k in order]))
        joints = np.stack(rows)
    # L5/S1 is the base origin by definition; measure from it.
    joints[:, 0] = 0.0
    theta, linkage = angles_from_joints(joints, start)
    return MeasuredReach(theta, linkage, joints[:, 4].copy(), joints, frame, tuple(warnings), mode)
