"""Forward kinematics, the analytic wrist Jacobian and the weighted pseudoinverse step.

Conventions (MODEL.md sections 1-3). Base frame [0]: origin L5/S1, X0 subject's right, Y0
anterior, Z0 up. The rotation parts of the paper's Appendix A factor as

    R01 = Rx(t1) Ry(t2),  R12 = Rz(t3),  R23 = Rx(t4) Ry(t5 + pi/2),  R34 = Rz(t7) Ry(t6)

and each frame's origin sits at the distal end of its link (the corrected translations):

    suprasternale  p1 = R01 (0, 0, l1)
    acromion       p2 = p1 + R02 (l2 sin(alpha), 0, l2 cos(alpha))
    elbow          p3 = p2 + R03 (l3, 0, 0)
    wrist          p4 = p3 + R04 (l4, 0, 0)

Column j of the wrist Jacobian is ``axis_j x (p4 - centre_j)`` with the joint axes in [0]:
t1 about X0, t2 about Rx(t1) Y, t3 about R01 Z (centre p1), t4 about R02 X and t5 about
R02 Rx(t4) Y = R03 Y (centre p2), t7 about R03 Z and t6 about R03 Rz(t7) Y (centre p3).

Angles are radians, positions metres. Arrays of postures have shape (T, 7).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .linkage import Linkage

JOINT_NAMES = ("L5S1", "SUPRASTERNALE", "ACROMION", "ELBOW", "WRIST")
#: The paper's names for the seven angles (Table 1). Signs follow the right-hand rule about the
#: base-frame axes, not clinical conventions: positive t1 leans the torso backwards.
ANGLE_NAMES = (
    "torso flexion",
    "torso lateral bending",
    "torso twisting (clavicle rotation)",
    "shoulder extension",
    "shoulder abduction",
    "humeral rotation",
    "elbow flexion",
)
#: Segment owning each angle, for the four-parameter scenario (eq. 14).
SEGMENT_OF_ANGLE = (0, 0, 1, 2, 2, 3, 3)
SEGMENT_NAMES = ("torso", "clavicle", "upper arm", "forearm")


def _as_postures(theta: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    arr = np.asarray(theta, dtype=float)
    if arr.shape[-1:] != (7,) or arr.ndim not in (1, 2):
        raise ValueError(f"theta must have shape (7,) or (T, 7), got {arr.shape}")
    return np.atleast_2d(arr), arr.ndim == 1


def _frames(linkage: Linkage, th: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Joint positions and the world axes needed by the Jacobian, each of shape (T, 3)."""
    s = np.sin(th)
    c = np.cos(th)
    s1, s2, s3, s4, s5, s6, s7 = s.T
    c1, c2, c3, c4, c5, c6, c7 = c.T
    zero = np.zeros_like(s1)
    # Columns of R01 = Rx(t1) Ry(t2).
    r01x = np.stack([c2, s1 * s2, -c1 * s2], axis=-1)
    r01y = np.stack([zero, c1, s1], axis=-1)
    r01z = np.stack([s2, -s1 * c2, c1 * c2], axis=-1)
    # Columns of R02 = R01 Rz(t3).
    r02x = c3[:, None] * r01x + s3[:, None] * r01y
    r02y = -s3[:, None] * r01x + c3[:, None] * r01y
    r02z = r01z
    # Columns of R03 = R02 R23, R23 columns (-s5, s4 c5, -c4 c5), (0, c4, s4), (c5, s4 s5, -c4 s5).
    r03x = -s5[:, None] * r02x + (s4 * c5)[:, None] * r02y - (c4 * c5)[:, None] * r02z
    r03y = c4[:, None] * r02y + s4[:, None] * r02z
    r03z = c5[:, None] * r02x + (s4 * s5)[:, None] * r02y - (c4 * s5)[:, None] * r02z
    # Forearm direction R04 e1 = R03 (c6 c7, c6 s7, -s6).
    fore = (c6 * c7)[:, None] * r03x + (c6 * s7)[:, None] * r03y - s6[:, None] * r03z
    sa, ca = math.sin(linkage.alpha), math.cos(linkage.alpha)
    p0 = np.zeros_like(r01x)
    p1 = linkage.l1 * r01z
    p2 = p1 + linkage.l2 * (sa * r02x + ca * r02z)
    p3 = p2 + linkage.l3 * r03x
    p4 = p3 + linkage.l4 * fore
    return {
        "p0": p0, "p1": p1, "p2": p2, "p3": p3, "p4": p4,
        "a1": np.broadcast_to(np.array([1.0, 0.0, 0.0]), p0.shape), "a2": r01y,
        "a3": r01z, "a4": r02x, "a5": r03y,
        "a6": -s7[:, None] * r03x + c7[:, None] * r03y, "a7": r03z,
    }  # fmt: skip


