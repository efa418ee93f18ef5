"""The body against the scene: the objects a baked reach takes the mannequin through.

The paper's model sees no scene, and neither does the prediction: a reach from the thigh to
the desk takes the hand up through the desk top, a reach to the floor under the desk takes the
head through it. After a bake, :func:`scene_contacts` evaluates the mannequin's skin at every
baked frame and tests it against the scene's other visible geometry (meshes, curves, text and
collection instances, evaluated with their modifiers): the two surfaces crossing (BVH overlap,
``mathutils.bvhtree``) and, for a closed object, the skin inside it or the object inside the
skin.

Not tested: the seated lower body (pelvis, thighs, shins, feet: the reach does not move it, and
it sits on the seat), the target itself and its children, other mannequins and what belongs to
them, objects farther than :data:`NEAR_SHARE` of stature from L5/S1, and the reaching hand in
the frames where its grip point is within :data:`TOUCH_SHARE` of stature of the path's start or
end (it holds, presses or touches what it reaches, or what it left). The skin less than
:data:`TOUCH_DEPTH_M` inside a closed object is a touch, not a pass; an object that is not
closed has no inside, so any crossing counts. The scene is taken as it stands at the reach's
first frame (furniture that moves during the reach is not followed; a mannequin that moves is).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from . import ids

#: Bones of the seated lower body, which a reach does not move (their skin sits on the seat).
SEATED = ("pelvis", "thigh.R", "thigh.L", "shin.R", "shin.L", "foot.R", "foot.L")
#: The checked bones in the order a warning names them, and the names it uses.
PARTS = {
    ids.HEAD: "head",
    ids.NECK: "neck",
    ids.SPINE: "torso",
    ids.CLAVICLE: "right shoulder",
    ids.UPPER_ARM: "right upper arm",
    ids.FOREARM: "right forearm",
    ids.HAND: "right hand",
    ids.CLAVICLE_L: "left shoulder",
    ids.UPPER_ARM_L: "left upper arm",
    ids.FOREARM_L: "left forearm",
    ids.HAND_L: "left hand",
}
#: The reaching hand is not checked where its grip point is this share of stature or less from
#: the path's start or end (about a hand's length).
TOUCH_SHARE = 0.1
#: The skin this little inside a closed object (m) touches it rather than passing through.
TOUCH_DEPTH_M = 0.005
#: Objects farther than this share of stature from L5/S1 (their bounding box) are not tested:
#: no reach of the linkage gets there (arm span and torso together stay within 0.75).
NEAR_SHARE = 1.0
#: An object no larger than this share of stature (a head's length) is also tested for lying
#: wholly inside the skin.
SMALL_SHARE = 0.12
#: The kinds of object that have a surface to pass through.
GEOMETRY = ("MESH", "CURVE", "SURFACE", "FONT", "META")


@dataclass
class Contact:
    """One object the body passes through: per baked frame whether it does, the body parts
    (keys of :data:`PARTS`) and how far (m) the skin reaches into it (None if it is not
    closed)."""

    frames: np.ndarray
    parts: set = field(default_factory=set)
    depth_m: float | None = None


@dataclass
class _Obstacle:
    name: str
    tree: BVHTree
    closed: bool
    vertices: np.ndarray  # in the skin's coordinates
    lo: np.ndarray
    hi: np.ndarray


def _mesh_arrays(ob, matrix=None) -> tuple[np.ndarray, np.ndarray, bool]:
    """An evaluated object's mesh: vertices (n, 3) (through ``matrix``, 4x4, if given),
    triangles (m, 3) and whether it is closed (every edge shared by two faces). A closed mesh's
    triangles wind outwards (a mirrored matrix or flipped normals are undone: its volume is
    made positive)."""
    me = ob.to_mesh()
    try:
        me.calc_loop_triangles()
        co = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
        tris = np.empty(len(me.loop_triangles) * 3, dtype=np.int64)
        me.loop_triangles.foreach_get("vertices", tris)
        edges = np.empty(len(me.loops), dtype=np.int64)
        me.loops.foreach_get("edge_index", edges)
        closed = bool(len(me.edges)) and bool(
            np.all(np.bincount(edges, minlength=len(me.edges)) == 2)
        )
    finally:
        ob.to_mesh_clear()
    co, tris = co.reshape(-1, 3), tris.reshape(-1, 3)
    if matrix is not None:
        co = co @ matrix[:3, :3].T + matrix[:3, 3]
    if closed and len(tris):
        v = co[tris]
        if np.einsum("ij,ij->", v[:, 0], np.cross(v[:, 1], v[:, 2])) < 0.0:
            tris = tris[:, ::-1]
    return co, tris, closed


def _vertices(ob) -> np.ndarray:
    """An evaluated object's vertices (n, 3), in its own coordinates."""
    me = ob.to_mesh()
    try:
        co = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
    finally:
        ob.to_mesh_clear()
    return co.reshape(-1, 3)


