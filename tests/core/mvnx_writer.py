"""A small MVNX writer for tests: segments with points (pos_b) and per-frame poses."""

from __future__ import annotations

import numpy as np


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix (Shepperd's method, enough for tests)."""
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0
    y = np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0
    z = np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    return np.array([w, x, y, z])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def write_mvnx(path, rate, segments, frames, extra_frames=True) -> None:
    """``segments``: list of (label, {point label: pos_b (3,)}); ``frames``: list of
    (positions (S, 3), rotations (S, 3, 3)). Calibration frames are added before the data."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<mvnx version="4" xmlns="http://www.xsens.com/mvn/mvnx">',
             f'<subject label="test" torsoColor="#ea6852" frameRate="{rate}" segmentCount="{len(segments)}">',
             "<segments>"]  # fmt: skip
    for i, (label, points) in enumerate(segments):
        lines.append(f'<segment label="{label}" id="{i + 1}"><points>')
        for pl, pb in points.items():
            lines.append(
                f'<point label="{pl}"><pos_b>{pb[0]:.12f} {pb[1]:.12f} {pb[2]:.12f}</pos_b></point>'
            )
        lines.append("</points></segment>")
    lines.append("</segments>")
    lines.append(f'<frames segmentCount="{len(segments)}">')
    if extra_frames:
        zeros = " ".join(["0"] * (3 * len(segments)))
        ident = " ".join(["1 0 0 0"] * len(segments))
        for t in ("identity", "tpose"):
            lines.append(
                f'<frame time="0" type="{t}"><orientation>{ident}</orientation><position>{zeros}</position></frame>'
            )
    for k, (pos, rots) in enumerate(frames):
        q = " ".join(" ".join(f"{v:.15f}" for v in quat_from_matrix(R)) for R in rots)
        p = " ".join(" ".join(f"{v:.15f}" for v in row) for row in pos)
        lines.append(f'<frame time="{int(k * 1000 / rate)}" index="{k}" type="normal">'
                     f"<orientation>{q}</orientation><position>{p}</position></frame>")  # fmt: skip
    lines += ["</frames>", "</subject>", "</mvnx>"]
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))


XSENS_POINTS = [("Pelvis", ("pRightASI", "pLeftASI")), ("T8", ("pIJ",)), ("RightShoulder", ("pRightAcromion",)),
                ("RightUpperArm", ("jRightElbow",)), ("RightForeArm", ("jRightWrist",))]  # fmt: skip


def landmarks_to_mvnx(path, rate, landmarks: dict, rng: np.random.Generator) -> None:
    """Encode xsens landmarks (label -> (T, 3)) as segment poses with random orientations.

    Single-point segments turn at random every frame; the pelvis (two points) keeps one random
    orientation, since the two ASIS of a synthetic trial do not move relative to each other.
    """
    T = len(next(iter(landmarks.values())))
    R0 = random_rotation(rng)
    centre = (landmarks["pRightASI"][0] + landmarks["pLeftASI"][0]) / 2.0
    offsets = {lab: rng.uniform(-0.1, 0.1, 3) for _, labs in XSENS_POINTS[1:] for lab in labs}
    offsets["pRightASI"] = R0.T @ (landmarks["pRightASI"][0] - centre)
    offsets["pLeftASI"] = R0.T @ (landmarks["pLeftASI"][0] - centre)
    segments = [(seg, {lab: offsets[lab] for lab in labs}) for seg, labs in XSENS_POINTS]
    frames = []
    for t in range(T):
        pos, rots = [centre], [R0]
        for _, labs in XSENS_POINTS[1:]:
            R = random_rotation(rng)
            pos.append(landmarks[labs[0]][t] - R @ offsets[labs[0]])
            rots.append(R)
        frames.append((np.array(pos), np.array(rots)))
    write_mvnx(path, rate, segments, frames)
