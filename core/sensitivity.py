"""The open-loop recursion for many weight sets at once, and its exact derivatives.

The paper's recursion (eq. 10, MODEL.md section 4) is ``Theta_t = Theta_{t-1} + f(Theta_{t-1},
q)`` with the weighted-pseudoinverse step ``f = Q J^T (J Q J^T)^-1 dr_t``, ``Q = diag(q)``,
``q_i = 1 / w_i^2``. A fit moves the log-weights ``z_i = log w_i``; this module gives

* :func:`open_loop_batch`: the recursion for N weight sets side by side, (N, T, 7); numpy's
  per-call cost is shared by all N, so screening a hundred candidates costs about as much as
  a dozen single evaluations;
* :func:`open_loop_sensitivity`: the forward sensitivities ``S_t = dTheta_t / dz`` (T, 7, 7)
  along one predicted trajectory, exact (not finite differences). Differentiating the step,

      S_t = S_{t-1} + (df/dTheta) S_{t-1} + df/dz,

  with, for ``y = A^-1 dr``, ``A = J Q J^T``, ``c = J^T y`` and ``f = Q c``:

      df/dq_i = e_i c_i - Q J^T A^-1 J_i c_i,        dq_i/dz_i = -2 q_i,
      df/dTheta_k = Q dJ_k^T y - Q J^T A^-1 (dJ_k f + J Q dJ_k^T y),

  and, the linkage being a serial chain of revolute joints (in the order t1, t2, t3, t4, t5,
  t7, t6: R34 = Rz(t7) Ry(t6)), column i of ``dJ/dTheta_k`` is ``a_k x J_i`` when joint k is
  proximal to joint i and ``a_i x J_k`` otherwise (``a`` the joint axes in the base frame).

Both take the path increments ``dr_t`` (T - 1, 3), m. A held angle (``q_i = 0``) has zero
sensitivity to its own weight. ``lam2`` is the squared damping (m^2) of the step, 0 for the
paper's form; an exactly singular ``A`` is damped by
:data:`~core.kinematics.FALLBACK_DAMPING` like the scalar kernel.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .kinematics import FALLBACK_DAMPING, _frames, step_scalar, wrist_and_jacobian_scalar
from .linkage import Linkage

#: Position of each angle in the serial chain (t7 turns the forearm before t6 lifts it).
CHAIN_ORDER = np.array([0, 1, 2, 3, 4, 6, 5])
#: ``_PROXIMAL[k, i]``: joint k comes before joint i in the chain.
_PROXIMAL = CHAIN_ORDER[:, None] < CHAIN_ORDER[None, :]
_CENTRES = ("p0", "p0", "p1", "p2", "p2", "p3", "p3")


def _cross(
    a: NDArray[np.float64], b: NDArray[np.float64], axis: int = -1, out: NDArray | None = None
) -> NDArray[np.float64]:
    """``a x b`` with the coordinates along ``axis`` (-1, or -2 for vectors stacked (..., 3,
    N)), into ``out`` if given (np.cross is slow for many small vectors)."""
    x, y, z = ((Ellipsis, k) + (slice(None),) * (-1 - axis) for k in range(3))
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a[y] * b[z], a[z] * b[y], out=out[x])
    np.subtract(a[z] * b[x], a[x] * b[z], out=out[y])
    np.subtract(a[x] * b[y], a[y] * b[x], out=out[z])
    return out


def _inverse3(A: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverses of symmetric 3x3 matrices (N, 3, 3) by the adjugate (numpy's batched inverse
    costs a millisecond for two dozen of them); rows with a zero determinant become inf/nan."""
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 1], A[:, 1, 2], A[:, 2, 2]
    adj = np.empty_like(A)
    adj[:, 0, 0] = d * f - e * e
    adj[:, 0, 1] = adj[:, 1, 0] = c * e - b * f
    adj[:, 0, 2] = adj[:, 2, 0] = b * e - c * d
    adj[:, 1, 1] = a * f - c * c
    adj[:, 1, 2] = adj[:, 2, 1] = b * c - a * e
    adj[:, 2, 2] = a * d - b * b
    det = a * adj[:, 0, 0] + b * adj[:, 0, 1] + c * adj[:, 0, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return adj / det[:, None, None]


def _axes_and_jacobian(
    linkage: Linkage, th: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint axes (N, 7, 3) and Jacobian columns (N, 7, 3) at postures (N, 7)."""
    f = _frames(linkage, th)
    axes = np.stack([np.broadcast_to(f[f"a{j + 1}"], f["p0"].shape) for j in range(7)], axis=1)
    centres = np.stack([f[c] for c in _CENTRES], axis=1)
    cols = _cross(axes, f["p4"][:, None, :] - centres)
    return axes, cols


def _solve_steps(
    cols: NDArray[np.float64], q: NDArray[np.float64], dr: NDArray[np.float64], lam2: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """For Jacobian columns (N, 7, 3), q (N, 7), dr (N, 3): ``A^-1`` (N, 3, 3), ``y`` (N, 3)
    and the step ``f`` (N, 7)."""
    A = np.einsum("nia,nib->nab", cols * q[:, :, None], cols)
    if lam2 > 0.0:
        A = A + lam2 * np.eye(3)
    Ainv = _inverse3(A)
    singular = ~np.all(np.isfinite(Ainv), axis=(1, 2))
    if np.any(singular):
        A[singular] += FALLBACK_DAMPING**2 * np.eye(3)
        Ainv[singular] = _inverse3(A[singular])
    y = np.einsum("nab,nb->na", Ainv, dr)
    f = q * np.einsum("nia,na->ni", cols, y)
    return Ainv, y, f


def _geom(linkage: Linkage) -> tuple[float, float, float, float, float]:
    sa, ca = math.sin(linkage.alpha), math.cos(linkage.alpha)
    return linkage.l1, linkage.l2 * sa, linkage.l2 * ca, linkage.l3, linkage.l4


def _batch_step(jr, q, dx, dy, dz, lam2: float):
    """:func:`~core.kinematics.step_scalar` on arrays, damping the exactly singular rows."""
    with np.errstate(divide="ignore", invalid="ignore"):
        d: tuple[Any, ...] = step_scalar(jr, q, dx, dy, dz, lam2)
    bad = ~np.isfinite(d[0])
    if np.any(bad):
        damped = step_scalar(jr, q, dx, dy, dz, lam2 + FALLBACK_DAMPING**2)
        d = tuple(np.where(bad, b, a) for a, b in zip(d, damped))
    return d


def _open_loop_stacked(
    geom: tuple[float, float, float, float, float],
    theta0: NDArray[np.float64],
    inc: NDArray[np.float64],
    q: NDArray[np.float64],
    lam2: float,
) -> NDArray[np.float64]:
    """The recursion for N weight sets, (T, 7, N): :func:`wrist_and_jacobian_scalar` and
    :func:`step_scalar` again, with the vectors stacked (3, N) and the seven Jacobian columns
    (7, 3, N), so that each numpy call does several of the scalar code's operations (numpy's
    per-call cost, not arithmetic, is what a step of a few dozen sets costs). An exactly
    singular step is not damped here: its row turns non-finite (see :func:`open_loop_batch`)."""
    l1, l2s, l2c, l3, l4 = geom
    n = q.shape[1]
    qg = q[:, None, :]
    th = np.repeat(theta0[:, None], n, axis=1)
    out = np.empty((len(inc) + 1, 7, n))
    out[0] = th
    axes = np.zeros((7, 3, n))  # the joint axes in the base frame
    axes[0, 0] = 1.0
    lever = np.empty((7, 3, n))  # from each joint's centre to the wrist
    cols = np.empty((7, 3, n))
    x1 = np.empty((3, n))
    Y1, Z1, X2, Y3, A6, Z3 = axes[1], axes[2], axes[3], axes[4], axes[5], axes[6]
    for t, (dx, dy, dz) in enumerate(inc.tolist(), start=1):
        s1, s2, s3, s4, s5, s6, s7 = np.sin(th)
        c1, c2, c3, c4, c5, c6, c7 = np.cos(th)
        # R01 columns x1, Y1, Z1; R02's X2 (its y in y2); R03's x3, Y3, Z3.
        x1[0], x1[1], x1[2] = c2, s1 * s2, -c1 * s2
        Y1[1], Y1[2] = c1, s1
        Z1[0], Z1[1], Z1[2] = s2, -s1 * c2, c1 * c2
        np.multiply(c3, x1, out=X2)
        X2 += s3 * Y1
        y2 = c3 * Y1 - s3 * x1
        x3 = (s4 * c5) * y2 - s5 * X2 - (c4 * c5) * Z1
        np.multiply(c4, y2, out=Y3)
        Y3 += s4 * Z1
        np.multiply(c5, X2, out=Z3)
        Z3 += (s4 * s5) * y2 - (c4 * s5) * Z1
        np.multiply(-s7, x3, out=A6)
        A6 += c7 * Y3
        p1 = l1 * Z1
        p2 = p1 + l2s * X2 + l2c * Z1
        p3 = p2 + l3 * x3
        r = p3 + (l4 * c6 * c7) * x3 + (l4 * c6 * s7) * Y3 - (l4 * s6) * Z3
        lever[0] = lever[1] = r
        np.subtract(r, p1, out=lever[2])
        np.subtract(r, p2, out=lever[3])
        lever[4] = lever[3]
        np.subtract(r, p3, out=lever[5])
        lever[6] = lever[5]
        J = _cross(axes, lever, axis=-2, out=cols)
        g = qg * J
        gx, gy, gz = g[:, 0], g[:, 1], g[:, 2]
        Jx, Jy, Jz = J[:, 0], J[:, 1], J[:, 2]
        # A = J Q J^T + lam2 I, solved by the adjugate.
        a = np.einsum("in,in->n", gx, Jx) + lam2
        b = np.einsum("in,in->n", gx, Jy)
        c = np.einsum("in,in->n", gx, Jz)
        d = np.einsum("in,in->n", gy, Jy) + lam2
        e = np.einsum("in,in->n", gy, Jz)
        f = np.einsum("in,in->n", gz, Jz) + lam2
        A00 = d * f - e * e
        A01 = c * e - b * f
        A02 = b * e - c * d
        inv_det = 1.0 / (a * A00 + b * A01 + c * A02)
        yx = (A00 * dx + A01 * dy + A02 * dz) * inv_det
        yy = (A01 * dx + (a * f - c * c) * dy + (b * c - a * e) * dz) * inv_det
        yz = (A02 * dx + (b * c - a * e) * dy + (a * d - b * b) * dz) * inv_det
        th = th + gx * yx + gy * yy + gz * yz
        out[t] = th
    return out


def open_loop_batch(
    linkage: Linkage,
    theta0: ArrayLike,
    increments: ArrayLike,
    q: ArrayLike,
    lam2: float = 0.0,
) -> NDArray[np.float64]:
    """The open-loop recursion for N weight sets: angles (N, T, 7), rad.

    ``theta0`` (7,) rad, ``increments`` (T - 1, 3) m, ``q`` (N, 7) the ``1 / w^2`` of each set
    (0 holds an angle). Equals :func:`core.predict.open_loop_angles` row by row, to rounding: a
    set whose stacked recursion turns non-finite (an exactly singular step, which the scalar
    kernel damps by :data:`~core.kinematics.FALLBACK_DAMPING`, or a diverging prediction) is
    run again step by step with that damping. With fewer than three free angles ``J Q J^T`` is
    singular only up to rounding: both kernels' steps are then rounding noise, and differ.
    """
    qq = np.atleast_2d(np.asarray(q, dtype=float))
    inc = np.asarray(increments, dtype=float)
    th0 = np.asarray(theta0, dtype=float)
    geom = _geom(linkage)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out = _open_loop_stacked(geom, th0, inc, qq.T.copy(), lam2)
        bad = np.flatnonzero(~np.all(np.isfinite(out), axis=(0, 1)))
        if len(bad):
            out[:, :, bad] = _open_loop_columns(geom, th0, inc, qq[bad], lam2)
    return out.transpose(2, 0, 1)


def _open_loop_columns(
    geom: tuple[float, float, float, float, float],
    theta0: NDArray[np.float64],
    inc: NDArray[np.float64],
    qq: NDArray[np.float64],
    lam2: float,
) -> NDArray[np.float64]:
    """The recursion for N weight sets on the scalar kernels, each angle an array (N,), the
    exactly singular steps damped: (T, 7, N)."""
    n = len(qq)
    qcols = list(qq.T)
    th = [np.full(n, v) for v in theta0]
    out = np.empty((len(inc) + 1, 7, n))
    out[0] = th
    for t, (dx, dy, dz) in enumerate(inc.tolist(), start=1):
        jr = wrist_and_jacobian_scalar(th, *geom, sin=np.sin, cos=np.cos)
        d = _batch_step(jr, qcols, dx, dy, dz, lam2)
        th = [a + b for a, b in zip(th, d)]
        out[t] = th
    return out


def one_step_batch(
    linkage: Linkage, theta: ArrayLike, increments: ArrayLike, q: ArrayLike, lam2: float = 0.0
) -> NDArray[np.float64]:
    """One step from each of the postures ``theta`` (T - 1, 7) along ``increments`` (T - 1, 3),
    for N weight sets ``q`` (N, 7): increments (N, T - 1, 7) rad (criterion C2's steps)."""
    qq = np.atleast_2d(np.asarray(q, dtype=float))
    th = np.asarray(theta, dtype=float)
    inc = np.asarray(increments, dtype=float)
    n, m = len(qq), len(th)
    cols = [np.tile(c, n) for c in th.T]
    jr = wrist_and_jacobian_scalar(cols, *_geom(linkage), sin=np.sin, cos=np.cos)
    qcols = [np.repeat(c, m) for c in qq.T]
    dx, dy, dz = (np.tile(c, n) for c in inc.T)
    d = _batch_step(jr, qcols, dx, dy, dz, lam2)
    return np.stack(d, axis=-1).reshape(n, m, 7)


def step_derivatives(
    linkage: Linkage,
    theta: ArrayLike,
    increments: ArrayLike,
    q: ArrayLike,
    lam2: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Derivatives of each step of a trajectory: ``df/dTheta`` and ``df/dz``, each (T - 1, 7, 7).

    ``theta`` (T - 1, 7) the postures the steps start from, ``increments`` (T - 1, 3) m, ``q``
    (7,) or one per posture (T - 1, 7). All steps at once (they are independent given the
    postures). ``[t, i, k]`` is the derivative of step t's increment of angle i with respect
    to angle k or log-weight k.
    """
    th = np.asarray(theta, dtype=float)
    dr = np.asarray(increments, dtype=float)
    m = len(th)
    qq = np.broadcast_to(np.asarray(q, dtype=float), (m, 7))  # one q, or one per posture
    axes, cols = _axes_and_jacobian(linkage, th)
    Ainv, y, f = _solve_steps(cols, qq, dr, lam2)
    c = np.einsum("nia,na->ni", cols, y)  # J^T y
    # df/dq_i = e_i c_i - Q J^T A^-1 J_i c_i; then dq_i/dz_i = -2 q_i.
    # (matmul rather than einsum for the contractions: several times faster on many rows)
    B = Ainv @ cols.swapaxes(1, 2)  # A^-1 J
    M = qq[:, :, None] * (cols @ B)  # Q J^T A^-1 J
    P = (np.eye(7)[None] - M) * c[:, None, :]
    dfdz = P * (-2.0 * qq)[:, None, :]
    # dJ/dTheta_k, column i: a_k x J_i (k proximal to i) or a_i x J_k. It enters only through
    # dJ_k^T y and dJ_k f, which need no (7, 7, 3) array per step:
    #   (a_k x J_i) . y = a_k . (J_i x y),
    #   dJ_k f = a_k x sum_{i after k} f_i J_i + (sum_{i not after k} f_i a_i) x J_k.
    D = axes @ _cross(cols, y[:, None, :]).swapaxes(1, 2)  # [n, k, i]: a_k . (J_i x y)
    t1 = qq[:, None, :] * np.where(_PROXIMAL[None], D, D.swapaxes(1, 2))  # Q dJ_k^T y
    after = _PROXIMAL[None] * f[:, None, :]
    u = _cross(axes, after @ cols) + _cross((f[:, None, :] - after) @ axes, cols)  # dJ_k f
    v = t1 @ cols  # J Q dJ_k^T y
    z = (u + v) @ Ainv  # A^-1 (...), A symmetric
    t2 = qq[:, None, :] * (z @ cols.swapaxes(1, 2))
    dfdth = np.swapaxes(t1 - t2, 1, 2)  # [n, i, k]
    return dfdth, dfdz


def open_loop_sensitivity(
    linkage: Linkage,
    theta: ArrayLike,
    increments: ArrayLike,
    q: ArrayLike,
    lam2: float = 0.0,
    groups: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """``dTheta_t / dz`` along a predicted open-loop trajectory: (T, 7, K).

    ``theta`` (T, 7) the trajectory the recursion produced for ``q`` (7,) (e.g. from
    :func:`core.predict.open_loop_angles`); ``increments`` (T - 1, 3) m. Without ``groups`` the
    derivatives are with respect to the seven log-weights (K = 7); ``groups`` (7, K) maps them
    onto K fitted parameters (``z = groups @ x``). The first frame's sensitivity is zero.
    """
    th = np.asarray(theta, dtype=float)
    return open_loop_sensitivity_batch(
        linkage, th[None], increments, np.asarray(q)[None], lam2, groups
    )[0]


def open_loop_sensitivity_batch(
    linkage: Linkage,
    theta: ArrayLike,
    increments: ArrayLike,
    q: ArrayLike,
    lam2: float = 0.0,
    groups: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """:func:`open_loop_sensitivity` for N trajectories at once: ``theta`` (N, T, 7) made with
    ``q`` (N, 7) along the same ``increments`` (T - 1, 3); returns (N, T, 7, K)."""
    th = np.asarray(theta, dtype=float)
    n, T = th.shape[:2]
    inc = np.asarray(increments, dtype=float)
    qq = np.repeat(np.asarray(q, dtype=float), T - 1, axis=0)
    dfdth, dfdz = step_derivatives(
        linkage, th[:, :-1].reshape(-1, 7), np.tile(inc, (n, 1)), qq, lam2
    )
    G = np.eye(7) if groups is None else np.asarray(groups, dtype=float)
    F = (dfdz @ G).reshape(n, T - 1, 7, G.shape[1])
    step = (np.eye(7)[None] + dfdth).reshape(n, T - 1, 7, 7)
    S = np.zeros((n, T, 7, G.shape[1]))
    for t in range(1, T):
        S[:, t] = step[:, t - 1] @ S[:, t - 1] + F[:, t - 1]
    return S
