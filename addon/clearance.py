"""The body against the scene: the objects a baked reach takes the mannequin through.

The paper's model sees no scene, and neither does the prediction: a reach from the thigh to
the desk takes the hand up through the desk top, a reach to the floor under the desk takes the
head through it. After a bake, :func:`scene_contacts` evaluates the mannequin's skin at every
baked frame and tests it against the scene's other visible geometry (meshes, curves, text and
instances, evaluated with their modifiers; BVH trees, ``mathutils.bvhtree``).

* **An open object** (not a closed, consistently wound surface) has no inside: the skin
  crossing its surface is a pass.
* **A closed object**: the skin passes through it where a skin vertex lies inside it, or an
  edge of the skin runs through it (in and out again), at least :data:`TOUCH_DEPTH_M` deep
  (or a quarter of the object's thickness, for thin ones); or where the object, if no larger
  than a head, lies inside the skin. Less is a touch. A closed object around the mannequin (a
  room) is taken as open: only its walls count.
* **Not tested**: the seated lower body (pelvis, thighs, shins, feet: the reach does not move
  it, and it sits on the seat), the target itself and its children, other mannequins and
  what belongs to them, objects farther than :data:`NEAR_SHARE` of stature from L5/S1, the
  reaching hand where its grip point is within :data:`TOUCH_SHARE` of stature of the path's
  end (it holds, presses or touches what it reaches), and near the path's start the objects
  the hand is already in at the first frame (what it leaves).

**The body itself.** The model has no body either: a reach across the lap can take the forearm
through the belly, one to the floor the hand through the thigh. The same check tests each arm
against the body's other parts (torso, head, legs, the other arm; :func:`_own_tests`), each a
closed piece of the skin, and reports the parts of the arm that lie more than
:data:`OWN_PRESS_M` inside one (soft tissue gives a little; or a quarter of its thickness
there, for thin parts), the reaching arm's and the resting arm's apart (:func:`own_label`).

The scene's objects are taken where they stand when the mannequin is where it is in the first
frame; a mannequin that moves (keyed, driven, constrained, or carried by a parent) is followed,
and the objects are taken again at each frame it has moved.
"""

from __future__ import annotations

import gc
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
#: the path's end (about a hand's length), nor near its start in what it starts in.
TOUCH_SHARE = 0.1
#: The skin this little inside a closed object (m) touches it rather than passing through.
TOUCH_DEPTH_M = 0.005
#: Objects farther than this share of stature from L5/S1 (their bounding box) are not tested:
#: no reach of the linkage gets there (arm span and torso together stay within 0.75).
NEAR_SHARE = 1.0
#: An object no larger than this share of stature (a head's length) is also tested for lying
#: wholly or partly inside the skin with no skin vertex in it (a button in the head).
SMALL_SHARE = 0.12
#: The kinds of object that have a surface to pass through.
GEOMETRY = ("MESH", "CURVE", "SURFACE", "FONT", "META")
#: The skin's own parts the arms are tested against (:func:`_own_tests`): each of the skin's
#: pieces (:func:`_islands`) by the bone most of its vertices follow, and its name.
OWN_PARTS = {
    "pelvis": "torso",
    ids.SPINE: "torso",
    ids.NECK: "head",
    ids.HEAD: "head",
    ids.UPPER_ARM: "right arm",
    ids.HAND: "right hand",
    ids.UPPER_ARM_L: "left arm",
    ids.HAND_L: "left hand",
    "thigh.R": "right thigh",
    "thigh.L": "left thigh",
    "shin.R": "right shin",
    "shin.L": "left shin",
    "foot.R": "right foot",
    "foot.L": "left foot",
}
#: The skin this little inside its own body (m) presses on it rather than passing through:
#: soft tissue gives (a hand resting on the thigh, a forearm against the belly), where the
#: scene's objects are taken as hard (:data:`TOUCH_DEPTH_M`).
OWN_PRESS_M = 0.015


