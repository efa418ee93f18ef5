"""The batched recursion equals the scalar one; the exact sensitivities equal finite differences."""

import numpy as np
import pytest

from core import Linkage, protocol_paths
from core.kinematics import safe_step, wrist_and_jacobian_scalar
from core.predict import geometry, open_loop_angles
from core.sensitivity import (
    one_step_batch,
    open_loop_batch,
    open_loop_sensitivity,
    step_derivatives,
)
from core.synthetic import synthetic_reach

L = Linkage.from_stature(1.68, "FEMALE")
PATHS = protocol_paths(L)


@pytest.fixture(scope="module")
def reach():
    return synthetic_reach(L, PATHS[7].path, [2.0, 1.0, 3.0, 1.5], noise_deg=1.0, rng=4)


def _trajectory(reach, q):
    inc = [tuple(r) for r in np.diff(reach.hand_path, axis=0).tolist()]
    return np.array(
        open_loop_angles(reach.theta[0].tolist(), inc, tuple(np.asarray(q).tolist()), geometry(L))
    )


def test_batch_equals_the_scalar_recursion(reach):
    rng = np.random.default_rng(0)
    q = np.exp(-2 * rng.uniform(0, 3, (6, 7)))
    q[2, 3] = 0.0  # a held angle
    inc = np.diff(reach.hand_path, axis=0)
    batch = open_loop_batch(L, reach.theta[0], inc, q)
    assert batch.shape == (6, reach.frames, 7)
    for n in range(6):
        assert np.abs(batch[n] - _trajectory(reach, q[n])).max() < 1e-12
    steps = one_step_batch(L, reach.theta[:-1], inc, q)
    geom = geometry(L)
    for n in (0, 2):
        for t in (0, 10, len(inc) - 1):
            jr = wrist_and_jacobian_scalar(reach.theta[t].tolist(), *geom)
            want = safe_step(jr, tuple(q[n]), *inc[t], 0.0)
            assert np.abs(steps[n, t] - want).max() < 1e-12


def test_batch_damps_a_singular_step_like_the_scalar_kernel(reach):
    """Every angle held makes ``J Q J^T`` exactly zero; the scalar kernel then damps the step
    (and moves nothing). The stacked batch must give the same row, and leave the others alone,
    whichever position the singular row has. (One or two free angles leave ``J Q J^T``
    singular only up to rounding, the steps noise that differed between NumPy 1.24 and 1.26:
    predict and the fits refuse such weights, test_predict.py.)"""
    rng = np.random.default_rng(5)
    q = np.exp(-2 * rng.uniform(0, 3, (5, 7)))
    q[1] = 0.0
    q[4, [0, 1, 3, 4]] = 0.0  # three free angles: the fewest allowed
    inc = np.diff(reach.hand_path, axis=0)
    batch = open_loop_batch(L, reach.theta[0], inc, q)
    for n in range(5):
        want = _trajectory(reach, q[n])
        assert np.all(np.isfinite(want))
        assert np.abs(batch[n] - want).max() < 1e-9 * max(1.0, np.abs(want).max()), n
    assert np.abs(batch[1] - reach.theta[0]).max() == 0.0


@pytest.mark.parametrize("held", [None, 4])
def test_open_loop_sensitivity_equals_finite_differences(reach, held):
    rng = np.random.default_rng(1)
    z = rng.uniform(0.0, 2.5, 7)
    if held is not None:
        z[held] = np.inf

    def traj(zz):
        return _trajectory(reach, np.exp(-2 * zz))

    th = traj(z)
    inc = np.diff(reach.hand_path, axis=0)
    S = open_loop_sensitivity(L, th, inc, np.exp(-2 * z))
    h = 1e-6
    for k in range(7):
        if held == k:
            assert np.all(S[:, :, k] == 0.0)  # a held angle's weight changes nothing
            continue
        e = np.eye(7)[k] * h
        fd = (traj(z + e) - traj(z - e)) / (2 * h)
        scale = np.abs(fd).max()
        assert scale > 1e-4  # every free weight moves the trajectory
        assert np.abs(S[:, :, k] - fd).max() < 1e-6 * scale, k
    # grouped parameters: the four segment weights (eq. 14)
    groups = np.zeros((7, 4))
    groups[np.arange(7), [0, 0, 1, 2, 2, 3, 3]] = 1.0
    if held is None:
        S4 = open_loop_sensitivity(L, th, inc, np.exp(-2 * z), groups=groups)
        assert np.allclose(S4, S @ groups, atol=1e-14)