def _with_children(ob) -> set:
    """An object and all its children, by name."""
    names, stack = set(), [ob]
    while stack:
        o = stack.pop()
        names.add(o.name)
        stack.extend(o.children)
    return names


def _belongs_to_mannequin(ob) -> bool:
    while ob is not None:
        if ob.type == "ARMATURE" and ob.ergoreach.is_mannequin:
            return True
        ob = ob.parent
    return False


def obstacles(context, frame, near, exclude=()) -> list[_Obstacle]:
    """The scene's visible geometry a body may pass through, as it stands now, in the
    coordinates of ``frame`` (a 4x4 from world): every evaluated object instance of a kind in
    :data:`GEOMETRY` (a collection instance's objects named ``"instancer: object"``), without
    mannequins and what belongs to them, the ``exclude`` objects and their children, and what
    lies farther than ``near`` = (centre (3,), radius) in world units."""
    skip: set = set()
    for ob in exclude:
        if ob is not None:
            skip |= _with_children(ob)
    centre, radius = near
    out = []
    depsgraph = context.evaluated_depsgraph_get()
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type not in GEOMETRY:
            continue
        orig = ob.original
        owner = inst.parent.original if inst.is_instance and inst.parent is not None else None
        if orig.name in skip or (owner is not None and owner.name in skip):
            continue
        if _belongs_to_mannequin(orig) or (owner is not None and _belongs_to_mannequin(owner)):
            continue
        if owner is None and not orig.visible_get():
            continue
        world = np.array(inst.matrix_world)
        co, tris, closed = _mesh_arrays(ob, world)
        if not len(tris):
            continue
        gap = np.maximum(np.maximum(co.min(axis=0) - centre, centre - co.max(axis=0)), 0.0)
        if np.linalg.norm(gap) > radius:
            continue
        local = co @ frame[:3, :3].T + frame[:3, 3]
        if np.linalg.det(frame[:3, :3]) < 0.0:
            tris = tris[:, ::-1]
        out.append(
            _Obstacle(
                orig.name if owner is None else f"{owner.name}: {orig.name}",
                BVHTree.FromPolygons(local.tolist(), tris.tolist()),
                closed,
                local,
                local.min(axis=0),
                local.max(axis=0),
            )
        )
    return out


#: An object's own animated properties that move it (and a mannequin with it).
_PLACE = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale",
          "delta_location", "delta_rotation_euler", "delta_rotation_quaternion", "delta_scale",
          "matrix_world")  # fmt: skip


def _moves(mannequin) -> bool:
    """Whether the mannequin or one of its parents has its place animated or driven."""
    from . import convert

    ob = mannequin
    while ob is not None:
        ad = ob.animation_data
        if ad is not None:
            curves = list(ad.drivers) + (convert.read_fcurves(ad.action) if ad.action else [])
            if any(fc.data_path in _PLACE for fc in curves):
                return True
        ob = ob.parent
    return False


def _body_object(mannequin):
    return next((c for c in mannequin.children if c.type == "MESH" and c.vertex_groups), None)