@dataclass
class Contact:
    """One object the body passes through: per baked frame whether it does, the body parts
    (keys of :data:`PARTS`), how far (m) the skin reaches into it (None if it is not closed or
    only lies inside the skin) and how deep (m) it lies inside the skin (a small object the
    skin closes around; None if never)."""

    frames: np.ndarray
    parts: set = field(default_factory=set)
    depth_m: float | None = None
    enclosed_m: float | None = None
    #: per frame, how far (m) the hand reaches into it (the held contacts only, whose
    #: ``depth_m`` stays None)
    depths: np.ndarray | None = None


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
    triangles (m, 3) and whether it is closed: every edge of its triangles run once each way
    (a closed surface, consistently wound). A closed mesh's triangles are made to wind
    outwards (a mirrored matrix or flipped normals are undone: its volume is made positive).
    An object with no surface (an empty curve) has none."""
    me = ob.to_mesh()
    if me is None:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), False
    try:
        me.calc_loop_triangles()
        co = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
        tris = np.empty(len(me.loop_triangles) * 3, dtype=np.int64)
        me.loop_triangles.foreach_get("vertices", tris)
    finally:
        ob.to_mesh_clear()
    co, tris = co.reshape(-1, 3), tris.reshape(-1, 3)
    if matrix is not None:
        co = co @ matrix[:3, :3].T + matrix[:3, 3]
    closed = False
    if len(tris):
        a = tris.ravel()
        b = np.roll(tris, -1, axis=1).ravel()
        n = len(co)
        directed = a * n + b
        unique, counts = np.unique(directed, return_counts=True)
        closed = bool(np.all(counts == 1)) and bool(np.all(np.isin(b * n + a, unique)))
    if closed:
        v = co[tris]
        if np.einsum("ij,ij->", v[:, 0], np.cross(v[:, 1], v[:, 2])) < 0.0:
            tris = tris[:, ::-1]
    return co, tris, closed


def _vertices(ob) -> np.ndarray:
    """An evaluated object's vertices (n, 3), in its own coordinates."""
    me = ob.to_mesh()
    if me is None:
        return np.zeros((0, 3))
    try:
        co = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
    finally:
        ob.to_mesh_clear()
    return co.reshape(-1, 3)


def _with_children(ob) -> set:
    """An object and all its children, as pointers."""
    found, stack = set(), [ob]
    while stack:
        o = stack.pop()
        found.add(o.as_pointer())
        stack.extend(o.children)
    return found


def _belongs_to_mannequin(ob) -> bool:
    while ob is not None:
        if ob.type == "ARMATURE" and ob.ergoreach.is_mannequin:
            return True
        ob = ob.parent
    return False


def obstacles(context, frame, near, exclude=(), inside_point=None) -> list[_Obstacle]:
    """The scene's visible geometry a body may pass through, as it stands now, in the
    coordinates of ``frame`` (a 4x4 from world): every evaluated object instance of a kind in
    :data:`GEOMETRY` (an instanced object named ``"instancer: object"``), without mannequins and
    what belongs to them, the ``exclude`` objects and their children, and what lies farther
    than ``near`` = (centre (3,), radius) in world units. A closed object that holds
    ``inside_point`` (the mannequin's L5/S1, in ``frame``'s coordinates) is a room: taken as
    open."""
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
        if orig.as_pointer() in skip or (owner is not None and owner.as_pointer() in skip):
            continue
        if _belongs_to_mannequin(orig) or (owner is not None and _belongs_to_mannequin(owner)):
            continue
        if owner is None and not orig.visible_get():
            continue
        world = np.array(inst.matrix_world)
        # far by its bounding box (which holds it): not converted (a large scene's meshes)
        box = np.array([tuple(c) for c in ob.bound_box]) @ world[:3, :3].T + world[:3, 3]
        if np.any(box != box[0]) and _beyond(box, centre, radius):
            continue
        co, tris, closed = _mesh_arrays(ob, world)
        if not len(tris) or _beyond(co, centre, radius):
            continue
        local = co @ frame[:3, :3].T + frame[:3, 3]
        if np.linalg.det(frame[:3, :3]) < 0.0:
            tris = tris[:, ::-1]
        tree = BVHTree.FromPolygons(local.tolist(), tris.tolist())
        if closed and inside_point is not None and _inside(np.array([inside_point]), tree)[0][0]:
            closed = False  # a room around the mannequin: its walls count, not its inside
        name = orig.name if owner is None or owner == orig else f"{owner.name}: {orig.name}"
        out.append(_Obstacle(name, tree, closed, local, local.min(axis=0), local.max(axis=0)))
    return out


def _beyond(points: np.ndarray, centre: np.ndarray, radius: float) -> bool:
    """The box around ``points`` (n, 3) lies farther than ``radius`` from ``centre``."""
    gap = np.maximum(np.maximum(points.min(axis=0) - centre, centre - points.max(axis=0)), 0.0)
    return bool(np.linalg.norm(gap) > radius)


def _body_object(mannequin):
    """The mannequin's skin: its child mesh deformed by it, with the rig's vertex groups."""
    for c in mannequin.children:
        if c.type == "MESH" and ids.SPINE in c.vertex_groups:
            if any(m.type == "ARMATURE" and m.object == mannequin for m in c.modifiers):
                return c
    return None


