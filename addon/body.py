"""The mannequin's skin: a smooth, proportioned seated body lofted along the bones of the rig
and skinned to them with weights blended across the joints. No binary assets.

Every part is a closed tube of cross-sections (superellipses, with front and back depths apart)
whose sizes follow knot tables between the bones' own joints, so the body follows the linkage
it is built on. Parts overlap where they meet (shoulder, hip, knee, head on the neck), as an
artist's mannequin does; the joints that move during a reach (torso on pelvis, neck, head,
clavicles, elbows, wrists) blend their weights over a few centimetres so that bending does not
tear the skin. The upper arm ends in a ball around the shoulder joint, so the arm turns inside
it in any direction.

Sizes are shares of stature, round numbers within the range of adult anthropometric surveys
(chest, waist and hip breadths and depths, limb circumferences, head length and breadth), not
one survey's table. Two limits come from the rest of the add-on: the back stays within the
torso half-depth the backrest is placed by (:data:`~ergoreach.core.envelope.TORSO_HALF_DEPTH`
behind the L5/S1 - suprasternale line, the backrest's recline below L5/S1), and the thigh's top
lies just under the resting fingertips.
"""

from __future__ import annotations

from dataclasses import dataclass

import bmesh
import bpy
import numpy as np
from scipy.interpolate import PchipInterpolator

from ..core.envelope import TORSO_HALF_DEPTH

#: Armature space from the body frame (x right, y forward, z up at L5/S1): the mannequin faces
#: -Y, so its right is -X (the model-to-armature rotation of :data:`convert.Q`).
_ARM_AXES = np.array([-1.0, -1.0, 1.0])
#: How far below L5/S1 the backrest's lower part comes forward: tan of its 15 deg recline.
_BACKREST_SLOPE = 0.27
#: Points around each cross-section and cross-sections along each part.
_AROUND = {"torso": 40, "arm": 20, "thumb": 10, "thigh": 20, "shin": 18, "foot": 16, "head": 32}
_ALONG = {"torso": 56, "arm": 60, "thumb": 8, "thigh": 26, "shin": 22, "foot": 16, "head": 22}


@dataclass(frozen=True)
class BodyShape:
    """One sex's proportions, shares of stature (see the knot tables of :func:`body_mesh`)."""

    hips: float  # half-width of the hips at the greater trochanters
    waist: float  # half-width at the waist
    chest: float  # half-width at the chest (nipple level)
    shoulders: float  # half-width of the torso at the shoulder line (below the acromia)
    neck: float  # radius of the neck
    chest_depth: float  # how far the chest comes forward of the L5/S1 - suprasternale line
    belly: float  # how far the belly comes forward of it
    bust: float  # a bust's (or pectoral's) extra depth
    bust_sigma: float  # and its spread (m/stature)
    arm: float  # scale of the arm's girths
    deltoid: float  # radius of the shoulder ball
    hand: float  # scale of the hand
    thigh: float  # half-width of the thigh at its root
    calf: float  # scale of the shank's girths
    foot: float  # scale of the foot's width
    head: tuple[float, float, float]  # half breadth, half length, half height of the head


SHAPES = {
    "MALE": BodyShape(
        hips=0.118,
        waist=0.086,
        chest=0.098,
        shoulders=0.112,
        neck=0.036,
        chest_depth=0.052,
        belly=0.036,
        bust=0.008,
        bust_sigma=0.030,
        arm=1.0,
        deltoid=0.034,
        hand=1.0,
        thigh=0.050,
        calf=1.0,
        foot=1.0,
        head=(0.047, 0.058, 0.062),
    ),
    "FEMALE": BodyShape(
        hips=0.128,
        waist=0.076,
        chest=0.090,
        shoulders=0.104,
        neck=0.031,
        chest_depth=0.046,
        belly=0.028,
        bust=0.030,
        bust_sigma=0.024,
        arm=0.9,
        deltoid=0.031,
        hand=0.92,
        thigh=0.054,
        calf=0.95,
        foot=0.92,
        head=(0.045, 0.056, 0.060),
    ),
}


