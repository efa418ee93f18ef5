import math

import numpy as np
import pytest

from core import (
    Linkage,
    forward_kinematics,
    weighted_pseudoinverse_step,
    wrist_jacobian,
    wrist_position,
)
from core.kinematics import step_scalar, wrist_and_jacobian_scalar
from core.predict import geometry

# alpha = 90 deg makes the hand computations below exact by inspection.
L = Linkage(0.45, 0.2, 0.3, 0.25, math.radians(90))


def deg(*values):
    return np.radians(values)


def test_zero_pose_matches_model_md():
    La = Linkage(0.46, 0.19, 0.32, 0.26, math.radians(97))
    r = wrist_position(La, np.zeros(7))
    expected = (0.19 * math.sin(La.alpha), 0.0, 0.46 + 0.19 * math.cos(La.alpha) - 0.32 - 0.26)
    np.testing.assert_allclose(r, expected, atol=1e-15)


@pytest.mark.parametrize(
    "theta, wrist",
    [
        (deg(0, 0, 0, 0, 0, 0, 90), (0.2, 0.25, 0.15)),  # elbow flexed: forearm points forward
        (deg(0, 0, 0, 90, 0, 0, 0), (0.2, 0.55, 0.45)),  # straight arm raised forward
        (deg(0, 0, 0, 0, -90, 0, 0), (0.75, 0.0, 0.45)),  # straight arm out to the right
        (deg(90, 0, 0, 0, 0, 0, 0), (0.2, 0.10, 0.0)),  # positive t1 leans the torso backwards
        (deg(0, 0, 90, 0, 0, 0, 0), (0.0, 0.2, -0.10)),  # clavicle turned forward
        (deg(0, 90, 0, 0, 0, 0, 0), (-0.10, 0.0, -0.2)),  # lateral bending about Y0
    ],
)
def test_hand_computed_postures(theta, wrist):
    np.testing.assert_allclose(wrist_position(L, theta), wrist, atol=1e-12)


def test_joint_chain_and_link_lengths_hold_everywhere():
    rng = np.random.default_rng(1)
    th = rng.uniform(-math.pi, math.pi, (100, 7))
    p = forward_kinematics(L, th)
    assert p.shape == (100, 5, 3)
    np.testing.assert_allclose(p[:, 0], 0.0)
    for k, length in enumerate((0.45, 0.2, 0.3, 0.25)):
        np.testing.assert_allclose(np.linalg.norm(p[:, k + 1] - p[:, k], axis=1), length)
    # Clavicle keeps the angle alpha to the torso axis.
    cosang = np.sum((p[:, 1] - p[:, 0]) * (p[:, 2] - p[:, 1]), axis=1) / (0.45 * 0.2)
    np.testing.assert_allclose(cosang, math.cos(L.alpha), atol=1e-12)
    # Batch and single postures agree.
    np.testing.assert_allclose(forward_kinematics(L, th[7]), p[7])


def test_jacobian_matches_central_differences_at_random_postures():
    rng = np.random.default_rng(2)
    La = Linkage(0.44, 0.18, 0.31, 0.27, math.radians(100))
    th = rng.uniform(-math.pi, math.pi, (300, 7))
    J = wrist_jacobian(La, th)
    h = 1e-5
    fd = np.stack(
        [
            (wrist_position(La, th + h * e) - wrist_position(La, th - h * e)) / (2 * h)
            for e in np.eye(7)
        ],
        axis=-1,
    )
    rel = np.linalg.norm(J - fd, axis=(1, 2)) / np.linalg.norm(J, axis=(1, 2))
    assert rel.max() < 1e-6


def test_scalar_kernel_equals_numpy_jacobian():
    rng = np.random.default_rng(3)
    for th in rng.uniform(-3, 3, (50, 7)):
        out = wrist_and_jacobian_scalar(th.tolist(), *geometry(L))
        np.testing.assert_allclose(out[:3], wrist_position(L, th), atol=1e-14)
        np.testing.assert_allclose(
            np.array(out[3:]).reshape(7, 3).T, wrist_jacobian(L, th), atol=1e-14
        )


def test_weighted_pseudoinverse_is_the_minimum_weighted_norm_solution():
    rng = np.random.default_rng(4)
    for _ in range(50):
        th = rng.uniform(-2, 2, 7)
        J = wrist_jacobian(L, th)
        w = rng.uniform(0.2, 5.0, 7)
        dr = rng.normal(size=3) * 0.01
        step = weighted_pseudoinverse_step(J, w, dr)
        np.testing.assert_allclose(J @ step, dr, atol=1e-12)  # moves the hand exactly by dr
        # eq. 5 equals W^-1 J^T (J W^-1 J^T)^-1 dr
        Winv = np.diag(1 / w**2)
        np.testing.assert_allclose(
            step, Winv @ J.T @ np.linalg.solve(J @ Winv @ J.T, dr), atol=1e-12
        )
        # any other solution (eq. 6 with V != 0) has a larger ||Wo dTheta||
        other = weighted_pseudoinverse_step(J, w, dr, null_vector=rng.normal(size=7))
        np.testing.assert_allclose(J @ other, dr, atol=1e-12)
        assert np.linalg.norm(w * other) > np.linalg.norm(w * step)
        # scale invariance: only ratios matter
        np.testing.assert_allclose(weighted_pseudoinverse_step(J, 7.3 * w, dr), step, atol=1e-13)
        # the plain-float kernel gives the same step
        jr = wrist_and_jacobian_scalar(th.tolist(), *geometry(L))
        q = tuple((1 / w**2).tolist())
        np.testing.assert_allclose(step_scalar(jr, q, *dr.tolist(), 0.0), step, atol=1e-12)


def test_null_space_term_does_not_move_the_hand():
    J = wrist_jacobian(L, deg(5, -3, 10, 30, -20, 10, 70))
    w = np.array([3, 3, 1, 2, 2, 1, 1.0])
    only_null = weighted_pseudoinverse_step(J, w, np.zeros(3), null_vector=np.ones(7))
    assert np.linalg.norm(only_null) > 1e-3
    np.testing.assert_allclose(J @ only_null, 0.0, atol=1e-14)


def test_damping_keeps_the_straight_arm_singularity_bounded():
    # Straight arm out to the side: the elbow and shoulder cannot extend the reach.
    th = deg(0, 0, 0, 0, -90, 0, 0)
    J = wrist_jacobian(L, th)
    dr = np.array([0.01, 0.0, 0.0])  # further out along the arm
    damped = weighted_pseudoinverse_step(J, np.ones(7), dr, damping=1e-3)
    assert np.all(np.isfinite(damped)) and np.abs(damped).max() < 1.0
    with pytest.raises(ValueError, match="positive"):
        weighted_pseudoinverse_step(J, -np.ones(7), dr)
