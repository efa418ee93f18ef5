"""Building the seated mannequin: an armature whose right-arm chain is the model's linkage,
and a procedural mesh body (:mod:`.body`) skinned to it. No binary assets."""

from __future__ import annotations

import math

import bpy
import numpy as np

from ..core.envelope import TORSO_HALF_DEPTH
from ..core.kinematics import forward_kinematics
from ..core.linkage import Linkage, hand_length
from . import convert, ids
from .body import body_mesh

#: How far the ASIS (the model's L5/S1) sit above the seat when seated, as a share of stature.
ASIS_ABOVE_SEAT = 0.11 / 1.75
#: Drillis & Contini segment lengths (fraction of stature) for the locked parts of the body.
THIGH, SHANK, FOOT, ANKLE_HEIGHT, HIP_WIDTH = 0.245, 0.246, 0.152, 0.039, 0.191
HEAD, NECK = 0.130, 0.052
SKIN = (0.80, 0.62, 0.50, 1.0)


def _bone(arm, name, head, tail, zaxis, parent=None, connect=False):
    """An edit bone from ``head`` to ``tail`` (armature space) with its Z towards ``zaxis``."""
    eb = arm.edit_bones.new(name)
    h = np.asarray(head, float)
    y = np.asarray(tail, float) - h
    length = float(np.linalg.norm(y))
    y = y / length
    z = np.asarray(zaxis, float)
    z = z - np.dot(z, y) * y
    z = z / np.linalg.norm(z)
    eb.head = convert.vector(h)
    eb.tail = convert.vector(h + length * y)
    eb.align_roll(convert.vector(z))
    if parent is not None:
        eb.parent = arm.edit_bones[parent]
        eb.use_connect = connect
    return eb


def _layout(linkage: Linkage, stature: float, seat_height: float) -> tuple[float, dict]:
    """Pelvis height and every bone's (head, tail, z axis, parent) in armature space."""
    s = stature
    h = seat_height + ASIS_ABOVE_SEAT * s
    to_arm = lambda p: convert.model_to_armature(np.asarray(p, float), h)  # noqa: E731
    up = np.array([0.0, 0.0, 1.0])
    fwd = np.array([0.0, -1.0, 0.0])  # the mannequin faces -Y
    joints = forward_kinematics(linkage, np.zeros(7))  # L5S1, SS, acromion, elbow, wrist
    frames = convert.bone_frames_rest(linkage.alpha)
    arm_q = convert.Q

    def chain(name, a, b, parent, connect=True):
        z = arm_q @ frames[name][:, 2]
        return (to_arm(a), to_arm(b), z, parent, connect)

    # The hand bone runs from the wrist to the fingertips along the forearm (the model's hand is
    # rigid with it), as long as the core's hand, so grip points on it are the core's.
    hand_tip = joints[4] + np.array([0.0, 0.0, -hand_length(linkage)])
    bones: dict[str, tuple] = {}
    hip_mid = to_arm([0.0, -0.02 * s, -0.07 * s])
    bones["pelvis"] = (hip_mid, to_arm(joints[0]), fwd, None, False)
    bones[ids.SPINE] = chain(ids.SPINE, joints[0], joints[1], "pelvis")
    bones[ids.CLAVICLE] = chain(ids.CLAVICLE, joints[1], joints[2], ids.SPINE)
    bones[ids.UPPER_ARM] = chain(ids.UPPER_ARM, joints[2], joints[3], ids.CLAVICLE)
    bones[ids.FOREARM] = chain(ids.FOREARM, joints[3], joints[4], ids.UPPER_ARM)
    bones[ids.HAND] = chain(ids.HAND, joints[4], hand_tip, ids.FOREARM)
    neck_top = joints[1] + np.array([0.0, 0.0, NECK * s])
    bones[ids.NECK] = (to_arm(joints[1]), to_arm(neck_top), fwd, ids.SPINE, False)
    bones[ids.HEAD] = (to_arm(neck_top), to_arm(neck_top + [0, 0, HEAD * s]), fwd, ids.NECK, True)
    # The left arm is the right one mirrored (x -> -x), bone frames included, so that the same
    # seven angles drive it (convert.ANGLE_CHANNELS_LEFT).
    mirror = convert.MIRROR
    for right, left, parent in (
        (ids.CLAVICLE, ids.CLAVICLE_L, ids.SPINE),
        (ids.UPPER_ARM, ids.UPPER_ARM_L, ids.CLAVICLE_L),
        (ids.FOREARM, ids.FOREARM_L, ids.UPPER_ARM_L),
        (ids.HAND, ids.HAND_L, ids.FOREARM_L),
    ):
        head, tail, _z, _parent, connect = bones[right]
        z = arm_q @ frames[left][:, 2]
        bones[left] = (head @ mirror, tail @ mirror, z, parent, connect)
    # Legs: thighs horizontal at hip height, shanks down to the ankles, feet on the floor.
    for side, sign in (("L", -1.0), ("R", 1.0)):
        hip = hip_mid + np.array([-sign * HIP_WIDTH * s / 2.0 * 0.9, 0.0, 0.0])
        knee = hip + np.array([0.0, -THIGH * s, 0.0])
        drop = knee[2] - ANKLE_HEIGHT * s
        shank = SHANK * s
        forward = math.sqrt(max(shank**2 - drop**2, 0.0))
        ankle = knee + np.array([0.0, -forward, -min(drop, shank)])
        toe = np.array([ankle[0], ankle[1] - FOOT * s * 0.75, 0.02])
        bones[f"thigh.{side}"] = (hip, knee, up, "pelvis", False)
        bones[f"shin.{side}"] = (knee, ankle, fwd, f"thigh.{side}", True)
        bones[f"foot.{side}"] = (ankle, toe, up, f"shin.{side}", True)
    return h, bones


