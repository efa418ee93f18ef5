"""A baked reach re-solved on another body: the numbers behind Apply to Character.

A character (a Rigify, MakeHuman / MPFB or Mixamo armature) is read as the model's linkage
(MODEL.md section 1) from five of its joints, in a model frame of its own (origin L5/S1, X0 its
right, Y0 forward, Z0 up):

    L5/S1          head of the torso bone (the lowest bone that turns the upper body)
    suprasternale  head of the clavicle bone (the sternoclavicular end, which the clavicle
                   turns about: the paper's θ3 axis passes through it)
    acromion       head of the upper arm bone
    elbow          head of the forearm bone
    wrist          head of the hand bone

so that its own link lengths and clavicle angle alpha come from its bones
(:func:`~core.markers.angles_from_joints`). The hand follows the mannequin's world-space hand
path: its start is blended from the character's own hand (:func:`blend_start`) so that the
frame count and timing stay the mannequin's and the end is exactly on the path, and the reach is
re-solved with :func:`~core.predict.predict` (stored weights, closed loop, range of motion).

Posing (:func:`bone_basis_rotations`): each link's rotation from the reference pose,
``D_k = R0k(theta) R0k(theta_ref)^T`` (the link frames of :func:`link_frames`), turns every bone
of that link; a bone's own (local) rotation is its link's rotation relative to its parent
link's, ``E^T D_parent^T D_k E``, with ``E`` the bone's orientation in the reference pose
without its own rotation. The whole torso rotation goes to the torso bone, as the model's torso
is one rigid link: spread over several spine bones, the spine would curve, and the shoulder
would land up to a decimetre from where the model puts it (for a 30 degree lean), so the hand
would miss the target.

A left-hand reach is the right-arm model mirrored (x -> -x in the character's model frame,
:data:`MIRROR`): the left chain's joints and the path are mirrored into the model, and the
link rotations mirrored back (``M D M^T`` with an improper ``M``).

Lengths in metres, angles in radians.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ErgoReachError
from .kinematics import link_frames
from .linkage import GRIP_FRACTION, HAND_PER_FOREARM, Linkage
from .markers import angles_from_joints
from .paths import minimum_jerk_profile
from .predict import Prediction, predict
from .rom import RangeOfMotion

#: Reflection of the model's x axis: the left arm as the right-arm model (MODEL.md section 1).
MIRROR = np.diag([-1.0, 1.0, 1.0])
HANDS = ("RIGHT", "LEFT")

#: The chain's roles, named after the mannequin's (and Rigify's) bones without the side:
#: (role, link it turns with, link of its parent), links 0 torso, 1 clavicle, 2 upper arm,
#: 3 forearm (the hand is rigid with the forearm, MODEL.md section 1); -1: the still pelvis.
CHAIN = (
    ("spine", 0, -1),
    ("shoulder", 1, 0),
    ("upper_arm", 2, 1),
    ("forearm", 3, 2),
    ("hand", 3, 3),
)
ROLES = tuple(r for r, _, _ in CHAIN)
SIDES = {"RIGHT": "R", "LEFT": "L"}
SIDED = ROLES[1:]


def role_key(role: str, hand: str) -> str:
    """The bone map's key of ``role`` for ``hand``: ``spine`` alone, else ``upper_arm.R`` etc."""
    return role if role == "spine" else f"{role}.{SIDES[hand]}"


MAP_KEYS = ("spine",) + tuple(f"{r}.{s}" for s in ("R", "L") for r in SIDED)


@dataclass(frozen=True)
class Switch:
    """A custom property a rig needs set for its posed bones to drive it (Rigify's arm
    ``IK_FK`` = 1: the arm follows its FK controls), keyed with the reach; ``side`` 'R', 'L'
    or '' (both)."""

    bone: str
    prop: str
    value: float
    side: str = ""


