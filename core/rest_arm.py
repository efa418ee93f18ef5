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

from .errors import shown
from .kinematics import forward_kinematics, link_frames, wrist_jacobian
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
    linkage: Linkage, torso: ArrayLike, point: ArrayLike, *track: ArrayLike
) -> NDArray[np.float64]:
    """Where the resting fingertips lie (T, 3) as the torso takes ``torso`` (T, 2): on
    ``point`` upright, slid forward by :data:`SLIDE_SHARE` of the shoulder's forward travel
    along the polyline from ``point`` through the points of ``track`` (this arm's model
    frame: along the thigh's top to above the knee, over the knee and then down the shin
    toward the ankle), as a hand on the thigh slides when one leans forward; no farther than
    its last point."""
    tor = np.atleast_2d(np.asarray(torso, dtype=float))
    posture = np.zeros((len(tor), 7))
    posture[:, :2] = tor
    shoulder_y = forward_kinematics(linkage, posture)[:, 2, 1]
    ahead = SLIDE_SHARE * np.maximum(shoulder_y - forward_kinematics(linkage, np.zeros(7))[2, 1], 0)
    corners = np.array([point, *track], dtype=float)
    out = np.broadcast_to(corners[0], (len(tor), 3)).copy()
    left = ahead.copy()
    for a, b in zip(corners[:-1], corners[1:]):
        span = float(np.linalg.norm(b - a))
        go = np.minimum(left, span)
        out += go[:, None] * (b - a) / max(span, 1e-9)
        left -= go
    return out


def gaze_angles(
    linkage: Linkage,
    theta: ArrayLike,
    target: ArrayLike,
    neck: float,
    eye_above_head_base: float,
    rate: float,
    time_constant: float = GAZE_TIME_CONSTANT_S,
    start: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Head (pitch, yaw) (T, 2) rad relative to the torso for postures ``theta`` (T, 7) looking
    at ``target`` (3,) or (T, 3) (model frame). The neck (``neck`` m up the torso axis from the
    suprasternale) turns by the yaw about the torso axis, the head then tilts by the pitch about
    its base, and the eye sits ``eye_above_head_base`` m up the head: the angles put the eye's
    line of sight through the target (:func:`looking_direction`). The line of sight follows in
    the world with a critically damped lag of ``time_constant`` s from where the head looks at
    the first frame, ``start`` (pitch, yaw) relative to its torso (by default straight ahead:
    a bake from the end of another starts where that one's head was), as the head steadies it
    against the torso's motion, led by twice that (the eyes go first, so the lag
    of a steady turn is made up), and the angles stay within
    :data:`GAZE_PITCH_DEG` and :data:`GAZE_YAW_DEG` (a target behind does not flip the yaw from
    one limit to the other). Not part of the paper's model: it moves no other joint."""
    th = np.atleast_2d(np.asarray(theta, dtype=float))
    tgt = np.broadcast_to(np.asarray(target, dtype=float), (len(th), 3))
    if not (math.isfinite(float(rate)) and float(rate) > 0.0):
        raise ValueError(f"rate must be a positive number of frames per second, got {shown(rate)}")
    if not np.all(np.isfinite(tgt)):
        raise ValueError("the gaze target must be finite in every frame")
    r01 = link_frames(th)[:, 0]  # the torso's axes
    base = (linkage.l1 + neck) * r01[:, :, 2]
    d_base = np.einsum("tji,tj->ti", r01, tgt - base)  # from the head's base, torso axes
    pitch, yaw = np.zeros(len(th)), np.zeros(len(th))
    for _ in range(6):  # the eye moves with the head's tilt: a few fixed-point rounds
        sp, cp = np.sin(pitch), np.cos(pitch)
        up = np.stack([sp * np.sin(yaw), -sp * np.cos(yaw), cp], axis=-1)
        d = d_base - eye_above_head_base * up
        pitch = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
        yaw = np.unwrap(np.arctan2(-d[:, 0], d[:, 1]))
    # The head steadies its line of sight in the world (it follows the direction of the target,
    # not the torso's motion): the lag acts on the world pitch and yaw of the line of sight,
    # from where the head looks at the first frame, and the angles are relative to the torso
    # again at the end.
    world = np.einsum("tij,tj->ti", r01, looking_direction(np.column_stack([pitch, yaw])))
    angles = _pitch_yaw(world)
    ahead = r01[0][:, 1] if start is None else r01[0] @ looking_direction(np.atleast_2d(start))[0]
    x = _pitch_yaw(ahead)[0]  # where the head looks at the first frame
    x[1] += 2 * math.pi * round((angles[0, 1] - x[1]) / (2 * math.pi))
    dt = 1.0 / float(rate)
    omega = 1.0 / max(float(time_constant), dt)
    # Exact discretisation of x'' = w^2 (u - x) - 2 w x' for a held u over one step.
    e = math.exp(-omega * dt)
    followed = np.zeros_like(angles)
    v = np.zeros(2)
    # The eyes lead: the follow takes the direction 2 time constants ahead, the lag of a
    # critically damped follow behind a steady turn, so that it arrives with the hand.
    lead = int(round(2.0 * float(time_constant) * float(rate)))
    for t in range(len(th)):
        u = angles[min(t + lead, len(th) - 1)]
        a, b = x - u, v + omega * (x - u)
        x = u + (a + b * dt) * e
        v = (v - omega * b * dt) * e
        followed[t] = x
    out = _pitch_yaw(np.einsum("tji,tj->ti", r01, looking_direction(followed)))
    lo, hi = (
        np.radians([GAZE_PITCH_DEG[0], GAZE_YAW_DEG[0]]),
        np.radians([GAZE_PITCH_DEG[1], GAZE_YAW_DEG[1]]),
    )
    return np.clip(out, lo, hi)


def _pitch_yaw(direction: ArrayLike) -> NDArray[np.float64]:
    """The (pitch, yaw) (T, 2) of unit directions (T, 3): :func:`looking_direction` inverted,
    the yaw unwrapped along the frames."""
    d = np.atleast_2d(np.asarray(direction, dtype=float))
    return np.column_stack(
        [np.arcsin(np.clip(d[:, 2], -1.0, 1.0)), np.unwrap(np.arctan2(-d[:, 0], d[:, 1]))]
    )


def looking_direction(pitch_yaw: ArrayLike) -> NDArray[np.float64]:
    """Unit gaze directions (T, 3) in torso axes for (pitch, yaw) (T, 2): yaw about the torso's
    long axis after pitch about its X."""
    py = np.atleast_2d(np.asarray(pitch_yaw, dtype=float))
    cp, sp = np.cos(py[:, 0]), np.sin(py[:, 0])
    cy, sy = np.cos(py[:, 1]), np.sin(py[:, 1])
    return np.stack([-cp * sy, cp * cy, sp], axis=-1)
