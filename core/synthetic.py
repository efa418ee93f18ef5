"""Synthetic reaches made with the model itself: for tests, recovery checks and examples."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .criteria import ReachProblem
from .kinematics import forward_kinematics, wrist_position
from .linkage import Linkage
from .markers import BaseFrame
from .paths import SEATED_POSTURE, minimum_jerk_path
from .predict import predict

#: Default half-distance between the two ASIS, metres.
HALF_PELVIS_WIDTH = 0.12


def posture_reaching(
    linkage: Linkage,
    point: ArrayLike,
    posture: ArrayLike = SEATED_POSTURE,
    weights: ArrayLike = (1.0, 1.0, 1.0, 1.0),
) -> NDArray[np.float64]:
    """A posture with the wrist at ``point`` (3,), reached closed-loop from ``posture``."""
    start = wrist_position(linkage, posture)
    path = minimum_jerk_path(start, point, 1.0, 50.0)
    return predict(linkage, posture, path, weights, closed_loop=True, tolerance=1e-10).theta[-1]


def synthetic_reach(
    linkage: Linkage,
    path: ArrayLike,
    weights: ArrayLike,
    *,
    start: ArrayLike | None = None,
    noise_deg: float = 0.0,
    rng: np.random.Generator | int | None = 0,
    name: str = "",
) -> ReachProblem:
    """A reach whose 'measured' angles are the open-loop prediction with ``weights``.

    The start posture puts the hand on ``path[0]`` (reached from the seated posture unless
    ``start`` is given). ``noise_deg`` adds seeded white noise (degrees) to the measured angles
    after the first frame. With no noise the true weights give C1 = C2 = C3 = 0.
    """
    p = np.asarray(path, dtype=float)
    th0 = posture_reaching(linkage, p[0]) if start is None else np.asarray(start, dtype=float)
    theta = predict(linkage, th0, p, weights).theta.copy()
    if noise_deg > 0:
        gen = np.random.default_rng(rng)
        theta[1:] += np.radians(noise_deg) * gen.standard_normal(theta[1:].shape)
    return ReachProblem(linkage, theta, p, name=name)


def landmarks_from_angles(
    linkage: Linkage,
    theta: ArrayLike,
    frame: BaseFrame | None = None,
    half_pelvis_width: float = HALF_PELVIS_WIDTH,
) -> dict[str, NDArray[np.float64]]:
    """Rigid lab-frame landmarks (each (T, 3), m) for postures (T, 7), the inverse of
    :func:`core.markers.angles_from_landmarks`. ``frame`` places the base frame in the lab
    (default: the lab frame itself)."""
    joints = forward_kinematics(linkage, np.atleast_2d(theta))
    n = len(joints)
    frame = frame or BaseFrame(np.zeros(3), np.eye(3))
    side = np.array([half_pelvis_width, 0.0, 0.0])
    base = {
        "R_ASIS": np.tile(side, (n, 1)),
        "L_ASIS": np.tile(-side, (n, 1)),
        "SUPRASTERNALE": joints[:, 1],
        "R_ACROMION": joints[:, 2],
        "R_ELBOW": joints[:, 3],
        "R_WRIST": joints[:, 4],
    }
    return {k: frame.to_lab(v) for k, v in base.items()}