@dataclass(frozen=True)
class BoneMap:
    """Which bone of a character plays each role of the chain (:data:`MAP_KEYS`: ``spine``,
    ``shoulder.R``, ``upper_arm.R``, ``forearm.R``, ``hand.R`` and the ``.L`` ones).

    A map's bone name also matches a bone with any ``prefix:`` (Mixamo's ``mixamorig:``)."""

    name: str
    bones: dict[str, str]
    switches: tuple[Switch, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ErgoReachError("a bone map needs a name")
        if not isinstance(self.bones, dict):
            raise ErgoReachError(f"bone map {self.name}: bones must be a role -> bone name table")
        unknown = sorted(set(self.bones) - set(MAP_KEYS))
        if unknown:
            raise ErgoReachError(
                f"bone map {self.name}: unknown role(s) {', '.join(unknown)}; "
                f"roles: {', '.join(MAP_KEYS)}"
            )
        bad = [k for k, v in self.bones.items() if not isinstance(v, str) or not v.strip()]
        if bad:
            raise ErgoReachError(f"bone map {self.name}: role(s) {', '.join(bad)} need a bone name")

    def chain(self, hand: str) -> dict[str, str | None]:
        """Role -> bone name (None where the map has none) for one hand, in chain order."""
        return {r: self.bones.get(role_key(r, hand)) for r in ROLES}

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "bones": dict(self.bones),
            "switches": [
                {"bone": s.bone, "property": s.prop, "value": s.value, "side": s.side}
                for s in self.switches
            ],
        }

    @classmethod
    def from_dict(cls, data: object, where: str = "bone map") -> BoneMap:
        if not isinstance(data, dict):
            raise ErgoReachError(f"{where}: each bone map must be an object")
        name = data.get("name")
        bones = data.get("bones")
        switches = []
        for s in data.get("switches", []) or []:
            try:
                switches.append(
                    Switch(
                        str(s["bone"]),
                        str(s["property"]),
                        float(s["value"]),
                        str(s.get("side", "")),
                    )
                )
            except (KeyError, TypeError, ValueError):
                raise ErgoReachError(
                    f"{where} {name!r}: a switch needs bone, property and a number value"
                ) from None
        return cls(
            name if isinstance(name, str) else "",
            bones if isinstance(bones, dict) else None,  # type: ignore[arg-type]
            tuple(switches),
            str(data.get("description", "")),
        )


def _sided(stem: dict[str, tuple[str, str]]) -> dict[str, str]:
    """Both sides' roles from ``{role: (right name, left name)}``."""
    out: dict[str, str] = {}
    for role, (right, left) in stem.items():
        out[f"{role}.R"], out[f"{role}.L"] = right, left
    return out


