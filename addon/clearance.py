"""The body against the scene: the objects a baked reach takes the mannequin through.

The paper's model sees no scene, and neither does the prediction: a reach from the thigh to
the desk takes the hand up through the desk top, a reach to the floor under the desk takes the
head through it. After a bake, :func:`scene_contacts` evaluates the mannequin's skin at every
baked frame and tests its triangles against every other visible mesh of the scene (BVH overlap,
``mathutils.bvhtree``). Not tested: the seated lower body (pelvis, thighs, shins, feet: the
reach does not move it, and it sits on the seat), the target itself with its parents and
children, other mannequins and what belongs to them, and the reaching hand in the frames where
it is within :data:`TOUCH_SHARE` of stature of the path's end (it touches what it takes there).
A contact less than :data:`TOUCH_DEPTH_M` deep into a closed object is a touch, not a pass;
an object that is not closed has no inside, so any crossing counts. The scene is taken as it
stands at the reach's first frame (furniture that moves during the reach is not followed).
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
#: the path's end (about a hand's length: it holds, presses or touches what it reaches there).
TOUCH_SHARE = 0.1
#: A body this little inside a closed object (m) touches it rather than passing through.
TOUCH_DEPTH_M = 0.005


@dataclass
class Contact:
    """One object the body passes through: per baked frame whether it does, the body parts
    (keys of :data:`PARTS`) and the deepest point inside it (m; None if it is not closed)."""

    frames: np.ndarray
    parts: set = field(default_factory=set)
    depth_m: float | None = None


def _mesh_arrays(ob, depsgraph) -> tuple[np.ndarray, np.ndarray, bool]:
    """An object's evaluated mesh in its own coordinates: vertices (n, 3), triangles (m, 3),
    and whether it is closed (every edge shared by two faces)."""
    ev = ob.evaluated_get(depsgraph)
    me = ev.to_mesh()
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
        ev.to_mesh_clear()
    return co.reshape(-1, 3), tris.reshape(-1, 3), closed


def _family(ob) -> set:
    """An object with its parents and all its children, by name."""
    names = set()
    up = ob
    while up is not None:
        names.add(up.name)
        up = up.parent
    stack = [ob]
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


def obstacles(context, frame, exclude=()) -> list[tuple[str, BVHTree, bool]]:
    """The scene's visible meshes that a body may pass through, as they stand now: ``(name,
    BVH tree, closed)``, the trees in the coordinates of ``frame`` (a 4x4 from world), without
    mannequins and what belongs to them and without the ``exclude`` objects' families
    (:func:`_family`)."""
    skip: set = set()
    for ob in exclude:
        if ob is not None:
            skip |= _family(ob)
    depsgraph = context.evaluated_depsgraph_get()
    out = []
    for ob in context.scene.objects:
        if ob.type != "MESH" or ob.name in skip or _belongs_to_mannequin(ob):
            continue
        if not ob.visible_get():
            continue
        co, tris, closed = _mesh_arrays(ob, depsgraph)
        if len(tris):
            m = frame @ np.array(ob.evaluated_get(depsgraph).matrix_world)
            co = co @ m[:3, :3].T + m[:3, 3]
            out.append((ob.name, BVHTree.FromPolygons(co.tolist(), tris.tolist()), closed))
    return out


def _body_object(mannequin):
    return next((c for c in mannequin.children if c.type == "MESH" and c.vertex_groups), None)


def _polygon_bones(body) -> tuple[list[np.ndarray], list[tuple[int, ...]]]:
    """Per polygon of the skin: its vertices' bones of greatest weight ('' for none), and its
    vertices."""
    names = [g.name for g in body.vertex_groups]
    dominant = []
    for v in body.data.vertices:
        best = max(v.groups, key=lambda g: g.weight, default=None)
        dominant.append(names[best.group] if best is not None and best.weight > 0.0 else "")
    bones = np.array(dominant)
    verts = [tuple(p.vertices) for p in body.data.polygons]
    return [bones[list(v)] for v in verts], verts


def scene_contacts(
    context, mannequin, start: int, count: int, hand: str, touching, exclude=()
) -> dict[str, Contact]:
    """The scene's objects the mannequin's skin passes through in frames ``start`` ..
    ``start + count - 1``, by name (see the module docstring). ``hand`` is the reaching hand
    (``'RIGHT'``/``'LEFT'``), ``touching`` (count,) whether its grip point is at the path's end
    in each frame (its hand is not checked there). The scene is left at the frame it was at.
    The skin's tree is built in its own coordinates each frame (fast); the scene's objects
    are brought into them once."""
    from . import convert

    found: dict[str, Contact] = {}
    body = _body_object(mannequin)
    scene = context.scene
    here = scene.frame_current
    if body is None or count < 1:
        return found
    scene.frame_set(start)
    to_world = np.array(body.matrix_world)
    things = obstacles(context, np.linalg.inv(to_world), exclude)
    if not things:
        scene.frame_set(here)
        return found
    # metres per unit of the skin's own coordinates (a mannequin scales uniformly)
    metres = abs(np.linalg.det(to_world[:3, :3])) ** (1 / 3) * convert.metres_per_unit(scene)
    bones, verts = _polygon_bones(body)
    seated = np.array([bool(np.isin(b, SEATED).any()) for b in bones])
    own_hand = ids.HAND if hand == "RIGHT" else ids.HAND_L
    is_hand = np.array([bool((b == own_hand).any()) for b in bones])
    wm = getattr(context, "window_manager", None)
    if wm is not None:
        wm.progress_begin(0, count)
    try:
        for k in range(count):
            scene.frame_set(start + k)
            depsgraph = context.evaluated_depsgraph_get()
            tree = BVHTree.FromObject(body, depsgraph)
            skip = seated | (is_hand & bool(touching[k]))
            co = None
            for name, other, closed in things:
                hit = sorted({i for i, _ in tree.overlap(other) if not skip[i]})
                if not hit:
                    continue
                depth = None
                if closed:
                    if co is None:
                        co = _mesh_arrays(body, depsgraph)[0]
                    points = co[sorted({v for i in hit for v in verts[i]})]
                    depth = _depth_inside(points, other) * metres
                    if depth < TOUCH_DEPTH_M:
                        continue
                c = found.setdefault(name, Contact(np.zeros(count, dtype=bool)))
                c.frames[k] = True
                c.parts |= {str(b) for i in hit for b in bones[i] if b in PARTS}
                if depth is not None:
                    c.depth_m = max(c.depth_m or 0.0, depth)
            if wm is not None:
                wm.progress_update(k + 1)
    finally:
        if wm is not None:
            wm.progress_end()
        scene.frame_set(here)
    return found


def _depth_inside(points: np.ndarray, tree: BVHTree) -> float:
    """How deep the deepest of ``points`` lies inside a closed mesh (0 if none does), in the
    points' units: a point is inside when it lies behind its nearest face (whose normal points
    outwards)."""
    deepest = 0.0
    for p in points:
        v = Vector(p)
        loc, normal, _, dist = tree.find_nearest(v)
        if loc is not None and (v - loc).dot(normal) < 0.0:
            deepest = max(deepest, float(dist))
    return deepest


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
