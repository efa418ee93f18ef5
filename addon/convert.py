"""The one module that converts between core's numpy arrays and Blender data.

Model frame (core): origin L5/S1, X0 the subject's right, Y0 forward, Z0 up. Blender: the
mannequin faces -Y, as Blender characters do, so armature space is the model frame turned
180 degrees about Z and lifted to the pelvis height: ``armature = Q @ model + (0, 0, h)``.

The seven angles live on four pose bones (see :func:`bone_frames_rest` for why these modes):

    spine        Euler ZXY  (t1, 0, -t2)      R01 = Rx(t1) Ry(t2)
    shoulder.R   axis-angle (t3, axis = Z1)   R12 = Rz(t3)
    upper_arm.R  Euler ZXY  (t4, 0, t5)       R23 = Rx(t4) Ry(t5 + 90 deg)
    forearm.R    Euler ZXY  (t7, 0, t6)       R34 = Rz(t7) Ry(t6)
"""

from __future__ import annotations

import math

import numpy as np
from mathutils import Matrix, Vector

from . import ids

#: Model frame -> armature space rotation (the mannequin faces -Y).
Q = np.diag([-1.0, -1.0, 1.0])


def model_to_armature(points: np.ndarray, pelvis_height: float) -> np.ndarray:
    """Model-frame points (..., 3) to armature space (..., 3), metres."""
    return np.asarray(points, dtype=float) @ Q.T + np.array([0.0, 0.0, pelvis_height])


def armature_to_model(points: np.ndarray, pelvis_height: float) -> np.ndarray:
    return (np.asarray(points, dtype=float) - np.array([0.0, 0.0, pelvis_height])) @ Q


def model_to_world_matrix(obj) -> np.ndarray:
    """4x4 matrix taking homogeneous model-frame points of mannequin ``obj`` to world space."""
    m = np.eye(4)
    m[:3, :3] = Q
    m[2, 3] = obj.ergoreach.pelvis_height
    return np.array(obj.matrix_world) @ m


def bone_frames_rest(alpha: float) -> dict[str, np.ndarray]:
    """Rest orientation (3x3, columns = bone X, Y, Z) of each chain bone, in the model frame.

    Each bone's Y runs along its link (Blender's rule); X and Z are chosen so that the paper's
    rotation axes are bone axes: the torso's X is X0 (t1) and its Z is -Y0 (t2 about the tilted
    Y); the upper arm and forearm rest along -Z0 with X = X0 and Z = Y0, so t4 and t7 turn about
    bone X and t5 and t6 about bone Z. The clavicle's axis Z1 is not a bone axis (the clavicle
    is at alpha to the torso), hence axis-angle with the axis locked to Z1 in bone space.
    """
    sa, ca = math.sin(alpha), math.cos(alpha)
    arm = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # columns (1,0,0), (0,0,-1), (0,1,0)
    return {
        ids.SPINE: np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # X0, Z0, -Y0 as columns
        ids.CLAVICLE: np.array([[ca, sa, 0.0], [0, 0, -1], [-sa, ca, 0]]),
        ids.UPPER_ARM: arm,
        ids.FOREARM: arm,
        ids.HAND: arm,
    }


def clavicle_axis(alpha: float) -> tuple[float, float, float]:
    """The torso axis Z1 in the clavicle bone's rest frame."""
    return (-math.sin(alpha), math.cos(alpha), 0.0)


def set_angles(obj, theta) -> None:
    """Pose mannequin ``obj`` at the seven angles ``theta`` (7,) in radians."""
    t = [float(v) for v in np.asarray(theta, dtype=float).ravel()]
    if len(t) != 7:
        raise ValueError(f"need 7 angles, got {len(t)}")
    pb = obj.pose.bones
    pb[ids.SPINE].rotation_euler = (t[0], 0.0, -t[1])
    ax = clavicle_axis(obj.ergoreach.alpha)
    pb[ids.CLAVICLE].rotation_axis_angle = (t[2], *ax)
    pb[ids.UPPER_ARM].rotation_euler = (t[3], 0.0, t[4])
    pb[ids.FOREARM].rotation_euler = (t[6], 0.0, t[5])


def get_angles(obj) -> np.ndarray:
    """The seven angles (7,) rad of mannequin ``obj``'s current pose (not the evaluated one)."""
    pb = obj.pose.bones
    s = pb[ids.SPINE].rotation_euler
    c = pb[ids.CLAVICLE].rotation_axis_angle
    u = pb[ids.UPPER_ARM].rotation_euler
    f = pb[ids.FOREARM].rotation_euler
    return np.array([s[0], -s[2], c[0], u[0], u[2], f[2], f[0]], dtype=float)


#: (bone, data path, array index, sign) of each angle, for keyframes and drivers.
ANGLE_CHANNELS = (
    (ids.SPINE, "rotation_euler", 0, 1.0),
    (ids.SPINE, "rotation_euler", 2, -1.0),
    (ids.CLAVICLE, "rotation_axis_angle", 0, 1.0),
    (ids.UPPER_ARM, "rotation_euler", 0, 1.0),
    (ids.UPPER_ARM, "rotation_euler", 2, 1.0),
    (ids.FOREARM, "rotation_euler", 2, 1.0),
    (ids.FOREARM, "rotation_euler", 0, 1.0),
)


def evaluated_bone_head_world(obj, bone: str, depsgraph) -> np.ndarray:
    """World position (3,) of a pose bone's head after evaluation (animation, constraints)."""
    ev = obj.evaluated_get(depsgraph)
    return np.array(ev.matrix_world @ ev.pose.bones[bone].head, dtype=float)


def matrix_from_numpy(m: np.ndarray) -> Matrix:
    return Matrix([list(map(float, row)) for row in m])


def vector(v) -> Vector:
    return Vector([float(x) for x in v])
