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

from .kinematics import FALLBACK_DAMPING, step_scalar, wrist_and_jacobian_scalar
from .linkage import Linkage

#: Position of each angle in the serial chain (t7 turns the forearm before t6 lifts it).
CHAIN_ORDER = np.array([0, 1, 2, 3, 4, 6, 5])
#: ``_PROXIMAL[k, i]``: joint k comes before joint i in the chain.
_PROXIMAL = CHAIN_ORDER[:, None] < CHAIN_ORDER[None, :]
_PROX = _PROXIMAL[:, :, None]
#: Entry [k, i] of a (7, 7) array flattened, or [i, k] where joint i comes before joint k.
_PROXIMAL_FIRST = np.where(
    _PROXIMAL, np.arange(49).reshape(7, 7), np.arange(49).reshape(7, 7).T
).ravel()
_EYE7 = np.eye(7)[:, :, None]


#: The stacked kernels' index arrays. The six distinct entries (a, b, c, d, e, f) = (00, 01, 02,
#: 11, 12, 22) of the symmetric ``A = J Q J^T`` are the products of these rows of ``Q J`` and
#: ``J`` (component-major, see :class:`_Stacked`); its adjugate's six entries, in the same order,
#: are ``[_ADJ[0]] * [_ADJ[1]] - [_ADJ[2]] * [_ADJ[3]]`` of them (e.g. ``d f - e e``).
_A_ROWS = (np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2]))
_ADJ = tuple(np.array(v) for v in ([3, 2, 1, 0, 1, 0], [5, 4, 4, 5, 2, 3],
                                   [4, 1, 2, 2, 0, 1], [4, 5, 3, 2, 4, 1]))  # fmt: skip
#: The diagonal among the six entries, and the full 3x3 matrix from them.
_DIAGONAL, _FULL = np.array([0, 3, 5]), np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])
_IDENTITY6 = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 1.0])[:, None]


def _cross3(a: NDArray, b: NDArray, out: NDArray, tmp: NDArray) -> NDArray:
    """``a x b`` for vectors stacked component-major, (3, ...) each, into ``out``; ``tmp`` is
    scratch of one component's shape (np.cross is slow for many small vectors)."""
    ax, ay, az = a
    bx, by, bz = b
    ox, oy, oz = out
    np.multiply(ay, bz, out=ox)
    ox -= np.multiply(az, by, out=tmp)
    np.multiply(az, bx, out=oy)
    oy -= np.multiply(ax, bz, out=tmp)
    np.multiply(ax, by, out=oz)
    oz -= np.multiply(ay, bx, out=tmp)
    return out


def _outer3(x: NDArray, y: NDArray) -> NDArray[np.float64]:
    """``[i, j] = sum_a x[a, i] y[a, j]`` for stacks (3, 7, M): (7, 7, M) (einsum is slower
    here)."""
    out = x[0][:, None] * y[0][None]
    out += x[1][:, None] * y[1][None]
    out += x[2][:, None] * y[2][None]
    return out