_RIGIFY_ARM = {r: (f"{r}.R", f"{r}.L") for r in SIDED}
#: The presets. Bone names: Rigify's human metarig (Blender's Rigify add-on) and the rig it
#: generates (FK controls ``upper_arm_fk.R`` ..., the arm switched to FK by ``IK_FK`` on
#: ``upper_arm_parent.R``; its upper body bends at the chest pivot ``spine_fk.002``, the
#: metarig's spine.002 joint, so the model's L5/S1 sits there), MakeHuman / MPFB's default
#: skeleton (``spine05`` ... ``spine01``, ``clavicle``, ``upperarm01``, ``lowerarm01``,
#: ``wrist``; ``shoulder01``, ``upperarm02`` and ``lowerarm02`` follow their parents) and
#: Mixamo's (``Spine``, ``RightShoulder``, ``RightArm``, ``RightForeArm``, ``RightHand``, with
#: any ``mixamorig:`` prefix).
PRESETS: dict[str, BoneMap] = {
    "RIGIFY_METARIG": BoneMap(
        "RIGIFY_METARIG",
        {"spine": "spine", **_sided(_RIGIFY_ARM)},
        description="Rigify's human metarig",
    ),
    "RIGIFY": BoneMap(
        "RIGIFY",
        {
            "spine": "spine_fk.002",
            **_sided(
                {
                    "shoulder": ("shoulder.R", "shoulder.L"),
                    "upper_arm": ("upper_arm_fk.R", "upper_arm_fk.L"),
                    "forearm": ("forearm_fk.R", "forearm_fk.L"),
                    "hand": ("hand_fk.R", "hand_fk.L"),
                }
            ),
        },
        (
            Switch("upper_arm_parent.R", "IK_FK", 1.0, "R"),
            Switch("upper_arm_parent.L", "IK_FK", 1.0, "L"),
        ),
        description="A rig generated by Rigify from its human metarig (FK arm)",
    ),
    "MPFB": BoneMap(
        "MPFB",
        {
            "spine": "spine05",
            **_sided(
                {
                    "shoulder": ("clavicle.R", "clavicle.L"),
                    "upper_arm": ("upperarm01.R", "upperarm01.L"),
                    "forearm": ("lowerarm01.R", "lowerarm01.L"),
                    "hand": ("wrist.R", "wrist.L"),
                }
            ),
        },
        description="MakeHuman / MPFB's default skeleton",
    ),
    "MIXAMO": BoneMap(
        "MIXAMO",
        {
            "spine": "Spine",
            **_sided(
                {
                    "shoulder": ("RightShoulder", "LeftShoulder"),
                    "upper_arm": ("RightArm", "LeftArm"),
                    "forearm": ("RightForeArm", "LeftForeArm"),
                    "hand": ("RightHand", "LeftHand"),
                }
            ),
        },
        description="Mixamo's skeleton (any mixamorig: prefix)",
    ),
}

FORMAT = "ergoreach-bone-maps"
VERSION = 1
MAX_FILE_BYTES = 16 * 2**20


def save_bone_maps(path: str | Path, maps: list[BoneMap]) -> None:
    """Write bone maps to a JSON file (the user's ``bone_maps.json``)."""
    data = {"format": FORMAT, "version": VERSION, "maps": [m.as_dict() for m in maps]}
    try:
        Path(path).write_text(json.dumps(data, indent=2), encoding="utf-8")
    except OSError as exc:
        raise ErgoReachError(f"cannot write {path}: {exc.strerror or exc}") from None