def _rx(t: NDArray[np.float64]) -> NDArray[np.float64]:
    s, c, z, o = np.sin(t), np.cos(t), np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], 1)


def _ry(t: NDArray[np.float64]) -> NDArray[np.float64]:
    s, c, z, o = np.sin(t), np.cos(t), np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], 1)


def _rz(t: NDArray[np.float64]) -> NDArray[np.float64]:
    s, c, z, o = np.sin(t), np.cos(t), np.zeros_like(t), np.ones_like(t)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], 1)


def link_frames(theta: ArrayLike) -> NDArray[np.float64]:
    """The link frames R01, R02, R03, R04 in the base frame: (T, 4, 3, 3) for ``theta`` (T, 7).

    The factorisation :func:`_frames` uses: R01 = Rx(t1) Ry(t2), R12 = Rz(t3),
    R23 = Rx(t4) Ry(t5 + pi/2), R34 = Rz(t7) Ry(t6). Each frame's x (upper arm, forearm) or z
    (torso) runs along its link."""
    th = np.atleast_2d(np.asarray(theta, dtype=float))
    if th.shape[1:] != (7,):
        raise ValueError(f"theta must have shape (T, 7), got {th.shape}")
    t1, t2, t3, t4, t5, t6, t7 = th.T
    r01 = _rx(t1) @ _ry(t2)
    r02 = r01 @ _rz(t3)
    r03 = r02 @ _rx(t4) @ _ry(t5 + math.pi / 2.0)
    r04 = r03 @ _rz(t7) @ _ry(t6)
    return np.stack([r01, r02, r03, r04], axis=1)


def forward_kinematics(linkage: Linkage, theta: ArrayLike) -> NDArray[np.float64]:
    """Joint positions in the base frame, metres.

    ``theta`` (7,) gives shape (5, 3); ``theta`` (T, 7) gives (T, 5, 3). Joints in the order of
    :data:`JOINT_NAMES`: L5/S1, suprasternale, acromion, elbow, wrist.
    """
    th, single = _as_postures(theta)
    f = _frames(linkage, th)
    out = np.stack([f["p0"], f["p1"], f["p2"], f["p3"], f["p4"]], axis=1)
    return out[0] if single else out


def wrist_position(linkage: Linkage, theta: ArrayLike) -> NDArray[np.float64]:
    """Wrist (hand) position ``r`` in the base frame, shape (3,) or (T, 3), metres."""
    return forward_kinematics(linkage, theta)[..., 4, :]


def wrist_jacobian(linkage: Linkage, theta: ArrayLike) -> NDArray[np.float64]:
    """Analytic Jacobian ``J = dr/dtheta`` of the wrist, shape (3, 7) or (T, 3, 7), m/rad."""
    th, single = _as_postures(theta)
    f = _frames(linkage, th)
    r = f["p4"]
    centres = ("p0", "p0", "p1", "p2", "p2", "p3", "p3")
    cols = [np.cross(f[f"a{j + 1}"], r - f[centres[j]]) for j in range(7)]
    jac = np.stack(cols, axis=-1)
    return jac[0] if single else jac