def test_one_step_derivatives_equal_finite_differences(reach):
    rng = np.random.default_rng(2)
    z = rng.uniform(0.0, 2.5, 7)
    th = reach.theta[:-1]
    inc = np.diff(reach.hand_path, axis=0)
    dfdth, dfdz = step_derivatives(L, th, inc, np.exp(-2 * z))
    base = one_step_batch(L, th, inc, np.exp(-2 * z))[0]
    h = 1e-6
    for k in range(7):
        e = np.eye(7)[k] * h
        up = one_step_batch(L, th, inc, np.exp(-2 * (z + e)))[0]
        dn = one_step_batch(L, th, inc, np.exp(-2 * (z - e)))[0]
        assert np.abs(dfdz[:, :, k] - (up - dn) / (2 * h)).max() < 1e-6 * np.abs(up - dn).max() / h
        thp = one_step_batch(L, th + e, inc, np.exp(-2 * z))[0]
        thm = one_step_batch(L, th - e, inc, np.exp(-2 * z))[0]
        fd = (thp - thm) / (2 * h)
        assert np.abs(dfdth[:, :, k] - fd).max() < 1e-6 * max(np.abs(fd).max(), 1e-3), k
    assert base.shape == (len(inc), 7)


def test_stacked_jacobian_equals_the_analytic_one():
    """The stacked kernels' geometry (component-major, many postures at once) is the wrist
    Jacobian of ``core.kinematics``, and its axes turn the columns: column j is axis j x lever."""
    from core.kinematics import wrist_jacobian
    from core.sensitivity import _geom, _Stacked

    th = np.random.default_rng(3).uniform(-2.5, 2.5, (40, 7))
    st = _Stacked(_geom(L), len(th))
    J = st.jacobian(np.ascontiguousarray(th.T))  # (3, 7, n)
    want = wrist_jacobian(L, th)  # (n, 3, 7)
    assert np.abs(J.transpose(2, 0, 1) - want).max() < 1e-14
    # the axes are unit vectors, each column orthogonal to its axis
    assert np.allclose(np.linalg.norm(st.V, axis=0), 1.0, atol=1e-14)
    assert np.abs(np.einsum("ain,ain->in", st.V, J)).max() < 1e-14


def test_step_derivatives_of_a_singular_step_are_damped_and_finite(reach):
    """Every angle held makes ``J Q J^T`` exactly zero: the derivatives are taken at the damped
    step (like the scalar kernel), finite, and zero (nothing moves); the other rows of the same
    call are unchanged by it."""
    rng = np.random.default_rng(6)
    th = reach.theta[:-1]
    inc = np.diff(reach.hand_path, axis=0)
    q = np.broadcast_to(np.exp(-2 * rng.uniform(0, 2.5, 7)), th.shape).copy()
    alone = step_derivatives(L, th, inc, q)
    q[5] = 0.0
    dfdth, dfdz = step_derivatives(L, th, inc, q)
    assert np.all(np.isfinite(dfdth)) and np.all(np.isfinite(dfdz))
    assert np.abs(dfdth[5]).max() == 0.0 and np.abs(dfdz[5]).max() == 0.0
    others = np.arange(len(th)) != 5
    assert np.array_equal(dfdth[others], alone[0][others])
    assert np.array_equal(dfdz[others], alone[1][others])