#: Where the resting arm's fingertips lie: on top of the thigh, 0.8 of the way to the knee
#: (shares of stature, in the arm's own model frame; the thigh of :func:`_layout`).
REST_ON_THIGH = (0.095, -0.02 + 0.8 * THIGH, -0.07 + 0.042 + 0.012)
#: The eye above the head's base (the neck's top), share of stature (the gaze's origin).
EYE_ABOVE_HEAD_BASE = 0.55 * HEAD


def rest_point(stature: float) -> np.ndarray:
    """Model-frame point (m) where a resting arm's fingertips lie, in that arm's own frame (the
    left arm's is mirrored, so the same point serves both)."""
    return np.array(REST_ON_THIGH) * stature


#: Radius (fraction of stature) of each bone's piece of the old capsule body; the body is now
#: :mod:`.body`'s, and only the spine's (the torso half-depth) is still read (demo backrest).
RADIUS = {
    "pelvis": 0.085,
    ids.SPINE: TORSO_HALF_DEPTH,
    "neck": 0.03,
    "head": 0.055,
    ids.CLAVICLE: 0.03,
    "shoulder.L": 0.03,
    ids.UPPER_ARM: 0.026,
    "upper_arm.L": 0.026,
    ids.FOREARM: 0.021,
    "forearm.L": 0.021,
    ids.HAND: 0.017,
    "hand.L": 0.017,
    "thigh.L": 0.042,
    "thigh.R": 0.042,
    "shin.L": 0.03,
    "shin.R": 0.03,
    "foot.L": 0.022,
    "foot.R": 0.022,
}


#: Material slot of each bone's piece of the body: 0 skin, then one per assessed segment, so
#: that the segments can be coloured by their posture zone (see :func:`zone_material`).
ZONE_SEGMENTS = (
    ("trunk", tuple(convert.zone_property(j) for j in ("trunk inclination", "trunk asymmetry")), 0),
    ("upper arm", (convert.zone_property("upper arm elevation"),), 1),
    ("forearm", (convert.zone_property("elbow"),), 1),
    ("upper arm.L", (convert.zone_property("upper arm elevation"),), -1),
    ("forearm.L", (convert.zone_property("elbow"),), -1),
)  # (segment, zone properties, arm: +1 right, -1 left, 0 the trunk)
#: Each arm has its slots, coloured only while it reaches (the keyed reaching hand); the
#: clavicles' part of the body is trunk.
ZONE_SLOT = {
    ids.SPINE: 1,
    ids.CLAVICLE: 1,
    ids.CLAVICLE_L: 1,
    ids.UPPER_ARM: 2,
    ids.FOREARM: 3,
    ids.HAND: 3,
    ids.UPPER_ARM_L: 4,
    ids.FOREARM_L: 5,
    ids.HAND_L: 5,
}
#: Zone colours: acceptable, conditionally acceptable, not recommended.
ZONE_RGB = ((0.30, 0.69, 0.29), (1.0, 0.75, 0.0), (0.89, 0.10, 0.11))