def _dominant_bones(body) -> np.ndarray:
    """Each vertex's bone of greatest weight ('' for none)."""
    names = [g.name for g in body.vertex_groups]
    dominant = []
    for v in body.data.vertices:
        best = max(v.groups, key=lambda g: g.weight, default=None)
        dominant.append(names[best.group] if best is not None and best.weight > 0.0 else "")
    return np.array(dominant)


def _inside(points: np.ndarray, tree: BVHTree) -> np.ndarray:
    """How deep each of ``points`` lies inside a closed mesh whose triangles wind outwards (0
    outside): see :func:`_behind`."""
    depth = np.zeros(len(points))
    for k, p in enumerate(points):
        v = Vector(p)
        loc, normal, _, dist = tree.find_nearest(v)
        if _behind(v, loc, normal, dist):
            depth[k] = dist
    return depth


def _behind(v, loc, normal, dist) -> bool:
    """A point ``v`` whose nearest surface point is ``loc`` (on a face of ``normal``, ``dist``
    away) is inside: it lies behind that face, along its normal (more than half of the way).
    Merely behind its plane is not enough: where two faces meet, the nearest point of a point
    outside can be reported on the other face, with the point a rounding error behind it."""
    return loc is not None and dist > 0.0 and (v - loc).dot(normal) < -0.5 * dist


def scene_contacts(
    context, mannequin, start: int, count: int, hand: str, touching, exclude=()
) -> dict[str, Contact]:
    """The scene's objects the mannequin's skin passes through in frames ``start`` ..
    ``start + count - 1``, by name (see the module docstring). ``hand`` is the reaching hand
    (``'RIGHT'``/``'LEFT'``), ``touching`` (count,) whether its grip point is at the path's
    start or end in each frame (its hand is not checked there). The scene is left at the frame
    it was at. The skin's tree is built in its own coordinates each frame (fast); the scene's
    objects are brought into them (again if the mannequin moves)."""
    from . import convert

    found: dict[str, Contact] = {}
    body = _body_object(mannequin)
    scene = context.scene
    here = scene.frame_current
    if body is None or count < 1:
        return found
    wm = getattr(context, "window_manager", None)
    if wm is not None:
        wm.progress_begin(0, count)
    try:
        stature = mannequin.ergoreach.stature * convert.body_scale(mannequin)
        units = 1.0 / convert.metres_per_unit(scene)
        scene.frame_set(start)
        centre = np.array(convert.model_to_world(mannequin, np.zeros(3)))
        near = (centre, NEAR_SHARE * stature * units)
        to_world = np.array(body.matrix_world)
        things = obstacles(context, np.linalg.inv(to_world), near, exclude)
        moves = _moves(mannequin)
        if not things and not moves:
            return found  # nothing near, and nothing will come near
        bones = np.array(_dominant_bones(body))
        polygons = [tuple(p.vertices) for p in body.data.polygons]
        seated_v = np.isin(bones, SEATED)
        hand_v = bones == (ids.HAND if hand == "RIGHT" else ids.HAND_L)
        seated_p = np.array([seated_v[list(p)].any() for p in polygons])
        hand_p = np.array([hand_v[list(p)].any() for p in polygons])
        # metres per unit of the skin's own coordinates (a mannequin scales uniformly)
        metres = abs(np.linalg.det(to_world[:3, :3])) ** (1 / 3) * convert.metres_per_unit(scene)
        for k in range(count):
            scene.frame_set(start + k)
            depsgraph = context.evaluated_depsgraph_get()
            m = np.array(body.matrix_world)
            if moves and not np.allclose(m, to_world):
                to_world = m
                centre = np.array(convert.model_to_world(mannequin, np.zeros(3)))
                near = (centre, NEAR_SHARE * stature * units)
                things = obstacles(context, np.linalg.inv(m), near, exclude)
                metres = abs(np.linalg.det(m[:3, :3])) ** (1 / 3) * convert.metres_per_unit(scene)
            if not things:
                continue
            ev = body.evaluated_get(depsgraph)
            tree = BVHTree.FromObject(body, depsgraph)
            co = _vertices(ev)
            skip_p = seated_p | (hand_p & bool(touching[k]))
            rows = np.flatnonzero(~seated_v & ~(hand_v & bool(touching[k])))
            skin = _Skin(tree, co[rows], rows, bones, polygons, skip_p, stature)
            for obs in things:
                c = _test(skin, obs, metres)
                if c is None:
                    continue
                parts, depth = c
                hit = found.setdefault(obs.name, Contact(np.zeros(count, dtype=bool)))
                hit.frames[k] = True
                hit.parts |= parts
                if depth is not None:
                    hit.depth_m = max(hit.depth_m or 0.0, depth)
            if wm is not None:
                wm.progress_update(k + 1)
    finally:
        if wm is not None:
            wm.progress_end()
        scene.frame_set(here)
    return found