def weighted_pseudoinverse_step(
    jacobian: ArrayLike,
    weights: ArrayLike,
    dr: ArrayLike,
    damping: float = 0.0,
    null_vector: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Joint increment ``dTheta`` for a hand increment ``dr`` (eqs 5 and 6).

    ``dTheta = Wo^-1 [J Wo^-1]^# dr`` with ``Wo = diag(weights)``; equivalently
    ``W^-1 J^T (J W^-1 J^T + damping^2 I)^-1 dr`` with ``W = Wo^T Wo``. ``damping`` (metres) is
    the damped-least-squares term that keeps the step bounded at the straight-arm singularity;
    0 gives the paper's exact form. ``null_vector`` (7,) adds eq. 6's null-space term
    ``Wo^-1 (I - [J Wo^-1]^# J Wo^-1) V``, which changes the posture without moving the hand.

    Shapes: ``jacobian`` (3, 7), ``weights`` (7,) positive, ``dr`` (3,) metres; returns (7,) rad.
    """
    J = np.asarray(jacobian, dtype=float)
    w = np.asarray(weights, dtype=float)
    if J.shape != (3, 7) or w.shape != (7,):
        raise ValueError(f"need jacobian (3, 7) and weights (7,), got {J.shape} and {w.shape}")
    if not np.all(w > 0):
        raise ValueError(f"weights must be positive, got {w.tolist()}")
    winv = 1.0 / w
    Jw = J * winv  # J Wo^-1
    if damping > 0.0:
        A = Jw @ Jw.T + damping**2 * np.eye(3)
        pinv = Jw.T @ np.linalg.inv(A)
    else:
        pinv = np.linalg.pinv(Jw)
    step = winv * (pinv @ np.asarray(dr, dtype=float))
    if null_vector is not None:
        V = np.asarray(null_vector, dtype=float)
        step = step + winv * ((np.eye(7) - pinv @ Jw) @ V)
    return step


def wrist_and_jacobian_scalar(
    th: Sequence[Any],
    l1: float,
    l2s: float,
    l2c: float,
    l3: float,
    l4: float,
    sin=math.sin,
    cos=math.cos,
) -> tuple[float, ...]:
    """The wrist position and Jacobian at one posture, in plain floats (hot loop kernel).

    ``l2s = l2 sin(alpha)``, ``l2c = l2 cos(alpha)``. Returns 24 floats: ``x, y, z`` then the
    Jacobian row-major is *not* used; instead the 21 entries column by column
    (``J[0, 0], J[1, 0], J[2, 0], J[0, 1], ...``). Scalar code beats numpy here because every
    array is 3x7 and numpy's per-call overhead dominates (see ``bench/``). With ``sin=np.sin,
    cos=np.cos`` and each angle an array (N,), the same code gives N postures at once.
    """
    t1, t2, t3, t4, t5, t6, t7 = th
    s1 = sin(t1)
    c1 = cos(t1)
    s2 = sin(t2)
    c2 = cos(t2)
    s3 = sin(t3)
    c3 = cos(t3)
    s4 = sin(t4)
    c4 = cos(t4)
    s5 = sin(t5)
    c5 = cos(t5)
    s6 = sin(t6)
    c6 = cos(t6)
    s7 = sin(t7)
    c7 = cos(t7)
    # R01 columns: x = (c2, s1 s2, -c1 s2), y = (0, c1, s1), z = (s2, -s1 c2, c1 c2).
    ax = c2
    ay = s1 * s2
    az = -c1 * s2
    zx = s2
    zy = -s1 * c2
    zz = c1 * c2
    # R02 columns (x2, y2; z2 = z).
    x2x = c3 * ax
    x2y = c3 * ay + s3 * c1
    x2z = c3 * az + s3 * s1
    y2x = -s3 * ax
    y2y = -s3 * ay + c3 * c1
    y2z = -s3 * az + c3 * s1
    # R03 columns.
    k1 = s4 * c5
    k2 = c4 * c5
    k3 = s4 * s5
    k4 = c4 * s5
    x3x = -s5 * x2x + k1 * y2x - k2 * zx
    x3y = -s5 * x2y + k1 * y2y - k2 * zy
    x3z = -s5 * x2z + k1 * y2z - k2 * zz
    y3x = c4 * y2x + s4 * zx
    y3y = c4 * y2y + s4 * zy
    y3z = c4 * y2z + s4 * zz
    z3x = c5 * x2x + k3 * y2x - k4 * zx
    z3y = c5 * x2y + k3 * y2y - k4 * zy
    z3z = c5 * x2z + k3 * y2z - k4 * zz
    # Joint positions.
    p1x = l1 * zx
    p1y = l1 * zy
    p1z = l1 * zz
    p2x = p1x + l2s * x2x + l2c * zx
    p2y = p1y + l2s * x2y + l2c * zy
    p2z = p1z + l2s * x2z + l2c * zz
    p3x = p2x + l3 * x3x
    p3y = p2y + l3 * x3y
    p3z = p2z + l3 * x3z
    m1 = l4 * c6 * c7
    m2 = l4 * c6 * s7
    m3 = l4 * s6
    rx = p3x + m1 * x3x + m2 * y3x - m3 * z3x
    ry = p3y + m1 * x3y + m2 * y3y - m3 * z3y
    rz = p3z + m1 * x3z + m2 * y3z - m3 * z3z
    # Lever arms from the joint centres.
    u1x = rx - p1x
    u1y = ry - p1y
    u1z = rz - p1z
    u2x = rx - p2x
    u2y = ry - p2y
    u2z = rz - p2z
    u3x = rx - p3x
    u3y = ry - p3y
    u3z = rz - p3z
    a6x = -s7 * x3x + c7 * y3x
    a6y = -s7 * x3y + c7 * y3y
    a6z = -s7 * x3z + c7 * y3z
    return (
        rx, ry, rz,
        0.0, -rz, ry,                                   # t1: X0 x r
        c1 * rz - s1 * ry, s1 * rx, -c1 * rx,           # t2: (0, c1, s1) x r
        zy * u1z - zz * u1y, zz * u1x - zx * u1z, zx * u1y - zy * u1x,
        x2y * u2z - x2z * u2y, x2z * u2x - x2x * u2z, x2x * u2y - x2y * u2x,
        y3y * u2z - y3z * u2y, y3z * u2x - y3x * u2z, y3x * u2y - y3y * u2x,
        a6y * u3z - a6z * u3y, a6z * u3x - a6x * u3z, a6x * u3y - a6y * u3x,
        z3y * u3z - z3z * u3y, z3z * u3x - z3x * u3z, z3x * u3y - z3y * u3x,
    )  # fmt: skip


def step_scalar(
    jr: tuple[float, ...],
    q: tuple[float, ...] | list[float],
    dx: float,
    dy: float,
    dz: float,
    lam2: float,
) -> tuple[float, ...]:
    """``W^-1 J^T (J W^-1 J^T + lam2 I)^-1 dr`` in plain floats.

    ``jr`` is the output of :func:`wrist_and_jacobian_scalar`, ``q = 1 / weights**2`` (7 floats).
    Returns the 7 angle increments; raises ``ZeroDivisionError`` if ``J W^-1 J^T`` is exactly
    singular (never for ``lam2 > 0``).
    """
    (_, _, _, _, j1, j2, j3, j4, j5, j6, j7, j8, j9, j10, j11, j12, j13, j14, j15, j16, j17, j18,
     j19, j20) = jr  # fmt: skip
    q0, q1, q2, q3, q4, q5, q6 = q
    # g_i = q_i J_i; the first column is (0, j1, j2) (the t1 axis is X0).
    g1 = q0 * j1
    g2 = q0 * j2
    g3 = q1 * j3
    g4 = q1 * j4
    g5 = q1 * j5
    g6 = q2 * j6
    g7 = q2 * j7
    g8 = q2 * j8
    g9 = q3 * j9
    g10 = q3 * j10
    g11 = q3 * j11
    g12 = q4 * j12
    g13 = q4 * j13
    g14 = q4 * j14
    g15 = q5 * j15
    g16 = q5 * j16
    g17 = q5 * j17
    g18 = q6 * j18
    g19 = q6 * j19
    g20 = q6 * j20
    # A = J W^-1 J^T + lam2 I = [[a b c] [b d e] [c e f]].
    a = g3 * j3 + g6 * j6 + g9 * j9 + g12 * j12 + g15 * j15 + g18 * j18 + lam2
    b = g3 * j4 + g6 * j7 + g9 * j10 + g12 * j13 + g15 * j16 + g18 * j19
    c = g3 * j5 + g6 * j8 + g9 * j11 + g12 * j14 + g15 * j17 + g18 * j20
    d = g1 * j1 + g4 * j4 + g7 * j7 + g10 * j10 + g13 * j13 + g16 * j16 + g19 * j19 + lam2
    e = g1 * j2 + g4 * j5 + g7 * j8 + g10 * j11 + g13 * j14 + g16 * j17 + g19 * j20
    f = g2 * j2 + g5 * j5 + g8 * j8 + g11 * j11 + g14 * j14 + g17 * j17 + g20 * j20 + lam2
    # Solve A y = dr by the adjugate.
    A00 = d * f - e * e
    A01 = c * e - b * f
    A02 = b * e - c * d
    A11 = a * f - c * c
    A12 = b * c - a * e
    A22 = a * d - b * b
    inv_det = 1.0 / (a * A00 + b * A01 + c * A02)
    yx = (A00 * dx + A01 * dy + A02 * dz) * inv_det
    yy = (A01 * dx + A11 * dy + A12 * dz) * inv_det
    yz = (A02 * dx + A12 * dy + A22 * dz) * inv_det
    return (
        g1 * yy + g2 * yz,
        g3 * yx + g4 * yy + g5 * yz,
        g6 * yx + g7 * yy + g8 * yz,
        g9 * yx + g10 * yy + g11 * yz,
        g12 * yx + g13 * yy + g14 * yz,
        g15 * yx + g16 * yy + g17 * yz,
        g18 * yx + g19 * yy + g20 * yz,
    )


#: Damping (m) of the one step where ``J W^-1 J^T`` is exactly singular.
FALLBACK_DAMPING = 1e-6


def safe_step(
    jr: tuple[float, ...],
    q: tuple[float, ...] | list[float],
    dx: float,
    dy: float,
    dz: float,
    lam2: float,
) -> tuple[float, ...]:
    """:func:`step_scalar`, damped by :data:`FALLBACK_DAMPING` on the rare exactly singular
    step (the straight arm with nothing else free): the one place this fallback lives."""
    try:
        return step_scalar(jr, q, dx, dy, dz, lam2)
    except ZeroDivisionError:
        return step_scalar(jr, q, dx, dy, dz, lam2 + FALLBACK_DAMPING**2)