def zone_material(name: str, obj, props: tuple[str, ...], arm: int = 0) -> bpy.types.Material:
    """A material that shows the skin, or with the mannequin's Show Zones on, the worst of the
    posture zones keyed in ``props`` (custom properties of ``obj``) at the current frame. An
    arm's material (``arm`` +1 right, -1 left) shows them only while that arm reaches (the
    keyed ``convert.REACHING_HAND_KEY``): the resting arm keeps its skin.

    Drivers with simple expressions (no Python needed, so they run in background renders) read
    the keyed zones: nothing is computed while drawing."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF") if mat.node_tree else None
    for k in range(3):
        paths = [(mat, "diffuse_color")]
        if bsdf is not None:
            paths.append((bsdf.inputs["Base Color"], "default_value"))
        for owner, path in paths:
            fc = owner.driver_add(path, k)
            drv = fc.driver
            drv.type = "SCRIPTED"
            on = drv.variables.new()
            on.name = "on"
            on.targets[0].id = obj
            on.targets[0].data_path = f'["{convert.SHOW_ZONES_KEY}"]'
            names = []
            for i, prop in enumerate(props):
                v = drv.variables.new()
                v.name = f"z{i}"
                v.targets[0].id = obj
                v.targets[0].data_path = f'["{prop}"]'
                names.append(v.name)
            z = names[0] if len(names) == 1 else f"max({', '.join(names)})"
            g, y, r = (ZONE_RGB[j][k] for j in range(3))
            zone = f"({r} if {z} > 1.5 else ({y} if {z} > 0.5 else {g}))"
            when = "on"
            if arm:
                hand = drv.variables.new()
                hand.name = "hand"
                hand.targets[0].id = obj
                hand.targets[0].data_path = f'["{convert.REACHING_HAND_KEY}"]'
                when = f"on and hand * {arm} > 0"
            drv.expression = f"{zone} if {when} else {SKIN[k]}"
    return mat


def _lock(pb, free_euler=(), axis_angle=False, mode="ZXY") -> None:
    pb.lock_location = (True, True, True)
    pb.lock_scale = (True, True, True)
    if axis_angle:
        pb.rotation_mode = "AXIS_ANGLE"
        pb.lock_rotations_4d = True
        pb.lock_rotation = (True, True, True)  # the axis stays on Z1
        pb.lock_rotation_w = False  # the angle is free
        return
    pb.rotation_mode = mode if free_euler else "XYZ"
    pb.lock_rotation = tuple(i not in free_euler for i in range(3))
    pb.lock_rotation_w = True


#: Over the knee the resting fingertips' track rounds the kneecap: up by this share of stature
#: (and forward by half of it), then down the shin as far in front of it. The hand is rigid
#: with the forearm, so with the fingertips on the shin and the wrist behind the knee its palm
#: went through the knee (4.9 cm into the thigh on a reach to the floor).
KNEE_ROUND = 0.02


def rest_track(linkage: Linkage, stature: float, seat_height: float) -> np.ndarray:
    """The resting fingertips' track (4, 3), a right arm's model frame: the rest point on the
    thigh, above the knee, over the kneecap (:data:`KNEE_ROUND`) and down the shin."""
    h, bones = _layout(linkage, stature, seat_height)
    hip, knee, ankle = convert.armature_to_model(
        np.array([bones["thigh.R"][0], bones["thigh.R"][1], bones["shin.R"][1]]), h
    )
    lift = REST_ON_THIGH[2] * stature - hip[2]  # above the bone
    shin = (ankle - knee) / np.linalg.norm(ankle - knee)
    front = np.array([0.0, -shin[2], shin[1]])  # the shin's front, perpendicular to it
    x = REST_ON_THIGH[0] * stature
    knee_top = np.array([x, knee[1], knee[2] + lift])
    e = KNEE_ROUND * stature
    over = knee_top + np.array([0.0, 0.5 * e, e])
    down_shin = np.array([x, *(ankle[1:] + (lift + e) * front[1:])])
    return np.array([rest_point(stature), knee_top, over, down_shin])


def rest_angles(
    linkage: Linkage, stature: float, seat_height: float, torso=None, limits=None
) -> np.ndarray:
    """Angles (T, 7) of a resting arm (its own model's signs) while the torso takes ``torso``
    (T, 2) (theta1, theta2 in that arm's frame; default upright): fingertips on the thigh,
    sliding toward the knee, over it and down the shin as the torso leans forward
    (:func:`rest_track`)."""
    from ..core.rest_arm import resting_arm, resting_points
    from ..core.rom import default_rom

    t = np.zeros((1, 2)) if torso is None else np.asarray(torso, dtype=float)
    points = resting_points(linkage, t, *rest_track(linkage, stature, seat_height))
    return resting_arm(linkage, t, points, limits or default_rom())


#: The seat heights (m above the floor) a mannequin is built for.
SEAT_HEIGHTS = (0.2, 1.0)


def build_mannequin(
    context,
    linkage: Linkage,
    stature: float,
    sex: str,
    seat_height: float,
    name: str = "Mannequin",
    location=None,
) -> bpy.types.Object:
    """Create the armature and its body at ``location`` (default: the 3D cursor); returns the
    armature object, made active. On any failure nothing is left behind."""
    created: list = []
    try:
        h, bones = _layout(linkage, stature, seat_height)
        arm = bpy.data.armatures.new(name)
        created.append(arm)
        obj = bpy.data.objects.new(name, arm)
        created.append(obj)
        collection = context.collection or context.scene.collection  # the active one
        collection.objects.link(obj)
        cursor = context.scene.cursor
        obj.location = location if location is not None else cursor.location
        if location is None:
            obj.rotation_euler = cursor.matrix.to_euler("XYZ")
        # Built in metres; one scene unit is scale_length metres: scale to the scene's units.
        obj.scale = (1.0 / convert.metres_per_unit(context.scene),) * 3
        props = obj.ergoreach
        props.is_mannequin = True
        props.rig_version = convert.MIRRORED_LEFT_RIG
        props.stature, props.sex, props.seat_height, props.pelvis_height = (
            stature,
            sex,
            seat_height,
            h,
        )
        props.l1, props.l2, props.l3, props.l4, props.alpha = (
            linkage.l1,
            linkage.l2,
            linkage.l3,
            linkage.l4,
            linkage.alpha,
        )
        for o in context.view_layer.objects:
            if o is not None:  # an object just removed, until the view layer updates
                o.select_set(False)
        context.view_layer.objects.active = obj
        obj.select_set(True)
        bpy.ops.object.mode_set(mode="EDIT")
        for bone, (head, tail, z, parent, connect) in bones.items():
            _bone(arm, bone, head, tail, z, parent, connect)
        bpy.ops.object.mode_set(mode="OBJECT")
        for pb in obj.pose.bones:
            _lock(pb)
        _lock(obj.pose.bones[ids.SPINE], free_euler=(0, 2))
        for hand in ids.HANDS:
            table = convert.angle_table(hand)
            _lock(obj.pose.bones[table[2][0]], axis_angle=True)
            _lock(obj.pose.bones[table[3][0]], free_euler=(0, 2))
            _lock(obj.pose.bones[table[5][0]], free_euler=(0, 2))
        for bone in (ids.NECK, ids.HEAD):  # the gaze: pitch about X, then yaw about Y
            _lock(obj.pose.bones[bone], free_euler=(0, 1), mode="XYZ")
        convert.set_angles(obj, np.zeros(7))
        for hand in ids.HANDS:  # both arms rest on the thighs
            convert.set_angles(
                obj, rest_angles(linkage, stature, seat_height)[0], hand, arm_only=True
            )
        convert.sync_limit_constraints(obj)
        mesh = body_mesh(f"{name} body", bones, stature, sex, ZONE_SLOT)
        created.append(mesh)
        body = bpy.data.objects.new(f"{name} body", mesh)
        created.append(body)
        collection.objects.link(body)
        body.parent = obj
        for bone in bones:
            body.vertex_groups.new(name=bone)
        mod = body.modifiers.new("Armature", "ARMATURE")
        mod.object = obj
        mat = bpy.data.materials.new(f"{name} skin")
        created.append(mat)
        mat.diffuse_color = SKIN
        if bpy.app.version < (5, 0, 0):
            mat.use_nodes = True  # always on (and deprecated) from Blender 5.0
        bsdf = mat.node_tree.nodes.get("Principled BSDF")
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = SKIN
        mesh.materials.append(mat)
        for key in (convert.SHOW_ZONES_KEY, *(k for _, ps, _arm in ZONE_SEGMENTS for k in ps)):
            obj[key] = 0
        convert.ensure_hand_property(obj)
        for segment, props, arm in ZONE_SEGMENTS:
            zmat = zone_material(f"{name} {segment}", obj, props, arm)
            created.append(zmat)
            mesh.materials.append(zmat)
        return obj
    except Exception:
        if context.object is not None and context.object.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        remove_blocks(created)
        raise


_COLLECTIONS = (
    (bpy.types.Object, "objects"),
    (bpy.types.Mesh, "meshes"),
    (bpy.types.Armature, "armatures"),
    (bpy.types.Material, "materials"),
    (bpy.types.Action, "actions"),
)


def remove_blocks(blocks) -> None:
    """Delete data-blocks made by a failed operation, newest first; already gone is fine."""
    for block in reversed(list(blocks)):
        try:
            name = block.name
        except ReferenceError:  # freed with its owner already
            continue
        for kind, coll_name in _COLLECTIONS:
            if isinstance(block, kind):
                coll = getattr(bpy.data, coll_name)
                if name in coll and coll[name] == block:
                    coll.remove(block)
                break


def mannequin_blocks(obj) -> list:
    """Everything :func:`build_mannequin` made for ``obj``, for undoing it."""
    blocks = [obj, obj.data]
    for child in obj.children:
        blocks.append(child)
        if child.data is not None:
            blocks.append(child.data)
            blocks.extend(m for m in getattr(child.data, "materials", []) if m is not None)
    return blocks