def load_bone_maps(path: str | Path) -> list[BoneMap]:
    """Read a bone maps JSON file; a clear error names what is wrong with it."""
    p = Path(path)
    try:
        if p.stat().st_size > MAX_FILE_BYTES:
            raise ErgoReachError(f"{p.name}: larger than 16 MiB: not a bone maps file")
        data = json.loads(p.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise ErgoReachError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ErgoReachError(f"{p.name}: not a bone maps JSON file ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ErgoReachError(f'{p.name}: not an ErgoReach bone maps file (no "format": "{FORMAT}")')
    items = data.get("maps", [])
    if not isinstance(items, list):
        raise ErgoReachError(f'{p.name}: "maps" must be a list')
    return [BoneMap.from_dict(m, p.name) for m in items]


def resolve_bones(bone_map: BoneMap, hand: str, names: list[str]) -> dict[str, str]:
    """Role -> the character's bone for ``hand``, matching a map's name exactly or after any
    ``prefix:``; the other arm's upper arm too (``other_upper_arm``: it gives the character's
    left-right axis). Raises :class:`ErgoReachError` naming every missing bone and the map."""
    if hand not in HANDS:
        raise ErgoReachError(f"hand {hand!r}: use RIGHT or LEFT")
    other = "LEFT" if hand == "RIGHT" else "RIGHT"
    wanted = {**bone_map.chain(hand), "other_upper_arm": bone_map.chain(other)["upper_arm"]}
    present = set(names)
    by_suffix: dict[str, list[str]] = {}
    for n in names:
        if ":" in n:
            by_suffix.setdefault(n.rsplit(":", 1)[1], []).append(n)
    out: dict[str, str] = {}
    missing = []
    for role, name in wanted.items():
        key = role_key(role, hand) if role in ROLES else role_key("upper_arm", other)
        if name is None:
            missing.append(f"{key} (not in the map)")
        elif name in present:
            out[role] = name
        elif len(by_suffix.get(name, [])) == 1:
            out[role] = by_suffix[name][0]
        else:
            missing.append(f"{name} ({key})")
    if missing:
        raise ErgoReachError(
            f"the character has no bone(s) {', '.join(missing)} of bone map {bone_map.name}: "
            "pick the map of its skeleton or save one with its bone names"
        )
    return out


# --- frames and link rotations ---------------------------------------------------------------


def model_frame(
    origin: ArrayLike,
    right_acromion: ArrayLike,
    left_acromion: ArrayLike,
    up: ArrayLike = (0.0, 0.0, 1.0),
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A character's model frame in world space: ``(origin (3,), C (3, 3))`` with columns
    X0 (its right: left acromion to right acromion, made perpendicular to ``up``), Y0 = Z0 x X0
    (forward) and Z0 = ``up``."""
    z = np.asarray(up, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.asarray(right_acromion, dtype=float) - np.asarray(left_acromion, dtype=float)
    x = x - np.dot(x, z) * z
    n = float(np.linalg.norm(x))
    if n < 1e-9:
        raise ErgoReachError(
            "the character's shoulders are one above the other: its left-right axis is unknown"
        )
    x = x / n
    return np.asarray(origin, dtype=float), np.column_stack([x, np.cross(z, x), z])


def link_rotations(theta: ArrayLike, theta_ref: ArrayLike) -> NDArray[np.float64]:
    """Each link's rotation (T, 4, 3, 3), base frame, from the posture ``theta_ref`` (7,) to
    each of ``theta`` (T, 7): ``D_k = R0k(theta) R0k(theta_ref)^T``."""
    now = link_frames(theta)
    ref = link_frames(np.asarray(theta_ref, dtype=float)[None, :])[0]
    return np.einsum("tkij,klj->tkil", now, ref)


def bone_basis_rotations(D: ArrayLike, M: ArrayLike, E: ArrayLike) -> NDArray[np.float64]:
    """The local rotation (T, 5, 3, 3) of each chain bone (:data:`CHAIN` order) that turns it
    with its link: ``E_b^T D'_parent^T D'_k E_b`` with ``D' = M D M^T`` the link rotations in
    armature space.

    ``D`` (T, 4, 3, 3) from :func:`link_rotations`; ``M`` (3, 3) model frame to armature space
    (improper for a mirrored, left-hand model); ``E`` (5, 3, 3) each bone's armature-space
    orientation in the reference pose without its own rotation (its pose matrix times its
    local rotation's inverse). A bone's new local rotation is this times its reference one."""
    d = np.asarray(D, dtype=float)
    m = np.asarray(M, dtype=float)
    e = np.asarray(E, dtype=float)
    arm = np.einsum("ij,tkjl,ml->tkim", m, d, m)  # M D M^T per frame and link
    eye = np.broadcast_to(np.eye(3), (len(d), 3, 3))
    out = np.empty((len(d), len(CHAIN), 3, 3))
    for b, (_role, k, parent) in enumerate(CHAIN):
        rel = arm[:, k] if parent < 0 else np.swapaxes(arm[:, parent], 1, 2) @ arm[:, k]
        if parent == k:
            rel = eye
        out[:, b] = e[b].T @ rel @ e[b]
    return out


# --- the reach on the character -----------------------------------------------------------------


def blend_start(path: ArrayLike, hand0: ArrayLike) -> NDArray[np.float64]:
    """The path (T, 3) started from ``hand0`` (3,) instead of its first point: the offset
    ``hand0 - path[0]`` fades out along a minimum-jerk ramp, ``path[t] + (1 - s(t)) (hand0 -
    path[0])``, so the frame count and timing stay and the last point is exactly the path's."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 1:
        raise ErgoReachError(f"hand path must have shape (T, 3) with T >= 1, got {p.shape}")
    s = minimum_jerk_profile(len(p)) if len(p) > 1 else np.ones(1)
    return np.asarray(p + np.outer(1.0 - s, np.asarray(hand0, dtype=float) - p[0]), dtype=float)


def character_hand_length(wrist: ArrayLike, tips: ArrayLike, forearm: float) -> tuple[float, str]:
    """The character's hand length (m) and where it came from: the farthest of ``tips`` (N, 3),
    the tails of its hand bone's descendants (the fingers), from the wrist; without fingers
    (a hand bone alone is often only the palm) Drillis & Contini's proportion of its forearm."""
    t = np.asarray(tips, dtype=float).reshape(-1, 3)
    if len(t):
        return float(np.max(np.linalg.norm(t - np.asarray(wrist, dtype=float), axis=1))), "fingers"
    return HAND_PER_FOREARM * forearm, "Drillis & Contini's share of its forearm (no finger bones)"


@dataclass(frozen=True)
class Retarget:
    """A reach re-solved on a character.

    ``linkage`` the character's (its wrist as end point), ``grip_linkage`` with the grip point
    as end point; ``theta_ref`` (7,) its reference pose's angles; ``path`` (T, 3) the hand
    path it was given (blended start), m; ``prediction`` the solved reach; ``rotations``
    (T, 4, 3, 3) the link rotations from the reference pose."""

    linkage: Linkage
    grip_linkage: Linkage
    grip_offset: float
    theta_ref: NDArray[np.float64]
    path: NDArray[np.float64]
    prediction: Prediction
    rotations: NDArray[np.float64]
    warnings: tuple[str, ...] = field(default=())

    @property
    def final_error(self) -> float:
        """Distance (m) of the grip point from the path's end at the last frame."""
        return self.prediction.final_error


def retarget_reach(
    joints: ArrayLike,
    theta0: ArrayLike,
    path: ArrayLike,
    weights: ArrayLike,
    *,
    grip: str = "palm",
    hand_length: float | None = None,
    closed_loop: bool = True,
    limits: RangeOfMotion | None = None,
) -> Retarget:
    """Re-solve a reach on a character.

    ``joints`` (5, 3): the character's L5/S1, suprasternale, acromion, elbow and wrist in its
    model frame (m) in its reference pose; ``theta0`` (7,) the start posture (the mannequin's);
    ``path`` (T, 3) the grip point's path in the character's model frame (m); ``weights`` 7
    (inf: held); ``grip`` the grip point ('wrist', 'palm', 'fingertips') as a share of
    ``hand_length`` (m; default the Drillis & Contini proportion). The start of the path is
    blended from the character's own grip point at ``theta0`` (:func:`blend_start`). A target
    out of reach (or out of the range of motion) is stopped short of, with a warning: the
    prediction's ``final_error`` says by how much."""
    from .kinematics import wrist_position

    j = np.asarray(joints, dtype=float)
    if j.shape != (5, 3) or not np.all(np.isfinite(j)):
        raise ErgoReachError(f"joints must be 5 finite points (5, 3), got shape {j.shape}")
    # The reference pose's branch nearest the zero posture: at a straight, level arm (a
    # T-pose) that puts the elbow's hinge where anatomy has it (forearm swings forward).
    theta_ref, L = angles_from_joints(j[None])
    key = str(grip).strip().lower()
    if key not in GRIP_FRACTION:
        raise ErgoReachError(f"grip {grip!r} is not one of {', '.join(GRIP_FRACTION)}")
    hand = HAND_PER_FOREARM * L.l4 if hand_length is None else float(hand_length)
    offset = GRIP_FRACTION[key] * hand
    LG = replace(L, l4=L.l4 + offset)
    th0 = np.asarray(theta0, dtype=float)
    blended = blend_start(path, wrist_position(LG, th0))
    pred = predict(
        LG, th0, blended, weights, closed_loop=closed_loop, on_unreachable="clamp", limits=limits
    )
    rot = link_rotations(pred.theta, theta_ref[0])
    return Retarget(L, LG, offset, theta_ref[0], blended, pred, rot, pred.warnings)
