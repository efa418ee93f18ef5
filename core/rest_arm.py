"""The arm that does not reach, and where the head looks: two additions to the paper's model.

Zhang & Chaffin (1996) model one arm; a seated body has two, and a head. Neither the resting arm
nor the gaze takes part in the prediction or in the fitted weights: they are posed around it
so that the body looks like a person's (the resting hand stays on the thigh while the torso
moves; the head turns to the target).

The resting arm is solved in its own model frame: the left arm's frame is the right arm's
mirrored (x -> -x), so both are solved as a right arm.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .kinematics import forward_kinematics, wrist_jacobian
from .linkage import Linkage, grip_linkage
from .rom import RangeOfMotion

#: The resting arm's preferred angles (theta4..theta7, rad, model signs): the shoulder a little
#: flexed and abducted (so the elbow clears the torso), no humeral rotation, the elbow bent so
#: that the forearm lies forward over the thigh.
REST_PREFERENCE = np.radians([20.0, -12.0, 0.0, 60.0])
#: How strongly (m per rad) the preference pulls against putting the fingertips on the point.
REST_PULL_M = 0.02
#: The share of the shoulder's forward travel by which the resting hand slides forward.
SLIDE_SHARE = 0.5
_ITERATIONS = 25

#: Cervical range of motion, deg (AAOS 1965 normative values as tabulated by Norkin & White):
#: flexion and extension 45, rotation 60 each way. Model signs: pitch > 0 looks up (extension,
#: like theta1 > 0 leans back), yaw > 0 turns to the subject's left (about Z0).
GAZE_PITCH_DEG = (-45.0, 45.0)
GAZE_YAW_DEG = (-60.0, 60.0)
#: Time constant (s) of the head's critically damped follow of the gaze direction.
GAZE_TIME_CONSTANT_S = 0.12


def resting_arm(
    linkage: Linkage,
    torso: ArrayLike,
    point: ArrayLike,
    limits: RangeOfMotion | None = None,
) -> NDArray[np.float64]:
    """Angles (T, 7) of an arm whose fingertips rest on ``point`` ((3,) or one per frame,
    (T, 3); its model frame) while the torso takes ``torso`` (T, 2) (theta1, theta2). theta3
    stays 0 (the clavicle does not move); theta4..theta7 are the least-squares compromise
    between the fingertips on the point and :data:`REST_PREFERENCE`, within ``limits``. Where
    the point is out of reach the fingertips stop as close as they get."""
    tor = np.atleast_2d(np.asarray(torso, dtype=float))
    if tor.shape[1:] != (2,):
        raise ValueError(f"torso must have shape (T, 2), got {tor.shape}")
    p = np.broadcast_to(np.asarray(point, dtype=float), (len(tor), 3))
    tip = grip_linkage(linkage, "fingertips")
    theta = np.zeros((len(tor), 7))
    theta[:, :2] = tor
    theta[:, 3:] = REST_PREFERENCE
    pull2 = REST_PULL_M**2
    for _ in range(_ITERATIONS):
        jac = wrist_jacobian(tip, theta)[:, :, 3:]  # (T, 3, 4)
        miss = p - forward_kinematics(tip, theta)[:, 4, :]
        lhs = np.einsum("tki,tkj->tij", jac, jac) + pull2 * np.eye(4)
        rhs = np.einsum("tki,tk->ti", jac, miss) - pull2 * (theta[:, 3:] - REST_PREFERENCE)
        step = np.linalg.solve(lhs, rhs[..., None])[..., 0]
        theta[:, 3:] += np.clip(step, -0.3, 0.3)
        if limits is not None:
            theta[:, 3:] = np.clip(theta[:, 3:], limits.lower[3:], limits.upper[3:])
    return theta


def resting_points(
    linkage: Linkage, torso: ArrayLike, point: ArrayLike, knee: ArrayLike, ankle: ArrayLike
) -> NDArray[np.float64]:
    """Where the resting fingertips lie (T, 3) as the torso takes ``torso`` (T, 2): on
    ``point`` upright, slid forward by :data:`SLIDE_SHARE` of the shoulder's forward travel,
    along the thigh's top
    to above the ``knee`` and then down the shin toward the ``ankle`` (points on the leg's
    front surface, this arm's model frame), as a hand on the thigh slides when one leans
    forward."""
    tor = np.atleast_2d(np.asarray(torso, dtype=float))
    posture = np.zeros((len(tor), 7))
    posture[:, :2] = tor
    shoulder_y = forward_kinematics(linkage, posture)[:, 2, 1]
    ahead = SLIDE_SHARE * np.maximum(shoulder_y - forward_kinematics(linkage, np.zeros(7))[2, 1], 0)
    p, k, a = (np.asarray(v, dtype=float) for v in (point, knee, ankle))
    thigh = float(np.linalg.norm(k - p))
    shin = float(np.linalg.norm(a - k))
    on_thigh = np.minimum(ahead, thigh)
    down = np.minimum(ahead - on_thigh, shin)
    return (
        p
        + on_thigh[:, None] * (k - p) / max(thigh, 1e-9)
        + down[:, None] * (a - k) / max(shin, 1e-9)
    )


def gaze_angles(
    linkage: Linkage,
    theta: ArrayLike,
    target: ArrayLike,
    eye_above_suprasternale: float,
    rate: float,
    time_constant: float = GAZE_TIME_CONSTANT_S,
) -> NDArray[np.float64]:
    """Head (pitch, yaw) (T, 2) rad relative to the torso for postures ``theta`` (T, 7) looking
    at ``target`` (3,) or (T, 3) (model frame), from an eye ``eye_above_suprasternale`` m up the
    torso axis. The head follows the direction with a critically damped lag of
    ``time_constant`` s from looking straight ahead, within :data:`GAZE_PITCH_DEG` and
    :data:`GAZE_YAW_DEG`. Not part of the paper's model: it moves no other joint."""
    th = np.atleast_2d(np.asarray(theta, dtype=float))
    tgt = np.broadcast_to(np.asarray(target, dtype=float), (len(th), 3))
    s1, c1 = np.sin(th[:, 0]), np.cos(th[:, 0])
    s2, c2 = np.sin(th[:, 1]), np.cos(th[:, 1])
    zero = np.zeros_like(s1)
    # Columns of R01 = Rx(t1) Ry(t2), the torso's axes (as in core.kinematics).
    r01 = np.stack(
        [
            np.stack([c2, s1 * s2, -c1 * s2], axis=-1),
            np.stack([zero, c1, s1], axis=-1),
            np.stack([s2, -s1 * c2, c1 * c2], axis=-1),
        ],
        axis=-1,
    )
    eye = (linkage.l1 + eye_above_suprasternale) * r01[:, :, 2]
    d = np.einsum("tji,tj->ti", r01, tgt - eye)  # the direction in torso axes
    wanted = np.stack(
        [
            np.clip(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])), *np.radians(GAZE_PITCH_DEG)),
            np.clip(np.arctan2(-d[:, 0], d[:, 1]), *np.radians(GAZE_YAW_DEG)),
        ],
        axis=-1,
    )
    dt = 1.0 / float(rate)
    omega = 1.0 / max(float(time_constant), dt)
    # Exact discretisation of x'' = w^2 (u - x) - 2 w x' for a held u over one step.
    e = math.exp(-omega * dt)
    out = np.zeros_like(wanted)
    x = np.zeros(2)
    v = np.zeros(2)
    for t in range(len(th)):
        u = wanted[t]
        a, b = x - u, v + omega * (x - u)
        x = u + (a + b * dt) * e
        v = (v - omega * b * dt) * e
        out[t] = x
    return out


def looking_direction(pitch_yaw: ArrayLike) -> NDArray[np.float64]:
    """Unit gaze directions (T, 3) in torso axes for (pitch, yaw) (T, 2): yaw about the torso's
    long axis after pitch about its X."""
    py = np.atleast_2d(np.asarray(pitch_yaw, dtype=float))
    cp, sp = np.cos(py[:, 0]), np.sin(py[:, 0])
    cy, sy = np.cos(py[:, 1]), np.sin(py[:, 1])
    return np.stack([-cp * sy, cp * cy, sp], axis=-1)