@dataclass
class _Skin:
    """The tested skin in one frame: its tree (all of it), the tested vertices ``co`` (their
    indices ``rows``) and their bounds, each vertex's bone, the polygons and which are not
    tested."""

    tree: BVHTree
    co: np.ndarray
    rows: np.ndarray
    bones: np.ndarray
    polygons: list
    skip: np.ndarray
    stature: float  # m

    def __post_init__(self) -> None:
        self.lo = self.co.min(axis=0) if len(self.co) else np.full(3, np.inf)
        self.hi = self.co.max(axis=0) if len(self.co) else np.full(3, -np.inf)


def _test(skin: _Skin, obs: _Obstacle, metres: float):
    """Whether the skin passes through one obstacle in this frame: ``(parts, depth in m or
    None)``, or None."""
    bones, polygons = skin.bones, skin.polygons
    crossing = sorted({i for i, _ in skin.tree.overlap(obs.tree) if not skin.skip[i]})
    parts = {str(b) for i in crossing for b in bones[list(polygons[i])] if b in PARTS}
    if not obs.closed:
        return (parts, None) if crossing else None
    if not crossing and (np.any(obs.lo > skin.hi) or np.any(obs.hi < skin.lo)):
        return None  # apart
    # the skin inside the object, and how far it reaches in
    inbox = np.flatnonzero(np.all((skin.co >= obs.lo) & (skin.co <= obs.hi), axis=1))
    depth = _inside(skin.co[inbox], obs.tree) * metres if len(inbox) else np.zeros(0)
    # a touch: less than TOUCH_DEPTH_M in, or a quarter of a thin object's least extent
    touch = min(TOUCH_DEPTH_M, 0.25 * float(np.min(obs.hi - obs.lo)) * metres)
    deep = skin.rows[inbox[depth >= touch]]
    parts |= {str(b) for b in bones[deep] if b in PARTS}
    reach = float(depth.max()) if len(depth) else 0.0
    # a small object (no larger than a head) may be inside the skin with no skin vertex in it
    # (a button in the head); larger ones are not tested so (the skin's parts overlap, so
    # behind the nearest face is not always inside)
    small = float(np.max(obs.hi - obs.lo)) * metres <= SMALL_SHARE * skin.stature
    within = small and np.all((obs.vertices >= skin.lo) & (obs.vertices <= skin.hi))
    held = []
    for p in obs.vertices if within else ():
        v = Vector(p)
        loc, normal, i, dist = skin.tree.find_nearest(v)
        if loc is not None and not skin.skip[i] and _behind(v, loc, normal, dist):
            held.append(i)
            reach = max(reach, float(dist) * metres)
    parts |= {str(b) for i in held for b in bones[list(polygons[i])] if b in PARTS}
    if len(deep) or held:
        return parts, reach
    return None


def describe(found: dict[str, Contact], first_frame: int) -> list[str]:
    """A warning line per object of :func:`scene_contacts` (``core.assess.describe_contact``)."""
    from ..core.assess import describe_contact

    order = list(PARTS)
    return [
        describe_contact(
            name,
            [PARTS[b] for b in sorted(c.parts, key=order.index)],
            c.frames,
            c.depth_m,
            first_frame,
        )
        for name, c in found.items()
    ]
