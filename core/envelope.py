"""Reach envelopes: where a body's grip point can go within its range of motion.

Method: sample the angle space uniformly within the limits (seeded), with the torso still
(theta1-theta3 held at the seated zero) or free, take the grip point of every sample by forward
kinematics, then solve for the farthest grip point in each of :data:`SUPPORT_DIRECTIONS`
directions spread evenly over the sphere (projected gradient ascent within the limits, from the
sample farthest that way, then again from the best of the neighbouring directions' ends), and
wrap the samples' hull and those points in their convex hull (scipy's Qhull): a closed
triangle mesh and its volume. Samples alone fall short of the boundary, which the arm reaches
only with the elbow at its straightest and, with the torso free, the trunk at its limits,
where few uniform samples lie: 20,000 of them missed 5.8% of the volume with the torso still
and 27% with it free, and fell up to 25 mm (still) and 194 mm (free) short of the farthest
grip point in 12 directions (1.75 m body, default range of motion). With the solved points,
in 300 directions against a multi-start L-BFGS-B, the hull misses the farthest grip point by
at most 1.9 mm (still) and 3.1 mm (free; one ascent per direction, without the neighbours'
restarts, stopped in local maxima up to 18 mm short), and the volume is 0.4% below that with
4,000 directions (the flat facets between the points). The hull is the outer boundary a
designer places controls inside; it also covers
the few hollows of the true set (near the shoulder, where the elbow cannot fold further), so it
says where the hand cannot go, not that every inside point is reachable.

The maximum forward reach at shoulder height is solved directly rather than read off the
samples: the largest forward (Y0) distance of the grip point at the height of the acromion
(upright zero posture), by bounded SLSQP from seeded starts within the limits.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

from .errors import ErgoReachError, shown, whole_number
from .kinematics import forward_kinematics, wrist_jacobian, wrist_position
from .linkage import Linkage, grip_linkage
from .rom import RangeOfMotion

TORSO_MODES = ("still", "free")

#: Half the torso's depth, as a share of stature: from the back to the torso line (the
#: mannequin's torso is a capsule of this radius). Published forward reaches are measured from
#: the back against a wall, so ours are compared from there.
TORSO_HALF_DEPTH = 0.075
#: ANSUR II (Gordon et al. 2014, 2012 Anthropometric Survey of U.S. Army Personnel, NATICK/TR-
#: 15/007), dimension "thumbtip reach" (wall, shoulder blades against it, to the tip of the
#: thumb, arm forward at shoulder height), with the survey's stature at the same percentile:
#: (sex, percentile) -> (stature m, thumbtip reach m).
ANSUR_II_THUMBTIP_REACH = {
    ("FEMALE", 5): (1.525, 0.674),
    ("MALE", 50): (1.755, 0.811),
    ("MALE", 95): (1.870, 0.886),
}


def wall_reach(forward_from_acromion_m: float, stature: float) -> float:
    """A forward reach from the acromion (m) as measured from a wall at the back (m)."""
    return forward_from_acromion_m + TORSO_HALF_DEPTH * stature


@dataclass(frozen=True)
class Envelope:
    """``vertices`` (V, 3) m and ``faces`` (F, 3) vertex indices (outward), model frame;
    ``volume_m3``; ``max_forward_m`` (from the acromion of the upright zero posture, forward,
    at its height); ``samples`` postures drawn."""

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    volume_m3: float
    max_forward_m: float
    samples: int
    torso: str
    grip: str

    def as_dict(self) -> dict:
        return {
            "torso": self.torso,
            "grip": self.grip,
            "samples": self.samples,
            "volume_m3": self.volume_m3,
            "max_forward_m": self.max_forward_m,
            "vertices": len(self.vertices),
            "faces": len(self.faces),
        }

    def write_obj(self, path) -> None:
        """Wavefront OBJ in the model frame (metres; X right, Y forward, Z up)."""
        lines = [f"# ErgoReach reach envelope, torso {self.torso}, grip {self.grip}"]
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in self.vertices]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in self.faces]
        from pathlib import Path

        try:
            Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
        except OSError as exc:
            raise ErgoReachError(f"cannot write {path}: {exc.strerror or exc}") from None


#: Directions in which the envelope's farthest grip points are solved for (see the module
#: docstring), and the ascent's steps; then rounds of restarts from the neighbouring
#: directions' postures (:func:`support_points`), their count and steps. About 0.8 s per
#: envelope here.
SUPPORT_DIRECTIONS, SUPPORT_STEPS = 1000, 100
NEIGHBOURS, NEIGHBOUR_ROUNDS, NEIGHBOUR_STEPS = 12, 3, 60


def fibonacci_sphere(n: int) -> NDArray[np.float64]:
    """``n`` unit vectors (n, 3) spread evenly over the sphere (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    turn = math.pi * (1.0 + math.sqrt(5.0)) * i
    return np.stack([r * np.cos(turn), r * np.sin(turn), z], axis=1)


def support_postures(
    chain: Linkage,
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    starts: NDArray[np.float64],
    directions: NDArray[np.float64],
    steps: int = SUPPORT_STEPS,
) -> NDArray[np.float64]:
    """For each direction ``d`` (m, 3), a posture (m, 7) within ``lo..hi`` (rad, 7 each; equal
    bounds hold an angle) that maximises ``d . p`` (``p`` the grip point) locally, found from
    the posture ``starts`` (m, 7) by projected gradient ascent, all directions at once: a step
    of ``J^T d`` clipped to the limits, its length grown by 1.5 where it gains and cut by 0.3
    where it does not."""
    x = np.clip(np.asarray(starts, dtype=float), lo, hi)
    d = np.asarray(directions, dtype=float)
    value = np.sum(wrist_position(chain, x) * d, axis=1)
    length = np.full(len(x), 0.5)  # rad per m of the gradient
    for _ in range(steps):
        grad = np.einsum("mai,ma->mi", wrist_jacobian(chain, x), d)
        trial = np.clip(x + length[:, None] * grad, lo, hi)
        v = np.sum(wrist_position(chain, trial) * d, axis=1)
        gain = v > value
        x[gain], value[gain] = trial[gain], v[gain]
        length = np.where(gain, 1.5 * length, 0.3 * length)
    return x


def support_points(
    chain: Linkage,
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    starts: NDArray[np.float64],
    directions: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The farthest grip points (m', 3) in ``directions`` (m, 3): :func:`support_postures` from
    ``starts``, then :data:`NEIGHBOUR_ROUNDS` rounds in which each direction starts again from
    the best, in its own direction, of its :data:`NEIGHBOURS` nearest directions' postures (an
    ascent that stopped in a local maximum takes a neighbour's better one); every round's
    points."""
    d = np.asarray(directions, dtype=float)
    x = support_postures(chain, lo, hi, starts, d)
    p = wrist_position(chain, x)
    out = [p]
    near = np.argsort(-(d @ d.T), axis=1, kind="stable")[:, : NEIGHBOURS + 1]  # itself first
    rows = np.arange(len(d))
    for _ in range(NEIGHBOUR_ROUNDS):
        best = near[rows, np.argmax(np.einsum("mka,ma->mk", p[near], d), axis=1)]
        x = support_postures(chain, lo, hi, x[best], d, NEIGHBOUR_STEPS)
        p = wrist_position(chain, x)
        out.append(p)
    return np.vstack(out)


def _bounds(limits: RangeOfMotion, torso: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The angles' bounds (7,) each, the envelope's postures are sampled and solved within:
    the limits, with the torso's three angles held upright (0, or the limit nearest it) when
    it is still."""
    lo, hi = np.array(limits.lower, dtype=float), np.array(limits.upper, dtype=float)
    if torso == "still":
        lo[:3] = hi[:3] = np.clip(0.0, lo[:3], hi[:3])
    return lo, hi


def _sample(limits: RangeOfMotion, torso: str, n: int, rng) -> NDArray[np.float64]:
    lo, hi = _bounds(limits, torso)
    return lo + (hi - lo) * rng.random((n, 7))


def max_forward_reach(
    linkage: Linkage,
    limits: RangeOfMotion,
    torso: str = "still",
    grip: str = "wrist",
    starts: int = 8,
    rng=0,
) -> float:
    """Largest forward distance (m) of the grip point ahead of the acromion, at the acromion's
    upright height, within ``limits``."""
    chain = grip_linkage(linkage, grip)
    shoulder = forward_kinematics(linkage, np.zeros(7))[2]
    lo, hi = _bounds(limits, torso)
    gen = np.random.default_rng(rng)
    best = -math.inf
    x0s = [np.clip(np.radians([0, 0, 0, 90, 0, 0, 0]), lo, hi)]
    x0s += [lo + (hi - lo) * gen.random(7) for _ in range(starts - 1)]
    cons = {
        "type": "eq",
        "fun": lambda th: wrist_position(chain, th)[2] - shoulder[2],
        "jac": lambda th: wrist_jacobian(chain, th)[2],
    }
    for x0 in x0s:
        with warnings.catch_warnings():  # SLSQP notes when it clips a trial step to the bounds
            warnings.simplefilter("ignore", RuntimeWarning)
            res = minimize(
                lambda th: -wrist_position(chain, th)[1],
                x0,
                jac=lambda th: -wrist_jacobian(chain, th)[1],
                bounds=list(zip(lo, hi)),
                constraints=[cons],
                method="SLSQP",
                options={"maxiter": 300, "ftol": 1e-10},
            )
        p = wrist_position(chain, res.x)
        if abs(p[2] - shoulder[2]) < 1e-4 and p[1] > best:
            best = float(p[1])
    if not math.isfinite(best):
        raise ErgoReachError(
            "within this range of motion the grip point never reaches shoulder height: widen the "
            "limits (shoulder flexion theta4, elbow theta7) to measure a forward reach"
        )
    return best - float(shoulder[1])


def reach_envelope(
    linkage: Linkage,
    limits: RangeOfMotion,
    torso: str = "still",
    grip: str = "wrist",
    samples: int = 20000,
    rng=0,
) -> Envelope:
    """The reach envelope (see the module docstring); ``samples`` seeded postures."""
    if torso not in TORSO_MODES:
        raise ErgoReachError(f"torso {torso!r} is not one of {', '.join(TORSO_MODES)}")
    if not whole_number(samples) or not 200 <= samples <= 2_000_000:
        raise ErgoReachError(f"samples={shown(samples)}: use a whole number from 200 to 2000000")
    samples = int(samples)
    gen = np.random.default_rng(rng)
    th = _sample(limits, torso, samples, gen)
    chain = grip_linkage(linkage, grip)
    pts = wrist_position(chain, th)
    outer = ConvexHull(pts).vertices  # the farthest sample in any direction is one of these
    directions = fibonacci_sphere(SUPPORT_DIRECTIONS)
    lo, hi = _bounds(limits, torso)
    first = outer[np.argmax(pts[outer] @ directions.T, axis=0)]
    pts = np.vstack([pts[outer], support_points(chain, lo, hi, th[first], directions)])
    hull = ConvexHull(pts)
    verts = pts[hull.vertices]
    remap = -np.ones(len(pts), dtype=np.int64)
    remap[hull.vertices] = np.arange(len(hull.vertices))
    faces = remap[hull.simplices]
    # Qhull's simplices are not consistently oriented: turn each to face away from the centre.
    centre = verts.mean(axis=0)
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    normal = np.cross(b - a, c - a)
    flip = np.sum(normal * (a - centre), axis=1) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    fwd = max_forward_reach(linkage, limits, torso, grip, rng=gen.integers(1 << 31))
    return Envelope(verts, faces, float(hull.volume), fwd, samples, torso, grip)