def _runs(start: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """The indices ``start[i] + j`` for ``j < sizes[i]``, run after run."""
    return np.repeat(start - (np.cumsum(sizes) - sizes), sizes) + np.arange(int(sizes.sum()))


@dataclass
class _Loops:
    """A mesh's polygons' vertices, flat and polygon by polygon (``vertices``), each polygon's
    first entry in it (``first``, increasing) and its size: read at once, not polygon by
    polygon (a skin of 8000 polygons took 40 ms that way, on each check)."""

    vertices: np.ndarray
    first: np.ndarray
    sizes: np.ndarray

    @classmethod
    def read(cls, me) -> _Loops:
        n = len(me.polygons)
        start, sizes = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        me.polygons.foreach_get("loop_start", start)
        me.polygons.foreach_get("loop_total", sizes)
        corner = np.empty(len(me.loops), dtype=np.int64)
        me.loops.foreach_get("vertex_index", corner)
        # polygon i's j-th corner is loop start[i] + j, wherever its loops lie
        return cls(corner[_runs(start, sizes)], np.cumsum(sizes) - sizes, sizes)

    def __len__(self) -> int:
        return len(self.first)

    def of(self, i: int) -> np.ndarray:
        """Polygon ``i``'s vertices, as ``polygon.vertices``."""
        return self.vertices[self.first[i] : self.first[i] + self.sizes[i]]

    def rows(self, polys, within: np.ndarray | None = None) -> list[list[int]]:
        """The polygons ``polys``' vertices, each a list; numbered by their place in
        ``within`` (increasing, holding them all) if given."""
        sizes = self.sizes[polys]
        flat = self.vertices[_runs(self.first[polys], sizes)]
        values = (flat if within is None else np.searchsorted(within, flat)).tolist()
        return [values[a : a + n] for a, n in zip((np.cumsum(sizes) - sizes).tolist(),
                                                  sizes.tolist())]  # fmt: skip

    def any(self, flags: np.ndarray) -> np.ndarray:
        """Per polygon, whether ``flags`` (per vertex) holds for any of its vertices."""
        if not len(self.first):
            return np.zeros(0, dtype=bool)
        return np.logical_or.reduceat(flags[self.vertices], self.first)


def _dominant_bones(body) -> np.ndarray:
    """Each vertex's bone of greatest weight ('' for none)."""
    names = [g.name for g in body.vertex_groups]
    dominant = []
    for v in body.data.vertices:  # the first of the greatest weight (a loop: twice max's speed)
        best, most = -1, 0.0
        for g in v.groups:
            w = g.weight
            if w > most:
                best, most = g.group, w
        dominant.append(names[best] if best >= 0 else "")
    return np.array(dominant)


def _inside(points: np.ndarray, tree: BVHTree) -> tuple[np.ndarray, np.ndarray]:
    """How deep each of ``points`` lies inside a closed mesh whose triangles wind outwards (0
    outside: see :func:`_behind`), and how thick the mesh is there (through the point, along
    the nearest face's normal; 0 outside)."""
    depth, thick = np.zeros(len(points)), np.zeros(len(points))
    nearest = tree.find_nearest
    for k, p in enumerate(np.asarray(points, dtype=float).tolist()):  # floats: a fifth faster
        v = Vector(p)
        loc, normal, _, dist = nearest(v)
        if _behind(v, loc, normal, dist, tree):
            depth[k] = dist
            eps = _step(loc)
            other, _, _, far = tree.ray_cast(loc - normal * eps, -normal)
            thick[k] = far + eps if other is not None else dist
    return depth, thick


def _step(at) -> float:
    """A step along a ray that leaves a surface at ``at`` for good in single precision (the
    trees' own): several of its units in the last place."""
    return 1e-5 * (1.0 + max(abs(c) for c in at))


def _behind(v, loc, normal, dist, tree) -> bool:
    """Whether ``v``, whose nearest surface point is ``loc`` (``dist`` away, on a face of
    ``normal``), is inside the closed mesh ``tree``. Behind that face along its normal is
    inside. Where faces meet (the nearest point on an edge or a corner), the face reported may
    be either one, and the point may lie a rounding error behind its plane from outside, or
    well off its normal from inside an inward corner: there the rays out along three axes
    decide, by how many times each crosses the surface (odd: inside)."""
    if loc is None or dist <= 0.0:
        return False
    along = (v - loc).dot(normal)
    if along <= -0.99 * dist:
        return True
    if along >= 0.0 and along >= 0.99 * dist:
        return False
    votes = 0
    for direction in (Vector((1.0, 0.0, 0.0)), Vector((0.0, 1.0, 0.0)), Vector((0.0, 0.0, 1.0))):
        votes += _crossings(tree, v, direction) % 2
    return votes >= 2


def _crossings(tree: BVHTree, origin, direction, limit: int = 256) -> int:
    """How many times the ray from ``origin`` along ``direction`` crosses the surface."""
    count, at = 0, origin
    for _ in range(limit):
        hit, _, _, _ = tree.ray_cast(at, direction)
        if hit is None:
            break
        count += 1
        at = hit + direction * _step(hit)
    return count


def _through(a, b, tree: BVHTree) -> tuple[float, float]:
    """``(depth, thickness)`` (:func:`_inside`) at the middle of the stretch of the segment
    ``a`` -> ``b`` (3,) inside a closed object, where the segment goes in and out again (both
    ends outside); (0, 0) otherwise. The first hit from ``a`` must be an entry and the first
    from ``b`` an exit (the faces wind outwards)."""
    va, vb = Vector(a), Vector(b)
    span = (vb - va).length
    if span <= 0.0:
        return 0.0, 0.0
    d = (vb - va) / span
    entry, n0, _, t0 = tree.ray_cast(va, d, span)
    if entry is None or n0.dot(d) >= 0.0:
        return 0.0, 0.0
    leave, n1, _, t1 = tree.ray_cast(vb, -d, span)
    if leave is None or n1.dot(d) <= 0.0 or t0 + t1 >= span:
        return 0.0, 0.0
    middle = np.array(va + d * (t0 + 0.5 * (span - t0 - t1)))
    depth, thick = _inside(middle[None], tree)
    return float(depth[0]), float(thick[0])


def _islands(body, loops: _Loops) -> list[tuple[np.ndarray, np.ndarray]]:
    """The skin's parts: its connected pieces (each a closed tube: torso, head, each arm, ...),
    as (polygon indices, vertex indices); ``loops`` the skin's polygons' vertices. The parts
    overlap where they meet, so the skin as a whole has no clean inside; each part has."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    me = body.data
    n = len(me.vertices)
    edges = np.empty(len(me.edges) * 2, dtype=np.int64)
    me.edges.foreach_get("vertices", edges)
    a, b = edges.reshape(-1, 2).T
    _, label = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)))
    of_polygon = label[loops.vertices[loops.first]]
    return [(np.flatnonzero(of_polygon == r), np.flatnonzero(label == r))
            for r in np.unique(of_polygon)]  # fmt: skip


@dataclass
class _Skin:
    """The tested skin in one frame: its tree (all of it), the vertices ``co`` (all), which
    are tested, their bounds, each vertex's bone, the polygons and which are not tested, and
    its parts (:func:`_islands`), whose own trees are built when needed."""

    tree: BVHTree
    co: np.ndarray
    use: np.ndarray
    bones: np.ndarray
    polygons: _Loops
    skip: np.ndarray
    stature: float  # m
    islands: list = field(default_factory=list)
    #: this frame's trees of the parts, shared by the frame's tests (built when first needed)
    cache: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        tested = self.co[self.use]
        self.lo = tested.min(axis=0) if len(tested) else np.full(3, np.inf)
        self.hi = tested.max(axis=0) if len(tested) else np.full(3, -np.inf)

    def parts_holding(self, points: np.ndarray):
        """``(tree, polygon indices, points within its bounds)`` of each part with a tested
        polygon whose bounds hold some of ``points``; a part's tree is built the first time
        (once a frame, shared by the frame's tests)."""
        if "bounds" not in self.cache:
            self.cache["bounds"] = [
                (self.co[verts].min(axis=0), self.co[verts].max(axis=0))
                for _, verts in self.islands
            ]
        for k, ((polys, _), (lo, hi)) in enumerate(zip(self.islands, self.cache["bounds"])):
            if self.skip[polys].all():
                continue
            inside = points[np.all((points >= lo) & (points <= hi), axis=1)]
            if not len(inside):
                continue
            if k not in self.cache:
                if "co" not in self.cache:
                    self.cache["co"] = self.co.tolist()
                faces = self.polygons.rows(polys)
                self.cache[k] = BVHTree.FromPolygons(self.cache["co"], faces)
            yield self.cache[k], polys, inside

    def parts(self, polygons) -> set:
        return {str(b) for i in polygons for b in self.bones[self.polygons.of(i)] if b in PARTS}


def _deep(depth: np.ndarray, thick: np.ndarray, least: float) -> np.ndarray:
    """Which of the points of :func:`_inside` (depths and thicknesses in m) are in deep enough
    to pass through: ``least`` m, or a quarter of the thickness there for thin parts."""
    return (depth > 0.0) & (depth >= np.minimum(least, 0.25 * thick))


def _test(skin: _Skin, obs: _Obstacle, metres: float):
    """Whether the skin passes through one obstacle in this frame: ``(parts, how far in m the
    skin reaches into it (0 where it only lies inside the skin, None if it is not closed), how
    deep in m it lies inside the skin (0 if not))``, or None."""
    crossing = sorted({i for i, _ in skin.tree.overlap(obs.tree) if not skin.skip[i]})
    if not obs.closed:
        return (skin.parts(crossing), None, 0.0) if crossing else None
    if not crossing and (np.any(obs.lo > skin.hi) or np.any(obs.hi < skin.lo)):
        return None  # apart
    # the skin's vertices inside the object, 5 mm deep or a quarter of its thickness there
    rows = np.flatnonzero(skin.use & np.all((skin.co >= obs.lo) & (skin.co <= obs.hi), axis=1))
    depth, thick = _inside(skin.co[rows], obs.tree) if len(rows) else (np.zeros(0), np.zeros(0))
    depth, thick = depth * metres, thick * metres
    deep = rows[_deep(depth, thick, TOUCH_DEPTH_M)]
    parts = {str(b) for b in skin.bones[deep] if b in PARTS}
    reach = float(depth.max()) if len(depth) else 0.0
    # the skin's edges that run through it (a thin panel between two rings of the skin)
    passing = []
    for i in crossing:
        ring = skin.polygons.of(i).tolist()
        for a, b in zip(ring, ring[1:] + ring[:1]):
            mid, across = (v * metres for v in _through(skin.co[a], skin.co[b], obs.tree))
            if mid > 0.0 and mid >= min(TOUCH_DEPTH_M, 0.25 * across):
                passing.append(i)
                reach = max(reach, mid)
                break
    parts |= skin.parts(passing)
    # a small object inside the skin, with no skin vertex in it (a button in the head): its
    # vertices inside one of the skin's parts
    held, enclosed = [], 0.0
    if float(np.max(obs.hi - obs.lo)) * metres <= SMALL_SHARE * skin.stature:
        near = obs.vertices[np.all((obs.vertices >= skin.lo) & (obs.vertices <= skin.hi), axis=1)]
        for tree, polys, points in skin.parts_holding(near) if len(near) else ():
            for p in points:
                v = Vector(p)
                loc, normal, j, dist = tree.find_nearest(v)
                if loc is None or skin.skip[polys[j]] or float(dist) * metres < TOUCH_DEPTH_M:
                    continue
                if _behind(v, loc, normal, dist, tree):
                    held.append(int(polys[j]))
                    enclosed = max(enclosed, float(dist) * metres)
    parts |= skin.parts(held)
    if len(deep) or passing or held:
        return parts, (reach if len(deep) or passing else 0.0), enclosed
    return None


@dataclass
class _OwnTest:
    """One part of the body the arms are tested against: its name, its vertices and its faces
    on them (their own indices: its tree is built from its vertices alone), and the skin's
    vertex rows tested against it, of the reaching arm (False) and of the resting one (True)."""

    name: str
    verts: np.ndarray | slice  # a slice when they are consecutive (a view, not a copy)
    faces: list
    rows: dict
    #: its tree and the vertices it was built on (kept while the part stays where it is: the
    #: seated legs do not move during a reach)
    tree: BVHTree | None = None
    built_on: np.ndarray | None = None


def _own_tests(islands: list, bones: np.ndarray, hand: str, loops: _Loops) -> list[_OwnTest]:
    """What the arms are tested against on their own body, per part of :data:`OWN_PARTS`.
    Each arm's forearm and hand against every part but its own arm and hand; its upper arm
    also, but not against the torso, whose shoulder it turns in (the two overlap there by
    design). The resting arm is not tested against the reaching one (that contact is the
    reaching arm's)."""
    sides = {"RIGHT": (ids.UPPER_ARM, ids.FOREARM, ids.HAND),
             "LEFT": (ids.UPPER_ARM_L, ids.FOREARM_L, ids.HAND_L)}  # fmt: skip
    out = []
    for polys, verts in islands:
        values, counts = np.unique(bones[verts], return_counts=True)
        name = OWN_PARTS.get(str(values[np.argmax(counts)]))
        if name is None:
            continue
        rows = {}
        for side, (upper, fore, own_hand) in sides.items():
            if name in (OWN_PARTS[upper], OWN_PARTS[own_hand]):
                continue  # its own arm
            if side != hand and name.endswith((" arm", " hand")):
                continue  # the reaching arm's contact
            moving = (fore, own_hand) if name == "torso" else (upper, fore, own_hand)
            rows[side != hand] = np.flatnonzero(np.isin(bones, moving))
        if rows:
            faces = loops.rows(polys, verts)
            run = len(verts) and verts[-1] - verts[0] == len(verts) - 1
            span = slice(int(verts[0]), int(verts[-1]) + 1) if run else verts
            out.append(_OwnTest(name, span, faces, rows))
    return out


def _test_own(
    co: np.ndarray,
    bones: np.ndarray,
    tests: list,
    metres: float,
    hand_v: np.ndarray,
    spared,
    arms: np.ndarray,
) -> dict:
    """This frame's contacts of the arms with their own body (:func:`_own_tests`; the skin's
    vertices ``co`` and their bones): ``(part name, resting arm)`` -> (the body parts that
    pass through it, how deep in m). The reaching hand's vertices ``hand_v`` are not tested
    against the parts named in ``spared``; ``arms`` all the tests' rows."""
    hits: dict = {}
    reach_lo, reach_hi = co[arms].min(axis=0), co[arms].max(axis=0)
    for test in tests:
        points = co[test.verts]
        lo, hi = points.min(axis=0), points.max(axis=0)
        if np.any(lo > reach_hi) or np.any(hi < reach_lo):
            continue  # no arm near this part
        for resting, rows in test.rows.items():
            if test.name in spared:
                rows = rows[~hand_v[rows]]
            rows = rows[np.all((co[rows] >= lo) & (co[rows] <= hi), axis=1)]
            if not len(rows):
                continue
            if test.built_on is None or not np.array_equal(points, test.built_on):
                test.tree = BVHTree.FromPolygons(points.tolist(), test.faces)
                test.built_on = points
            assert test.tree is not None
            depth, thick = _inside(co[rows], test.tree)
            depth, thick = depth * metres, thick * metres
            deep = _deep(depth, thick, OWN_PRESS_M)
            if deep.any():
                parts, was = hits.get((test.name, resting), (set(), 0.0))
                parts |= {str(b) for b in bones[rows[deep]] if b in PARTS}
                hits[(test.name, resting)] = (parts, max(was, float(depth[deep].max())))
    return hits


#: The channels that move an object itself (not its bones or properties).
TRANSFORMS = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle",
              "scale", "delta_location", "delta_rotation_euler", "delta_rotation_quaternion",
              "delta_scale")  # fmt: skip


def what_moves(mannequin) -> tuple | None:
    """The first of the mannequin and its parents that may change place during the reach, and
    how (``"constrained"``, ``"parented to a bone"``, ``"moved by physics"``, ``"animated"``:
    its place keyed, also in the NLA, or driven); None when none may."""
    from . import convert

    ob = mannequin
    while ob is not None:
        if len(ob.constraints):
            return ob, "constrained"
        if ob.parent_type != "OBJECT":
            return ob, f"parented to a {ob.parent_type.lower()}"
        if ob.rigid_body is not None:
            return ob, "moved by physics"
        ad = ob.animation_data
        if ad is not None:
            actions = [ad.action] + [s.action for t in ad.nla_tracks for s in t.strips]
            curves = list(ad.drivers)
            for action in actions:
                if action is not None:
                    curves += convert.read_fcurves(action, ob)
            if any(fc.data_path in TRANSFORMS for fc in curves):
                return ob, "animated"
        ob = ob.parent
    return None


def _moves(mannequin) -> bool:
    """Whether the mannequin or one of its parents may change place during the reach
    (:func:`what_moves`)."""
    return what_moves(mannequin) is not None


def scene_contacts(
    context,
    mannequin,
    start: int,
    count: int,
    hand: str,
    touching,
    exclude=(),
    leaving=None,
    still: bool = False,
    own: dict | None = None,
    objects: bool = True,
    held: dict | None = None,
) -> dict[str, Contact]:
    """The scene's objects the mannequin's skin passes through in frames ``start`` ..
    ``start + count - 1``, by name (see the module docstring). ``hand`` is the reaching hand
    (``'RIGHT'``/``'LEFT'``); ``touching`` (count,) whether its grip point is at the path's
    end in each frame (its hand is not tested there), ``leaving`` (count,) at its start (its
    hand is not tested there in the objects it is in at the first frame). The scene is left at
    the frame it was at, the skin's modifiers as they were. The skin's tree is built in its own
    coordinates each frame; the scene's objects are brought into them. ``still`` tests the
    scene as it stands, in one frame (``count`` 1) without setting it: animation is not applied
    again, so what was moved and not keyed stays where it is.

    ``own``, a dict, also tests the arms against their own body (:func:`_own_tests`; the model
    has no body, so a reach across the lap can take the forearm through the belly) and is
    filled with those contacts: ``(part name, whether of the resting arm)`` -> Contact (the
    reaching hand spared as for the scene's objects). ``objects=False`` tests no scene
    object (only the body, with ``own``). ``held``, a dict, is filled with the scene's closed
    objects the reaching hand is in where it is spared at the path's end (``touching``):
    name -> Contact of the hand alone, with its depth per frame, which the check does not
    count but a render shows (a fingertip grip that takes the hand into the panel around a
    button)."""
    from . import convert

    found: dict[str, Contact] = {}
    body = _body_object(mannequin)
    scene = context.scene
    here = scene.frame_current
    if body is None or count < 1:
        return found
    leaving = np.zeros(count, dtype=bool) if leaving is None else np.asarray(leaving, bool)
    # The skin's own mesh is tested (a Subdivision Surface would change it): only its
    # armature deforms it during the check. A modifier whose visibility is keyframed (it may
    # turn on during the reach) is hidden again after each frame change, one whose visibility
    # is driven has its driver muted meanwhile.
    muted = [m for m in body.modifiers if m.type != "ARMATURE"]
    shown = [m.show_viewport for m in muted]
    ad = body.animation_data
    drivers = [fc for fc in (ad.drivers if ad is not None else ())
               if not fc.mute and _drives_visibility(body, fc.data_path, muted)]  # fmt: skip

    def hide_modifiers() -> None:
        for m in muted:
            if m.show_viewport:
                m.show_viewport = False

    wm = getattr(context, "window_manager", None)
    if wm is not None:
        wm.progress_begin(0, count)
    # Python's cycle collector is off meanwhile: each frame's trees take their vertices as
    # thousands of short-lived lists, which set off a full collection of Blender's whole heap
    # every few frames (a fifth of a check's time in the tests). Nothing here makes cycles;
    # the collector runs again after.
    collecting = gc.isenabled()
    gc.disable()
    try:
        for fc in drivers:
            fc.mute = True
        stature = mannequin.ergoreach.stature * convert.body_scale(mannequin)
        units = 1.0 / convert.metres_per_unit(scene)
        if not still:
            scene.frame_set(start)
        hide_modifiers()
        to_world = np.array(body.matrix_world)
        metres = _metres(to_world, scene)
        things = (
            _obstacles_at(context, mannequin, to_world, stature * units, exclude) if objects else []
        )
        if not things and own is None and not _moves(mannequin):
            return found  # nothing near, and nothing will come near
        bones = _dominant_bones(body)
        loops = _Loops.read(body.data)
        hand_bone = ids.HAND if hand == "RIGHT" else ids.HAND_L
        seated_v = np.isin(bones, SEATED)
        hand_v = bones == hand_bone
        seated_p, hand_p = loops.any(seated_v), loops.any(hand_v)
        islands = _islands(body, loops)
        own_tests = _own_tests(islands, bones, hand, loops) if own is not None else []
        arm_rows = np.unique(np.concatenate([r for t in own_tests for r in t.rows.values()]
                                            or [np.zeros(0, int)]))  # fmt: skip
        started_in: set = set()  # the objects the reaching hand is in at the first frame
        own_start: set = set()  # and the parts of its own body
        for k in range(count):
            if k and not still:
                scene.frame_set(start + k)
                hide_modifiers()
            depsgraph = context.evaluated_depsgraph_get()
            m = np.array(body.matrix_world)
            if not np.allclose(m, to_world):  # the mannequin moved: the scene in its new frame
                to_world, metres = m, _metres(m, scene)
                if objects:
                    things = _obstacles_at(context, mannequin, m, stature * units, exclude)
            if things or own_tests:
                co = _vertices(body.evaluated_get(depsgraph))
                if len(co) != len(bones):
                    raise RuntimeError(
                        f"{body.name}'s evaluated mesh has {len(co)} vertices, its own "
                        f"{len(bones)}: a modifier or shape keys that change its topology"
                    )
                cache: dict = {}
                skins = {}
                if things:  # the skin with the reaching hand tested (False) and without (True)
                    tree = BVHTree.FromObject(body, depsgraph)
                    skins = {free: _Skin(tree, co, ~seated_v & ~(hand_v & free), bones, loops,
                                         seated_p | (hand_p & free), stature, islands, cache)
                             for free in (False, True)}  # fmt: skip
                    if held is not None and touching[k]:  # the spared hand alone
                        skins["hand"] = _Skin(tree, co, hand_v, bones, loops, ~hand_p,
                                              stature, islands, cache)  # fmt: skip
                for obs in things:
                    if k == 0:
                        c = _test(skins[False], obs, metres)
                        if c is not None and hand_bone in c[0]:
                            started_in.add(obs.name)
                    free = bool(touching[k] or (leaving[k] and obs.name in started_in))
                    if held is not None and touching[k] and obs.closed:
                        _hold(held, obs.name, _test(skins["hand"], obs, metres), k, count)
                    c = _test(skins[free], obs, metres)
                    if c is None:
                        continue
                    parts, depth, enclosed = c
                    hit = found.setdefault(obs.name, Contact(np.zeros(count, dtype=bool)))
                    hit.frames[k] = True
                    hit.parts |= parts
                    if depth:
                        hit.depth_m = max(hit.depth_m or 0.0, depth)
                    if enclosed:
                        hit.enclosed_m = max(hit.enclosed_m or 0.0, enclosed)
                if own is not None and own_tests:
                    if k == 0:
                        hits = _test_own(co, bones, own_tests, metres, hand_v, (), arm_rows)
                        own_start |= {n for (n, _), (ps, _) in hits.items() if hand_bone in ps}
                    # the parts the reaching hand is not tested against in this frame
                    spared = {t.name for t in own_tests
                              if touching[k] or (leaving[k] and t.name in own_start)}  # fmt: skip
                    hits = _test_own(co, bones, own_tests, metres, hand_v, spared, arm_rows)
                    for key, (parts, depth) in hits.items():
                        hit = own.setdefault(key, Contact(np.zeros(count, dtype=bool)))
                        hit.frames[k] = True
                        hit.parts |= parts
                        hit.depth_m = max(hit.depth_m or 0.0, depth)
            if wm is not None:
                wm.progress_update(k + 1)
    finally:
        if collecting:
            gc.enable()
        for m, was in zip(muted, shown):
            m.show_viewport = was
        for fc in drivers:
            fc.mute = False
        if wm is not None:
            wm.progress_end()
        if not still:
            scene.frame_set(here)
    return found


def _drives_visibility(body, path: str, modifiers) -> bool:
    """A driver's ``path`` is the viewport visibility of one of ``modifiers`` (by name or by
    index: ``modifiers["Smooth"].show_viewport``, ``modifiers[1].show_viewport``)."""
    owner, _, prop = path.rpartition(".")
    if prop != "show_viewport" or not owner.startswith("modifiers["):
        return False
    try:
        target = body.path_resolve(owner)
    except ValueError:
        return False
    return any(target == m for m in modifiers)


def _metres(to_world: np.ndarray, scene) -> float:
    """Metres per unit of the skin's own coordinates (a mannequin scales uniformly)."""
    from . import convert

    return abs(np.linalg.det(to_world[:3, :3])) ** (1 / 3) * convert.metres_per_unit(scene)


def _obstacles_at(context, mannequin, to_world, reach_units, exclude) -> list[_Obstacle]:
    """:func:`obstacles` in the coordinates of the skin at ``to_world``, near its L5/S1."""
    from . import convert

    frame = np.linalg.inv(to_world)
    origin = np.array(convert.model_to_world(mannequin, np.zeros(3)))
    inside = frame[:3, :3] @ origin + frame[:3, 3]
    return obstacles(context, frame, (origin, NEAR_SHARE * reach_units), exclude, inside)


def part_names(contact: Contact) -> list[str]:
    """A contact's body parts by name, from the head down (the order of :data:`PARTS`)."""
    order = list(PARTS)
    return [PARTS[b] for b in sorted(contact.parts, key=order.index)]


def _hold(held: dict, name: str, c, k: int, count: int) -> None:
    """Frame ``k`` of ``held[name]`` (see :func:`scene_contacts`) from a test ``c`` of the
    reaching hand alone in a closed object (an open one has no inside to end in): how deep."""
    if c is None or not c[1]:
        return
    hit = held.setdefault(name, Contact(np.zeros(count, dtype=bool), depths=np.zeros(count)))
    hit.frames[k] = True
    hit.parts |= c[0]
    assert hit.depths is not None
    hit.depths[k] = c[1]


def describe_held(
    held: dict[str, Contact], first_frame: int, passed: dict | None = None
) -> list[str]:
    """A line per object of ``held`` (:func:`scene_contacts`) in the frames its pass (among
    ``passed``, whose line comes first) does not already name, with the depth of those
    frames: ``core.assess.describe_held``."""
    from ..core.assess import describe_held as say

    lines = []
    for name, c in held.items():
        before = (passed or {}).get(name)
        frames = c.frames & ~before.frames if before is not None else c.frames
        if not frames.any():
            continue
        after = None
        if before is not None:
            after = bool(np.flatnonzero(frames)[0] > np.flatnonzero(before.frames)[-1])
        assert c.depths is not None  # every held contact has them (_hold)
        lines.append(say(name, part_names(c), frames, float(c.depths[frames].max()), first_frame,
                         after=after, at_end=bool(c.frames[-1])))  # fmt: skip
    return lines


def describe(found: dict[str, Contact], first_frame: int) -> list[str]:
    """A warning line per object of :func:`scene_contacts` (``core.assess.describe_contact``)."""
    from ..core.assess import describe_contact

    return [
        describe_contact(name, part_names(c), c.frames, c.depth_m, first_frame, c.enclosed_m)
        for name, c in found.items()
    ]


#: How the resting arm's own contacts are marked (:func:`own_label`).
RESTING_ARM = " (resting arm)"


def own_label(key: tuple[str, bool]) -> str:
    """How an own contact of :func:`scene_contacts` is named: ``"torso"``, ``"left thigh
    (resting arm)"``."""
    part, resting = key
    return f"{part}{RESTING_ARM}" if resting else part


def describe_own(own: dict, first_frame: int) -> list[str]:
    """A warning line per own contact of :func:`scene_contacts` (``describe_own_contact``)."""
    from ..core.assess import describe_own_contact

    return [
        describe_own_contact(part, part_names(c), c.frames, c.depth_m or 0.0, first_frame, resting)
        for (part, resting), c in own.items()
    ]