def _smoothstep(x, a: float, b: float) -> np.ndarray:
    """0 below ``a``, 1 above ``b``, C1 in between."""
    t = np.clip((np.asarray(x, dtype=float) - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _along(q0: float, q1: float, count: int, ends: float = 0.6) -> np.ndarray:
    """``count`` parameters from ``q0`` to ``q1``, closer together at both ends (where the
    caps round off) by ``ends`` (0: evenly)."""
    u = np.linspace(0.0, 1.0, count)
    return q0 + (q1 - q0) * (u - ends * np.sin(2.0 * np.pi * u) / (2.0 * np.pi))


def _knots(table, at: np.ndarray) -> np.ndarray:
    """Rows ``(q, v1, v2, ...)`` of ``table`` interpolated (monotone cubic) at ``at``: (n, k)."""
    t = np.asarray(table, dtype=float)
    return PchipInterpolator(t[:, 0], t[:, 1:], axis=0)(at)


def _rings(centre, e1, e2, half, front, back, around: int, n=2.0) -> np.ndarray:
    """Cross-sections (R, M, 3): superellipses of exponent ``n`` (scalar or (R,)) about
    ``centre`` (R, 3), ``half`` (R,) along ``e1`` (R, 3) both ways, ``front`` (R,) along ``e2``
    and ``back`` (R,) against it."""
    phi = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    c, s = np.cos(phi), np.sin(phi)
    ex = 2.0 / np.reshape(np.asarray(n, dtype=float), (-1, 1))
    u = np.sign(c) * np.abs(c) ** ex
    v = np.sign(s) * np.abs(s) ** ex
    depth = np.where(s > 0.0, np.asarray(front)[:, None], np.asarray(back)[:, None])
    a = np.asarray(half)[:, None] * u
    return (
        np.asarray(centre)[:, None, :]
        + a[..., None] * np.asarray(e1)[:, None, :]
        + (depth * v)[..., None] * np.asarray(e2)[:, None, :]
    )


def _broadcast(v, count: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, dtype=float), (count, 3))


class _Skin:
    """The body being built, part by part: vertices (body frame, m), faces (local indices)
    and a weight per bone for each vertex."""

    def __init__(self, bone_names: list[str]):
        self.column = {name: i for i, name in enumerate(bone_names)}
        self.parts: list[tuple[np.ndarray, list[np.ndarray], np.ndarray]] = []

    def tube(self, rings: np.ndarray, start, end, weigh) -> None:
        """A closed tube: ``rings`` (R, M, 3) joined in order, capped by the points ``start``
        and ``end``; ``weigh(points (n, 3)) -> {bone: weights (n,)}`` skins it."""
        r, m, _ = rings.shape
        pts = np.vstack([rings.reshape(-1, 3), start, end])
        idx = np.arange(r * m).reshape(r, m)
        nxt = np.roll(idx, -1, axis=1)
        quads = np.stack([idx[:-1], nxt[:-1], nxt[1:], idx[1:]], axis=-1).reshape(-1, 4)
        tri_s = np.stack([np.full(m, r * m), nxt[0], idx[0]], axis=-1)
        tri_e = np.stack([np.full(m, r * m + 1), idx[-1], nxt[-1]], axis=-1)
        w = np.zeros((len(pts), len(self.column)))
        for bone, values in weigh(pts).items():
            w[:, self.column[bone]] += values
        self.parts.append((pts, [quads, tri_s, tri_e], w))

    def mirror(self, first: int, rename: dict[str, str]) -> None:
        """Add the mirror image (x -> -x) of the parts from number ``first`` on, their weights
        moved to the bones ``rename`` names (the right side's to the left's)."""
        cols = [self.column[rename.get(b, b)] for b in self.column]
        for pts, faces, w in self.parts[first:]:
            moved = np.zeros_like(w)
            np.add.at(moved.T, cols, w.T)
            self.parts.append((pts * np.array([-1.0, 1.0, 1.0]), faces, moved))

    def arrays(self):
        """All vertices (n, 3), weights (n, bones), and faces as blocks of equal size."""
        verts, weights, blocks, offset = [], [], [], 0
        for pts, faces, w in self.parts:
            verts.append(pts)
            weights.append(w)
            blocks += [f + offset for f in faces]
            offset += len(pts)
        return np.vstack(verts), np.vstack(weights), blocks


def _joints(bones: dict) -> tuple[dict, np.ndarray]:
    """Each bone's (head, tail) in the body frame (x right, y forward, z up at L5/S1, m) and
    the armature-space origin of that frame."""
    origin = np.asarray(bones["spine"][0], dtype=float)
    out = {}
    for name, (head, tail, *_rest) in bones.items():
        out[name] = (
            (np.asarray(head, float) - origin) * _ARM_AXES,
            (np.asarray(tail, float) - origin) * _ARM_AXES,
        )
    return out, origin


def _torso(skin: _Skin, j: dict, s: float, shape: BodyShape) -> None:
    """Pelvis, trunk and neck in one tube, from the seat up into the head."""
    z_ss = j["spine"][1][2]  # the suprasternale
    z_hip = j["pelvis"][0][2]  # the hip joints, below L5/S1 (< 0)
    z_neck = j["head"][0][2]
    sh = shape
    d = TORSO_HALF_DEPTH
    # t: 0 at L5/S1, 1 at the suprasternale, -1 at the hip joints. Columns: half-width, front
    # and back (y of the surface, shares of stature), superellipse exponent.
    table = [
        (-1.10, 0.050, -0.004, -0.030, 2.2),
        (-1.06, 0.095, 0.016, -0.046, 2.6),
        (-0.95, sh.hips - 0.004, 0.030, -0.054, 2.8),
        (-0.72, sh.hips, 0.036, -0.058, 2.8),
        (-0.42, sh.hips - 0.006, sh.belly + 0.004, -0.064, 2.6),
        (-0.05, 0.5 * (sh.hips + sh.waist) + 0.002, sh.belly, -0.068, 2.5),
        (0.28, sh.waist, sh.belly, -0.066, 2.4),
        (0.50, 0.5 * (sh.waist + sh.chest), 0.5 * (sh.belly + sh.chest_depth), -d + 0.002, 2.5),
        (0.68, sh.chest, sh.chest_depth, -d, 2.6),
        (0.82, sh.chest + 0.006, sh.chest_depth - 0.004, -d, 2.8),
        (0.92, sh.shoulders, sh.chest_depth - 0.016, -d + 0.004, 3.2),
        (0.99, sh.shoulders - 0.010, 0.018, -0.064, 3.0),
        (1.04, 0.4 * sh.shoulders + 0.6 * sh.neck + 0.024, 0.010, -0.060, 2.6),
        (1.09, sh.neck + 0.012, sh.neck - 0.022, -0.026 - sh.neck - 0.002, 2.2),
        (1.14, sh.neck, sh.neck - 0.024, -0.024 - sh.neck, 2.0),
        (1.25, sh.neck - 0.002, sh.neck - 0.026, -0.022 - sh.neck, 2.0),
        (1.34, sh.neck - 0.006, sh.neck - 0.032, -0.018 - sh.neck, 2.0),
        (1.40, 0.012, -0.014, -0.040, 2.0),
    ]
    t = _along(-1.10, 1.40, _ALONG["torso"], ends=0.5)
    z = np.where(t < 0.0, -t * z_hip, t * z_ss)
    k = _knots(table, t)
    w, front, back, n = k[:, 0] * s, k[:, 1] * s, k[:, 2] * s, k[:, 3]
    # The backrest leans back from the seat: below L5/S1 the back keeps in front of it.
    back = np.maximum(back, (-d + _BACKREST_SLOPE * np.maximum(-z / s, 0.0) + 0.002) * s)
    mid = 0.5 * (front + back)
    centre = np.stack([np.zeros_like(z), mid, z], axis=1)
    ex, ey = _broadcast([1.0, 0.0, 0.0], len(z)), _broadcast([0.0, 1.0, 0.0], len(z))
    rings = _rings(centre, ex, ey, w, front - mid, mid - back, _AROUND["torso"], n)
    # The bust (or pectorals): two bumps on the front of the chest.
    x, y, zz = rings[..., 0], rings[..., 1], rings[..., 2]
    z_bust, sig = 0.66 * z_ss, sh.bust_sigma * s
    bump = sh.bust * s * np.exp(-((np.abs(x) - 0.048 * s) ** 2) / (2 * sig**2))
    bump *= np.exp(-((zz - z_bust) ** 2) / (2 * (1.2 * sig) ** 2))
    rings[..., 1] = y + bump * np.clip(
        (y - mid[:, None]) / np.maximum(front - mid, 1e-9)[:, None], 0.0, 1.0
    )
    start = [0.0, mid[0], z[0] - 0.004 * s]
    end = [0.0, mid[-1], z[-1] + 0.003 * s]

    def weigh(p):
        ax, pz = np.abs(p[:, 0]), p[:, 2]
        head = _smoothstep(pz, z_neck - 0.012 * s, z_neck + 0.012 * s)
        # the neck turns its own tube, not the shoulders' tops beside it
        neck = _smoothstep(pz, z_ss - 0.008 * s, z_ss + 0.03 * s)
        neck = neck * (1.0 - _smoothstep(ax, 0.036 * s, 0.06 * s)) * (1.0 - head)
        trunk = 1.0 - head - neck
        clav = _smoothstep(ax, 0.05 * s, 0.095 * s) * _smoothstep(pz, 0.74 * z_ss, 0.93 * z_ss)
        spine = _smoothstep(pz, -0.035 * s, 0.07 * s) * (1.0 - clav)
        right = p[:, 0] > 0.0
        return {
            "head": head,
            "neck": neck,
            "shoulder.R": trunk * clav * right,
            "shoulder.L": trunk * clav * ~right,
            "spine": trunk * spine,
            "pelvis": trunk * (1.0 - clav - spine),
        }

    skin.tube(rings, start, end, weigh)


def _arm(skin: _Skin, j: dict, s: float, shape: BodyShape) -> None:
    """The right arm, hanging straight down as laid out: a ball at the shoulder, upper arm,
    elbow, forearm and a mitten hand (palm backwards, so that it lies palm down on the thigh
    at rest), with a thumb."""
    acromion, elbow = j["upper_arm.R"]
    wrist, tip = j["hand.R"]
    a_z, e_z, w_z, t_z = acromion[2], elbow[2], wrist[2], tip[2]
    g, hd, r0 = shape.arm, shape.hand, shape.deltoid
    ball = a_z - 0.010 * s  # the shoulder ball's centre, a little below the acromion
    # rows: z (m), half-size along x, along y (forward), centre offset along x
    table = np.array(
        [
            (ball + r0 * 0.96 * s, r0 * 0.28 * s, r0 * 0.28 * s, 0.003 * s),
            (ball + r0 * 0.85 * s, r0 * 0.53 * s, r0 * 0.53 * s, 0.003 * s),
            (ball + r0 * 0.55 * s, r0 * 0.84 * s, r0 * 0.84 * s, 0.004 * s),
            (ball, r0 * s, r0 * 0.97 * s, 0.005 * s),
            (a_z - 0.035 * s, 0.96 * r0 * s, 0.94 * r0 * s, 0.004 * s),
            (a_z - 0.07 * s, 0.029 * g * s, 0.030 * g * s, 0.002 * s),
            (0.45 * a_z + 0.55 * e_z, 0.027 * g * s, 0.029 * g * s, 0.0),
            (e_z + 0.035 * s, 0.025 * g * s, 0.025 * g * s, 0.0),
            (e_z + 0.010 * s, 0.024 * g * s, 0.022 * g * s, 0.0),
            (e_z - 0.018 * s, 0.026 * g * s, 0.024 * g * s, 0.0),
            (e_z - 0.045 * s, 0.025 * g * s, 0.022 * g * s, 0.0),
            (w_z + 0.045 * s, 0.021 * g * s, 0.017 * g * s, 0.0),
            (w_z + 0.012 * s, 0.019 * g * s, 0.013 * g * s, 0.0),
            (w_z - 0.006 * s, 0.022 * hd * s, 0.012 * hd * s, 0.0),
            (w_z - 0.030 * s, 0.026 * hd * s, 0.0135 * hd * s, 0.0),
            (w_z - 0.056 * s, 0.025 * hd * s, 0.011 * hd * s, 0.0),
            (w_z - 0.078 * s, 0.022 * hd * s, 0.008 * hd * s, 0.0),
            (t_z + 0.014 * s, 0.019 * hd * s, 0.0065 * hd * s, 0.0),
            (t_z + 0.005 * s, 0.012 * hd * s, 0.005 * hd * s, 0.0),
            (t_z + 0.0012 * s, 0.005 * hd * s, 0.0025 * hd * s, 0.0),
        ]
    )[::-1]  # PCHIP wants increasing z
    z = _along(t_z + 0.0012 * s, ball + r0 * 0.96 * s, _ALONG["arm"], ends=0.4)
    k = _knots(table, z)
    count = len(z)
    centre = np.stack([acromion[0] + k[:, 2], np.zeros(count), z], axis=1)
    ex, ey = _broadcast([1.0, 0.0, 0.0], count), _broadcast([0.0, 1.0, 0.0], count)
    rings = _rings(centre, ex, ey, k[:, 0], k[:, 1], k[:, 1], _AROUND["arm"], 2.1)
    start = [acromion[0], 0.0, t_z]
    end = [acromion[0] + 0.003 * s, 0.0, ball + r0 * s]

    def weigh(p):
        pz = p[:, 2]
        fore = 1.0 - _smoothstep(pz, e_z - 0.02 * s, e_z + 0.02 * s)
        hand = 1.0 - _smoothstep(pz, w_z - 0.012 * s, w_z + 0.01 * s)
        return {"upper_arm.R": 1.0 - fore, "forearm.R": fore - hand, "hand.R": hand}

    skin.tube(rings, start, end, weigh)
    # The thumb: beside the palm on the inner side, along the fingers.
    p0 = np.array([acromion[0] - 0.013 * hd * s, -0.004 * hd * s, w_z - 0.014 * s])
    p1 = np.array([acromion[0] - 0.025 * hd * s, -0.008 * hd * s, w_z - 0.056 * hd * s])
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    q = _along(0.0, 1.0, _ALONG["thumb"], ends=0.5)
    radius = 0.0085 * hd * s * np.sqrt(np.clip(1.0 - ((2.0 * q - 1.0) ** 2), 0.0, 1.0)) ** 0.8
    radius *= 1.0 - 0.2 * q
    e1 = np.cross(axis, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(e1, axis)
    centre = p0 + np.outer(q, p1 - p0)
    rings = _rings(
        centre,
        _broadcast(e1, len(q)),
        _broadcast(e2, len(q)),
        radius,
        radius,
        radius,
        _AROUND["thumb"],
    )
    skin.tube(rings[1:-1], p0, p1, lambda p: {"hand.R": np.ones(len(p))})


def _leg(skin: _Skin, j: dict, s: float, shape: BodyShape, floor: float) -> None:
    """The right leg as laid out: thigh forward on the seat, shank down, foot on the floor."""
    hip, knee = j["thigh.R"]
    ankle = j["shin.R"][1]
    r = shape.thigh
    # rows: q (0 at the hip, 1 at the knee), half-width, top, bottom (shares of stature)
    table = [
        (-0.13, 0.012, 0.012, 0.010),
        (-0.09, 0.75 * r, 0.040, 0.024),
        (-0.05, r, 0.050, 0.030),
        (0.15, r, 0.050, 0.028),
        (0.45, r - 0.004, 0.049, 0.024),
        (0.78, r - 0.010, 0.048, 0.021),
        (0.92, 0.038, 0.043, 0.021),
        (1.02, 0.036, 0.037, 0.026),
        (1.08, 0.030, 0.031, 0.024),
        (1.14, 0.010, 0.012, 0.010),
    ]
    q = _along(-0.13, 1.14, _ALONG["thigh"], ends=0.5)
    k = _knots(table, q) * s
    count = len(q)
    centre = hip + np.outer(q, knee - hip) + np.array([-0.008 * s, 0.0, 0.0])
    ex, ez = _broadcast([1.0, 0.0, 0.0], count), _broadcast([0.0, 0.0, 1.0], count)
    rings = _rings(centre, ex, ez, k[:, 0], k[:, 1], k[:, 2], _AROUND["thigh"], 2.3)
    ends = hip + np.outer([-0.14, 1.15], knee - hip) + np.array([-0.008 * s, 0.0, 0.0])

    def along(p, a, b):
        return (p - a) @ (b - a) / float(np.dot(b - a, b - a))

    def weigh_thigh(p):
        shin = _smoothstep(along(p, hip, knee), 0.95, 1.1)
        return {"thigh.R": 1.0 - shin, "shin.R": shin}

    skin.tube(rings, ends[0], ends[1], weigh_thigh)
    # The shank, from inside the knee to the ankle.
    d = (ankle - knee) / np.linalg.norm(ankle - knee)
    fwd = np.array([0.0, 1.0, 0.0]) - d[1] * d
    fwd /= np.linalg.norm(fwd)
    c = shape.calf
    table = [
        (-0.15, 0.010, 0.010, 0.010),
        (-0.10, 0.026, 0.024, 0.024),
        (0.00, 0.034, 0.031, 0.030),
        (0.14, 0.034 * c, 0.028 * c, 0.037 * c),
        (0.32, 0.033 * c, 0.026 * c, 0.040 * c),
        (0.62, 0.026 * c, 0.021 * c, 0.027 * c),
        (0.90, 0.020 * c, 0.017 * c, 0.018 * c),
        (1.00, 0.021 * c, 0.017 * c, 0.019 * c),
        (1.07, 0.015 * c, 0.012 * c, 0.013 * c),
        (1.11, 0.006, 0.005, 0.005),
    ]
    q = _along(-0.15, 1.11, _ALONG["shin"], ends=0.5)
    k = _knots(table, q) * s
    count = len(q)
    centre = knee + np.outer(q, ankle - knee)
    rings = _rings(
        centre, ex[:count], _broadcast(fwd, count), k[:, 0], k[:, 1], k[:, 2], _AROUND["shin"], 2.1
    )
    tips = knee + np.outer([-0.155, 1.115], ankle - knee)

    def weigh_shin(p):
        foot = _smoothstep(along(p, knee, ankle), 0.92, 1.05)
        return {"shin.R": 1.0 - foot, "foot.R": foot}

    skin.tube(rings, tips[0], tips[1], weigh_shin)
    # The foot: along the floor from the heel to the toes.
    f = shape.foot
    table = [
        (-0.042, 0.010 * f, 0.021, 0.010),
        (-0.036, 0.018 * f, 0.023, 0.019),
        (-0.024, 0.023 * f, 0.028, 0.027),
        (0.000, 0.026 * f, 0.034, 0.033),
        (0.035, 0.031 * f, 0.028, 0.027),
        (0.072, 0.034 * f, 0.018, 0.017),
        (0.095, 0.031 * f, 0.013, 0.012),
        (0.106, 0.022 * f, 0.011, 0.009),
        (0.111, 0.010 * f, 0.010, 0.005),
    ]
    u = _along(-0.042, 0.111, _ALONG["foot"], ends=0.5)
    k = _knots(table, u) * s
    count = len(u)
    centre = np.stack([np.full(count, ankle[0]), ankle[1] + u * s, floor + k[:, 1]], axis=1)
    rings = _rings(centre, ex[:count], ez[:count], k[:, 0], k[:, 2], k[:, 2], _AROUND["foot"], 2.4)
    heel = [ankle[0], ankle[1] - 0.0435 * s, floor + 0.021 * s]
    toe = [ankle[0], ankle[1] + 0.1125 * s, floor + 0.010 * s]
    skin.tube(rings, heel, toe, lambda p: {"foot.R": np.ones(len(p))})


def _ellipsoid(centre, half, rows: int, around: int, shape=None):
    """Rings (rows, around, 3) from the bottom up and the bottom and top points of an egg:
    ``half`` = (x, y, z above the centre, z below it); each ring point moved by
    ``shape(u, x, y) -> (x, y)`` if given (u: 1 at the top, -1 at the bottom)."""
    hx, hy, up, down = half
    theta = np.linspace(np.pi, 0.0, rows + 2)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    u = np.cos(theta)[:, None] * np.ones_like(phi)
    x = np.sin(theta)[:, None] * np.cos(phi) * hx
    y = np.sin(theta)[:, None] * np.sin(phi) * hy
    if shape is not None:
        x, y = shape(u, x, y)
    z = u * np.where(u > 0.0, up, down)
    c = np.asarray(centre, dtype=float)
    return np.stack([x, y, z], axis=-1) + c, c - [0.0, 0.0, down], c + [0.0, 0.0, up]


def _head(skin: _Skin, j: dict, s: float, shape: BodyShape) -> None:
    """The head, a little behind the neck's bones (the ears over the shoulders), its face
    (nose, narrower jaw and chin) forward so that the gaze can be seen; and its ears."""
    top = j["head"][1]
    bx, by, bz = (v * s for v in shape.head)
    centre = np.array([0.0, -0.010 * s, top[2] - 0.94 * bz])

    def egg(u, x, y):
        low = np.maximum(-u, 0.0)
        x = x * (1.0 - 0.2 * low**1.4)
        y = np.where(y < 0.0, y * (1.0 - 0.32 * low**1.2), y * (1.0 - 0.08 * low**2))
        # the forehead and face are flatter than the skull's sides
        y = np.where(y > 0.0, y * (1.0 - 0.06 * (1.0 - np.abs(u))), y)
        return x, y

    rings, bottom, top_pole = _ellipsoid(
        centre, (bx, by, bz, 1.12 * bz), _ALONG["head"], _AROUND["head"], egg
    )
    rigid = lambda p: {"head": np.ones(len(p))}  # noqa: E731
    skin.tube(rings, bottom, top_pole, rigid)
    nose = centre + np.array([0.0, 0.93 * by, -0.22 * bz])
    rings, bottom, top_pole = _ellipsoid(nose, (0.0075 * s, 0.011 * s, 0.016 * s, 0.016 * s), 6, 10)
    skin.tube(rings, bottom, top_pole, rigid)
    for side in (1.0, -1.0):
        ear = centre + np.array([side * 0.96 * bx, -0.006 * s, -0.08 * bz])
        rings, bottom, top_pole = _ellipsoid(
            ear, (0.006 * s, 0.011 * s, 0.017 * s, 0.017 * s), 6, 10
        )
        skin.tube(rings, bottom, top_pole, rigid)


_LEFT = {
    f"{part}.R": f"{part}.L"
    for part in ("shoulder", "upper_arm", "forearm", "hand", "thigh", "shin", "foot")
}


def body_mesh(name: str, bones: dict, stature: float, sex: str, slots: dict) -> bpy.types.Mesh:
    """The mannequin's body for the rest layout ``bones`` (``rig._layout``: name -> (head,
    tail, z axis, parent, connect), armature space, m) of a person of ``stature`` (m) and
    ``sex`` (``'MALE'``/``'FEMALE'``).

    Each vertex carries weights (summing to 1) in a deform layer whose index is the bone's in
    ``list(bones)``; each face the material slot ``slots`` gives its most weighted bone
    (0 for bones it does not name)."""
    names = list(bones)
    shape = SHAPES[sex]
    s = float(stature)
    j, origin = _joints(bones)
    skin = _Skin(names)
    _torso(skin, j, s, shape)
    _head(skin, j, s, shape)
    first = len(skin.parts)
    _arm(skin, j, s, shape)
    _leg(skin, j, s, shape, floor=-origin[2])
    skin.mirror(first, _LEFT)
    verts, weights, blocks = skin.arrays()
    verts = verts * _ARM_AXES + origin
    # Blender keeps what it is given; drop the traces of a blend so each vertex has few bones.
    weights[weights < 1e-3] = 0.0
    weights /= weights.sum(axis=1, keepdims=True)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts.tolist(), [], [f for block in blocks for f in block.tolist()])
    bm = bmesh.new()
    bm.from_mesh(mesh)
    deform = bm.verts.layers.deform.verify()
    bm.verts.ensure_lookup_table()
    rows, cols = np.nonzero(weights)  # row by row, each row's bones in order
    for row, col, w in zip(rows.tolist(), cols.tolist(), weights[rows, cols].tolist()):
        bm.verts[row][deform][col] = w
    bmesh.ops.recalc_face_normals(bm, faces=bm.faces[:])
    bm.to_mesh(mesh)
    bm.free()
    slot_of_bone = np.array([slots.get(n, 0) for n in names])
    slot = np.concatenate([slot_of_bone[weights[b].sum(axis=1).argmax(axis=1)] for b in blocks])
    mesh.polygons.foreach_set("material_index", slot.tolist())
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    mesh.update()
    return mesh