def _adjugate(S6: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The adjugate's six entries (6, n) and the determinant (n,) of symmetric 3x3 matrices
    given by their six entries (6, n) (see :data:`_A_ROWS`)."""
    pl, pr, ql, qr = _ADJ
    adj = S6.take(pl, 0) * S6.take(pr, 0) - S6.take(ql, 0) * S6.take(qr, 0)
    return adj, np.einsum("an,an->n", S6[:3], adj[:3])


def _system(J: NDArray, qJ: NDArray, lam2: float) -> NDArray[np.float64]:
    """The six entries (6, n) of ``A = J Q J^T + lam2 I`` from ``J`` and ``Q J`` (3, 7, n)."""
    rows_q, rows_j = _A_ROWS
    S6 = np.einsum("ain,ain->an", qJ.take(rows_q, 0), J.take(rows_j, 0))
    if lam2 > 0.0:
        S6[_DIAGONAL] += lam2
    return S6


class _Stacked:
    """The wrist Jacobian of n postures at once, with the vectors stacked component-major: the
    joint axes ``V``, the levers from each joint's centre to the wrist and the Jacobian's
    columns ``J``, each (3, 7, n), so that each component is one contiguous (7, n) block
    (numpy's per-call cost, not arithmetic, is what a step of a few dozen sets costs, and it
    is lower on contiguous arrays). The same geometry as :func:`~core.kinematics._frames`
    and :func:`~core.kinematics.wrist_and_jacobian_scalar`; the buffers are reused."""

    def __init__(self, geom: tuple[float, float, float, float, float], n: int) -> None:
        self.geom = geom
        self.V = np.zeros((3, 7, n))
        self.V[0, 0] = 1.0  # t1 turns about X0
        self.lever = np.empty((3, 7, n))
        self.J = np.empty((3, 7, n))
        self.tmp = np.empty((7, n))
        self.x1, self.Y1, self.Z1 = np.empty((3, n)), np.zeros((3, n)), np.empty((3, n))

    def jacobian(self, th: NDArray[np.float64]) -> NDArray[np.float64]:
        """The columns ``J`` (3, 7, n) at postures ``th`` (7, n); also fills ``V``."""
        l1, l2s, l2c, l3, l4 = self.geom
        V, lever, x1, Y1, Z1 = self.V, self.lever, self.x1, self.Y1, self.Z1
        s1, s2, s3, s4, s5, s6, s7 = np.sin(th)
        c1, c2, c3, c4, c5, c6, c7 = np.cos(th)
        # R01 columns x1, Y1, Z1; R02's X2 (its y in y2); R03's x3, Y3, Z3.
        x1[0] = c2
        np.multiply(s1, s2, out=x1[1])
        np.negative(np.multiply(c1, s2, out=x1[2]), out=x1[2])
        Y1[1], Y1[2] = c1, s1
        Z1[0] = s2
        np.negative(np.multiply(s1, c2, out=Z1[1]), out=Z1[1])
        np.multiply(c1, c2, out=Z1[2])
        X2 = c3 * x1 + s3 * Y1
        y2 = c3 * Y1 - s3 * x1
        x3 = (s4 * c5) * y2 - s5 * X2 - (c4 * c5) * Z1
        Y3 = c4 * y2 + s4 * Z1
        Z3 = c5 * X2 + (s4 * s5) * y2 - (c4 * s5) * Z1
        # The axes of t1, t2, t3, t4, t5, t6 (R03 Rz(t7) Y) and t7.
        V[:, 1], V[:, 2], V[:, 3], V[:, 4], V[:, 6] = Y1, Z1, X2, Y3, Z3
        V[:, 5] = c7 * Y3 - s7 * x3
        p1 = l1 * Z1
        p2 = p1 + l2s * X2 + l2c * Z1
        p3 = p2 + l3 * x3
        r = p3 + (l4 * c6 * c7) * x3 + (l4 * c6 * s7) * Y3 - (l4 * s6) * Z3
        lever[:, 0] = lever[:, 1] = r
        lever[:, 2] = r - p1
        lever[:, 3] = lever[:, 4] = r - p2
        lever[:, 5] = lever[:, 6] = r - p3
        return _cross3(V, lever, self.J, self.tmp)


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
    """The recursion for N weight sets, (T, 7, N), on :class:`_Stacked`: each numpy call does
    the work of several of the scalar code's operations for all N sets. ``A = J Q J^T`` is
    solved by its adjugate (``y = adj(A) dr / det``). An exactly singular step is not damped
    here: its row turns non-finite (see :func:`open_loop_batch`)."""
    n = q.shape[1]
    th = np.repeat(theta0[:, None], n, axis=1)
    out = np.empty((len(inc) + 1, 7, n))
    out[0] = th
    stacked = _Stacked(geom, n)
    qJ = np.empty((3, 7, n))
    # adj(A) dr as a (3, 6) matrix of dr's components times the adjugate's six entries
    D = np.zeros((len(inc), 3, 6))
    for row, cols in enumerate(_FULL):
        D[:, row, cols] = inc
    for t in range(1, len(inc) + 1):
        J = stacked.jacobian(th)
        np.multiply(J, q, out=qJ)
        adj, det = _adjugate(_system(J, qJ, lam2))
        y = (D[t - 1] @ adj) / det
        th = th + np.einsum("ain,an->in", qJ, y)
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
    singular only up to rounding: both kernels' steps are then rounding noise, and differ (from
    one NumPy to another too), so predictions and fits refuse such weights
    (:data:`core.predict.MIN_FREE`).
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


def _derivatives_stacked(
    geom: tuple[float, float, float, float, float],
    th: NDArray[np.float64],
    q: NDArray[np.float64],
    dr: NDArray[np.float64],
    lam2: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`step_derivatives` for steps stacked on the last axis: postures ``th`` (7, M),
    ``q`` (7, M), increments ``dr`` (3, M). Returns ``df/dTheta`` [i, k, M] and ``df/dz``
    [i, j, M]. Each contraction (over an axis of 3 or 7) is a few elementwise operations over
    all M steps at once: about half the time of numpy's stacked matmul of M small matrices,
    which the row-major form used, on two dozen trajectories of 25 frames."""
    m = th.shape[1]
    st = _Stacked(geom, m)
    J, V = st.jacobian(th), st.V  # [a, i]
    qJ = q * J
    S6 = _system(J, qJ, lam2)
    adj, det = _adjugate(S6)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv6 = adj / det
    singular = ~np.all(np.isfinite(inv6), axis=0)
    if np.any(singular):  # damped like the scalar kernel
        S6[:, singular] += FALLBACK_DAMPING**2 * _IDENTITY6
        adj, det = _adjugate(S6[:, singular])
        inv6[:, singular] = adj / det
    Ainv = inv6.take(_FULL, 0)  # (3, 3, M)
    y = np.einsum("abn,bn->an", Ainv, dr)
    c = np.einsum("ain,an->in", J, y)  # J^T y
    f = q * c
    # df/dq_i = e_i c_i - Q J^T A^-1 J_i c_i; then dq_i/dz_i = -2 q_i.
    B = np.einsum("abn,bjn->ajn", Ainv, J)  # A^-1 J
    M = _outer3(J, B) * q[:, None]  # Q J^T A^-1 J
    dfdz = (_EYE7 - M) * (c * (-2.0 * q))[None]
    # dJ/dTheta_k, column i: a_k x J_i (k proximal to i) or a_i x J_k. It enters only through
    # dJ_k^T y and dJ_k f, which need no (7, 7, 3) array per step:
    #   (a_k x J_i) . y = a_k . (J_i x y),
    #   dJ_k f = a_k x sum_{i after k} f_i J_i + (sum_{i not after k} f_i a_i) x J_k.
    tmp = st.tmp
    Jy = _cross3(J, np.broadcast_to(y[:, None], J.shape), np.empty_like(J), tmp)
    D = _outer3(V, Jy)  # [k, i]: a_k . (J_i x y)
    t1 = D.reshape(49, m).take(_PROXIMAL_FIRST, 0).reshape(7, 7, m) * q[None]  # Q dJ_k^T y
    after = _PROX * f[None]
    u = _cross3(V, np.einsum("kin,ain->akn", after, J), np.empty_like(J), tmp)
    u += _cross3(np.einsum("kin,ain->akn", f[None] - after, V), J, np.empty_like(J), tmp)
    u += np.einsum("kin,ain->akn", t1, J)  # dJ_k f + J Q dJ_k^T y, [a, k]
    z = np.einsum("abn,bkn->akn", Ainv, u)  # A^-1 (...)
    t2 = _outer3(z, J) * q[None]
    return (t1 - t2).transpose(1, 0, 2), dfdz


def _stack_rows(a: ArrayLike, m: int, width: int) -> NDArray[np.float64]:
    """Rows (m, width), or one row (width,) for all, as contiguous columns (width, m)."""
    arr = np.broadcast_to(np.asarray(a, dtype=float), (m, width))
    return np.ascontiguousarray(arr.T)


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
    m = len(th)
    dfdth, dfdz = _derivatives_stacked(
        _geom(linkage), _stack_rows(th, m, 7), _stack_rows(q, m, 7),
        _stack_rows(increments, m, 3), lam2,
    )  # fmt: skip
    return np.ascontiguousarray(dfdth.transpose(2, 0, 1)), np.ascontiguousarray(
        dfdz.transpose(2, 0, 1)
    )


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
    m = n * (T - 1)  # the steps, trajectory by trajectory
    inc = np.asarray(increments, dtype=float)
    dfdth, dfdz = _derivatives_stacked(
        _geom(linkage),
        _stack_rows(th[:, :-1].reshape(-1, 7), m, 7),
        _stack_rows(np.repeat(np.asarray(q, dtype=float), T - 1, axis=0), m, 7),
        _stack_rows(np.tile(inc, (n, 1)), m, 3),
        lam2,
    )
    G = np.eye(7) if groups is None else np.asarray(groups, dtype=float)
    F = (dfdz.transpose(2, 0, 1) @ G).reshape(n, T - 1, 7, G.shape[1])
    step = (_EYE7 + dfdth).transpose(2, 0, 1).reshape(n, T - 1, 7, 7)
    S = np.zeros((n, T, 7, G.shape[1]))
    for t in range(1, T):
        S[:, t] = step[:, t - 1] @ S[:, t - 1] + F[:, t - 1]
    return S
