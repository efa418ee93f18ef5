"""The baked body against the scene's objects (addon/clearance.py), on the real rig and skin."""

import math

import bmesh
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from test_workflow import add_target  # noqa: E402


def add_box(scene, name, size, location, collection=None):
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.scale(bm, vec=size, verts=bm.verts)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    (collection or scene.collection).objects.link(obj)
    obj.location = location
    return obj


def mannequin(scene):
    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
    return bpy.context.object


def contact_lines(pred, name):
    return [w for w in pred.warnings if f"through the scene's {name!r}" in w]


def frames_of(line):
    """The frame numbers a warning line names ("in frames 12-14, 20 (...").)"""
    runs = line.split(" in frame")[1].lstrip("s ").split(" (")[0].split(":")[0]
    out = []
    for run in runs.split(", "):
        a, _, b = run.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def panel_across(scene, obj, goal, name="Panel", collection=None):
    """A thin panel (0.5 x 0.02 x 0.5 m) square to the forward axis, 0.1 m before ``goal``."""
    from ergoreach.addon import convert

    centre = np.asarray(goal, dtype=float) - [0.0, 0.10, 0.0]
    size = 1.0 / convert.metres_per_unit(scene)
    panel = add_box(scene, name, (0.5 * size, 0.02 * size, 0.5 * size),
                    tuple(convert.model_to_world(obj, centre)), collection)  # fmt: skip
    panel.rotation_euler = obj.matrix_world.to_euler()
    return panel, centre


def test_a_reach_to_the_floor_under_the_desk_says_it_takes_the_head_through_the_desk(scene):
    """The demo's workstation and a target on the floor under the desk: the torso bends
    forward under the desk top, so the head and torso pass through it. The warning names the
    desk, the parts and scene frames within the bake; the action keeps them; the scene is back
    at the reach's start. Switched off, nothing is said or kept."""
    from ergoreach.addon import convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_target(scene, "Floor", tuple(convert.model_to_world(obj, [0.30, 0.40, -0.40])))
    scene.frame_set(10)
    action, pred, _ = workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT",
                                          allow_clamp=True)  # fmt: skip
    desk = contact_lines(pred, "Desk")
    assert len(desk) == 1
    assert desk[0].startswith("the head, neck, torso")
    frames = frames_of(desk[0])
    assert 10 < frames[0] and frames[-1] <= 10 + len(pred.theta) - 1
    assert "cm into it" in desk[0]
    assert workflow.contacts(action)["Desk"] == frames
    assert workflow.contact_runs(action)["Desk"] in desk[0]
    assert scene.frame_current == 10
    scene.frame_set(10)
    action, pred, _ = workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT",
                                          allow_clamp=True, replace=True,
                                          check_scene=False)  # fmt: skip
    assert not [w for w in pred.warnings if "through the scene's" in w]
    assert workflow.contacts(action) == {}


@pytest.mark.parametrize("placed", ["at the origin", "moved, turned, in centimetres"])
def test_a_panel_across_the_hands_path_is_named_and_one_beside_it_is_not(scene, placed):
    """A thin panel standing across the straight path of a reach in the open is passed through
    by the hand (or the forearm behind it) in the middle of the reach; raised 0.4 m, the same
    reach says nothing. The same with the mannequin moved and turned in a scene measured in
    centimetres (the skin's coordinates, the scene's units and the depth in metres)."""
    if placed == "at the origin":
        _panel_across_the_path(scene)
        return
    scene.unit_settings.scale_length = 0.01
    try:
        _panel_across_the_path(scene, moved=True)
    finally:
        scene.unit_settings.scale_length = 1.0


def _panel_across_the_path(scene, moved=False):
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    if moved:
        obj.location = (120.0, -40.0, 0.0)
        obj.rotation_euler = (0.0, 0.0, math.radians(35.0))
        bpy.context.view_layer.update()
    goal = np.array([0.30, 0.55, 0.25])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    panel, centre = panel_across(scene, obj, goal)
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1)
    lines = contact_lines(pred, "Panel")
    assert len(lines) == 1, pred.warnings
    assert "right hand" in lines[0] or "right forearm" in lines[0]
    assert 1 < frames_of(lines[0])[0] < len(pred.theta)
    depth = float(lines[0].split("reaching up to ")[1].split(" cm")[0])
    assert 0.5 <= depth <= 1.01  # at most half the panel's 2 cm thickness
    panel.location = tuple(convert.model_to_world(obj, centre + [0.0, 0.0, 0.40]))
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1,
                                     replace=True)  # fmt: skip
    assert not contact_lines(pred, "Panel"), pred.warnings


@pytest.mark.parametrize("hand", ["RIGHT", "LEFT"])
def test_a_path_through_a_small_panel_on_the_way_is_bowed_around_it(scene, hand, capsys):
    """A small panel (10 x 2 x 10 cm, square to the path) 9 cm below the straight path's chord,
    45% of the way along it, which the hand clips on its way up: the straight bake
    (``avoid_scene=False``) takes the hand through it in the middle of the reach; by default
    the path bows around it, the action keeps no contact with it, and the first line says what
    the straight path did and which bow passes it by. The left hand bows the mirrored way."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    side = 1.0 if hand == "RIGHT" else -1.0
    goal = np.array([0.30 * side, 0.50, 0.20])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    action, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand=hand, frame_start=1,
                                          avoid_scene=False)  # fmt: skip
    n = len(pred.theta)

    def path_of(action):  # the grip point's path in the mannequin's frame
        return np.array(action[convert.BAKE_KEY]["path"]).reshape(-1, 3)

    path = path_of(action)
    chord = path[-1] - path[0]
    along = (path - path[0]) @ chord / (chord @ chord)
    # 45%, not half way: at half way the pass ends in the last frame the hand is tested (on
    # Blender 4.2 on an AVX-512 machine), so it cannot be told from one that goes on to the end
    middle = path[int(np.argmin(np.abs(along - 0.45)))]
    up = np.array([0.0, 0.0, 1.0]) - chord[2] / (chord @ chord) * chord
    size = 1.0 / convert.metres_per_unit(scene)
    panel = add_box(
        scene,
        "Panel",
        (0.10 * size, 0.02 * size, 0.10 * size),
        tuple(convert.model_to_world(obj, middle - 0.09 * up / np.linalg.norm(up))),
    )
    # square to the path: its thin side along the chord
    look = convert.vector(convert.model_to_world_matrix(obj)[:3, :3] @ chord)
    panel.rotation_euler = look.to_track_quat("Y", "Z").to_euler()
    bpy.context.view_layer.update()
    action, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand=hand, frame_start=1,
                                          replace=True, avoid_scene=False)  # fmt: skip
    lines = contact_lines(pred, "Panel")
    assert len(lines) == 1 and f"{hand.lower()} hand" in lines[0], pred.warnings
    assert 1 < frames_of(lines[0])[0] and frames_of(lines[0])[-1] < n
    assert "Panel" in workflow.contacts(action)
    action, pred, described = workflow.bake_reach(bpy.context, target="Goal", hand=hand,
                                                  frame_start=1, replace=True)  # fmt: skip
    first = pred.warnings[0]
    assert first.startswith(f"the straight path took the {hand.lower()}"), first
    assert "through the scene's 'Panel' (frames " in first
    # (the bows tried before it, 0.105 m either way and 0.210 m forward and up, do not)
    assert ("; the hand's path bows 0.210 m outward and up around it instead (Bow Around the "
            "Scene off, --straight or avoid_scene=False keeps it straight)") in first  # fmt: skip
    assert contact_lines(pred, "Panel") == [first]  # the bow's line alone names it
    assert "Panel" not in workflow.contacts(action)
    assert pred.final_error < 1e-3 and "the path bowed 0.210 m outward and up" in described
    # the bowed path leaves the chord by the bow named, on the reaching hand's side
    bow, toward = 0.12 * 1.75, "OUTWARD_UP"
    off = path_of(action) - path[0]
    off = off - np.outer(off @ chord / (chord @ chord), chord)
    widest = off[np.argmax(np.linalg.norm(off, axis=1))]
    want = bow * workflow.BOW_DIRECTIONS[toward] * ((1, 1, 1) if side > 0 else workflow.MIRROR_X)
    want = want - (want @ chord) / (chord @ chord) * chord
    np.testing.assert_allclose(widest, want, atol=0.01)
    # the operator's avoid_scene (the sidebar's Bow Around the Scene) keeps it straight
    assert bpy.ops.ergoreach.bake_reach(target="Goal", hand=hand, frame_start=1, replace=True,
                                        avoid_scene=False) == {"FINISHED"}  # fmt: skip
    assert "Panel" in workflow.contacts(bpy.data.objects[obj.name].animation_data.action)
    # and so does the command line's --straight
    from ergoreach.addon import command

    world = convert.model_to_world(obj, goal) * convert.metres_per_unit(scene)
    where = ",".join(f"{v:.4f}" for v in world)
    for extra, bowed in (([], True), (["--straight"], False)):
        capsys.readouterr()
        scene.frame_set(1)
        args = ["bake", "--target", where, "--hand", hand.lower(), *extra]
        assert command.main(args) == 0
        out = capsys.readouterr().out
        assert ("the straight path took" in out) == bowed, out
        assert ("passes through the scene's 'Panel'" in out) != bowed, out


def test_which_bow_passes_the_scene_by(scene, monkeypatch):
    """The bow around the scene, on checks made up for it: only what the reaching arm alone
    passes through on the way calls for it (not with the torso, not from the first frame, not
    into the frames near the end where the hand is spared, not the target's parent, not the
    resting arm); a bow through another object, into a part of the body the straight path was
    clear of, deeper (by more than 5 mm) into an object it still passes, stopping shorter,
    whose check failed, or that is still in the object with the hand tested in every frame
    is passed over; when no bow passes it by, the straight path is baked again and says so."""
    from dataclasses import replace

    from ergoreach.addon import clearance, convert, ids, workflow
    from ergoreach.core.errors import ErgoReachError

    obj = mannequin(scene)
    goal = add_target(scene, "Goal", tuple(convert.model_to_world(obj, (0.30, 0.50, 0.20))))
    opts = workflow.BakeOptions.of(target="Goal", hand="RIGHT")
    real = workflow._bake_once(bpy.context, None, replace(opts, avoid_scene=False))
    n = len(real.pred.theta)
    near = np.linalg.norm(real.pred.hand - real.pred.target[-1], axis=1) <= 0.1 * 1.75
    spared = int(np.argmax(near))  # the first frame the hand is not tested in
    assert 10 < spared < n - 1

    def contact(parts, first, last, depth_cm=1.0):
        on = np.zeros(n, dtype=bool)
        on[first : last + 1] = True
        return clearance.Contact(on, set(parts), depth_cm / 100.0)

    panel = contact({ids.HAND, ids.FOREARM}, 4, 8)
    mid = dict(found={"Panel": panel}, own={})
    assert workflow._arm_passes(replace(real, **mid)) == {"Panel": panel}
    late = contact({ids.HAND}, 4, spared - 2)  # clear again in the last tested frame
    assert set(workflow._arm_passes(replace(real, found={"Panel": late}, own={}))) == {"Panel"}
    for found in ({"Panel": contact({ids.HAND, ids.SPINE}, 4, 8)},  # the torso too
                  {"Panel": contact({ids.HAND}, 0, 8)},  # from the first frame
                  {"Panel": contact({ids.HAND}, 4, spared - 1)},  # up to where it is spared
                  {"Panel": contact({ids.FOREARM}, 4, n - 1)},  # to the end
                  {"Panel": contact({ids.HAND_L}, 4, 8)},  # the resting hand
                  {"Panel": contact(set(), 4, 8)}):  # fmt: skip
        assert workflow._arm_passes(replace(real, found=found, own={})) == {}, found
    holder = add_box(scene, "Holder", (0.1, 0.1, 0.1), (0.0, 0.0, -5.0))
    goal.parent = holder
    assert workflow._arm_passes(replace(real, found={"Holder": panel}, own={}), goal) == {}
    goal.parent = None
    left = replace(real, hand="LEFT", found={"Panel": contact({ids.FOREARM_L}, 4, 8)}, own={})
    assert set(workflow._arm_passes(left)) == {"Panel"}
    desk = contact({ids.HAND}, n - 3, n - 1, depth_cm=1.0)  # at the end: allowed, not deeper
    straight = replace(real, found={"Panel": panel, "Desk": desk}, own={})
    calls = []

    def run(bows, every=lambda found: {}):
        calls.clear()

        def fake(context, mannequin, o):
            key = (round(o.bow / 1.75, 2), o.bow_toward)
            calls.append(key)
            if not o.bow:
                return straight
            made = bows.get(key, "raise")
            if made == "raise":
                raise ErgoReachError("out of reach along this bow")
            found, own, short = made
            error = real.pred.hand_error.copy()
            error[-1] += short
            pred = replace(real.pred, hand_error=error)
            return replace(real, found=found, own=own, pred=pred)

        checked = []

        def every_frame(context, mannequin, start, count, hand, touching, *rest, **kw):
            assert not np.any(touching)  # the hand tested near the target too
            checked.append(calls[-1])
            return every(calls[-1])

        monkeypatch.setattr(workflow, "_bake_once", fake)
        monkeypatch.setattr(clearance, "scene_contacts", every_frame)
        return workflow._around_the_scene(bpy.context, opts, straight, {"Panel": panel})

    FWD, OUT = "FORWARD_UP", "OUTWARD_UP"
    torso = {("torso", False): contact({ids.FOREARM}, 4, 6)}
    desk_ok = {"Desk": desk}
    _, pred, described = run({(0.06, FWD): ({"Shelf": panel}, {}, 0.0),  # another object
                              (0.06, OUT): (desk_ok, torso, 0.0),  # into the torso
                              (0.12, FWD): ({"Desk": contact({ids.HAND}, n - 3, n - 1, 1.6)},
                                            {}, 0.0),  # 6 mm deeper into the desk
                              (0.12, OUT): ({}, {}, 0.02),  # 2 cm shorter
                              (0.18, FWD): (None, None, 0.0),  # the check failed
                              (0.18, OUT): (desk_ok, {}, 0.0)})  # fmt: skip
    assert (
        "through the scene's 'Panel' (frames 5-9, up to 1.0 cm into it); the hand's path "
        "bows 0.315 m outward and up around it instead (Bow Around the Scene off"
    ) in pred.warnings[0], pred.warnings
    assert calls == [(0.06, FWD), (0.06, OUT), (0.12, FWD), (0.12, OUT), (0.18, FWD), (0.18, OUT)]
    assert described.endswith("the path bowed 0.315 m outward and up")
    # the same bows, but with the hand tested in every frame the last is still in the panel
    _, pred, _ = run({(0.06, FWD): ({}, {}, 0.0), (0.18, OUT): (desk_ok, {}, 0.0)},
                     every=lambda key: {"Panel": panel} if key == (0.06, FWD) else {})  # fmt: skip
    assert "bows 0.315 m outward and up around it instead" in pred.warnings[0], pred.warnings
    # none passes it by: the straight path again, and the line says so
    _, pred, _ = run({(0.06, FWD): ({"Panel": panel}, {}, 0.0)})
    assert "did not pass it by without passing through something else" in pred.warnings[0]
    assert len(calls) == 7 and calls[-1] == (0.0, "FORWARD_UP")


def test_a_mirrored_panel_and_one_in_a_collection_instance_are_found_too(scene):
    """A panel scaled by -1 (its faces wind inwards) and a panel seen only through a collection
    instance (linked furniture) are tested like any other."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    goal = np.array([0.30, 0.55, 0.25])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    panel, _ = panel_across(scene, obj, goal)
    panel.scale = (-1.0, 1.0, 1.0)
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1)
    assert contact_lines(pred, "Panel"), pred.warnings
    bpy.data.objects.remove(panel)
    furniture = bpy.data.collections.new("Furniture")  # not linked to the scene itself
    panel_across(scene, obj, goal, "Panel", collection=furniture)
    inst = bpy.data.objects.new("Office", None)
    inst.instance_type, inst.instance_collection = "COLLECTION", furniture
    scene.collection.objects.link(inst)
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1,
                                     replace=True)  # fmt: skip
    assert contact_lines(pred, "Office: Panel"), pred.warnings


def test_the_seated_body_and_the_target_are_not_tested_but_the_targets_parent_is(scene):
    """The seat overlaps the pelvis and thighs in every frame, which is not a collision (with
    the seated bones tested, it would be one); a mesh box as the target, which the hand ends in,
    is no collision, but it is one when it is not the target; a target parented to a panel
    across the path leaves the panel tested; a second mannequin in the same seat is no
    obstacle."""
    from ergoreach.addon import clearance, convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    for name in list(bpy.data.objects.keys()):
        if name not in ("Seat", obj.name) and bpy.data.objects[name].parent is None:
            if name != clearance._body_object(obj).name:
                bpy.data.objects.remove(bpy.data.objects[name])
    bpy.data.objects["Seat"].location.z += 0.02 / convert.metres_per_unit(scene)
    goal = np.array([0.30, 0.55, 0.25])
    cup = add_box(scene, "Cup", (0.08, 0.08, 0.10), tuple(convert.model_to_world(obj, goal)))
    cup.rotation_euler = obj.matrix_world.to_euler()
    bpy.ops.ergoreach.add_mannequin(stature=1.60, sex="FEMALE")  # in the same place
    bpy.context.object.location = obj.location
    bpy.context.view_layer.objects.active = obj
    action, pred, _ = workflow.bake_reach(bpy.context, obj.name, target="Cup", frame_start=1)
    assert not [w for w in pred.warnings if "through the scene's" in w], pred.warnings
    count = len(pred.theta)
    never = np.zeros(count, dtype=bool)
    found = clearance.scene_contacts(bpy.context, obj, 1, count, "RIGHT", never, (cup,))
    assert found == {}, found
    found = clearance.scene_contacts(bpy.context, obj, 1, count, "RIGHT", never, ())
    assert set(found) == {"Cup"} and found["Cup"].frames[-1]
    seated = clearance.SEATED
    try:
        clearance.SEATED = ()
        found = clearance.scene_contacts(bpy.context, obj, 1, count, "RIGHT", never, (cup,))
    finally:
        clearance.SEATED = seated
    assert found["Seat"].frames.all()
    # the target's parent is tested
    panel, _ = panel_across(scene, obj, goal)
    bpy.context.view_layer.update()
    goal_empty = add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    goal_empty.parent = panel
    goal_empty.matrix_parent_inverse = panel.matrix_world.inverted()
    _, pred, _ = workflow.bake_reach(bpy.context, obj.name, target="Goal", frame_start=1,
                                     replace=True)  # fmt: skip
    assert contact_lines(pred, "Panel"), pred.warnings


def test_a_reach_that_leaves_what_the_hand_held_does_not_pass_through_it(scene):
    """To a box on the desk and back: the way back starts with the hand in the box, which is
    not a collision (the hand is not tested near the path's start or end)."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    box = add_box(scene, "Box", (0.08, 0.08, 0.10),
                  tuple(convert.model_to_world(obj, [0.30, 0.55, 0.25])))  # fmt: skip
    box.rotation_euler = obj.matrix_world.to_euler()
    add_target(scene, "Away", tuple(convert.model_to_world(obj, [0.45, 0.10, 0.45])))
    _, there, _ = workflow.bake_reach(bpy.context, obj.name, target="Box", frame_start=1)
    start = len(there.theta) + 5
    _, back, _ = workflow.bake_reach(bpy.context, obj.name, target="Away", frame_start=start,
                                     replace=True)  # fmt: skip
    assert not contact_lines(back, "Box"), back.warnings


def test_depth_inside_a_closed_box(scene):
    """The depth of points inside a closed mesh: 0 outside, the distance to the nearest face
    inside (a 1 m cube at the origin), whichever way its faces wind."""
    from ergoreach.addon import clearance
    from mathutils.bvhtree import BVHTree

    box = add_box(scene, "Cube", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    box.scale = (-1.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    ev = box.evaluated_get(bpy.context.evaluated_depsgraph_get())
    co, tris, closed = clearance._mesh_arrays(ev, np.array(box.matrix_world))
    assert closed
    tree = BVHTree.FromPolygons(co.tolist(), tris.tolist())

    def inside(points, tree):
        return clearance._inside(points, tree)[0]

    assert list(inside(np.array([[0.0, 0.0, 0.7], [0.8, 0.0, 0.0]]), tree)) == [0.0, 0.0]
    assert inside(np.array([[0.0, 0.0, 0.45]]), tree)[0] == pytest.approx(0.05)
    assert inside(np.array([[0.1, 0.0, 0.0]]), tree)[0] == pytest.approx(0.4)
    # a point outside, a rounding error behind a side face's plane, 0.1 m in front of a tilted
    # slab (the demo's backrest in a skin's coordinates, as found): its nearest point is
    # reported on the side face; it is not inside
    corners = [(0.22, 0.14177434, 0.40813133), (0.21999999, 0.27118386, 0.89109421),
               (0.22000001, 0.10313731, 0.41848409), (0.21999999, 0.23254683, 0.90144697),
               (-0.21999999, 0.1417743, 0.40813133), (-0.22000001, 0.27118382, 0.89109421),
               (-0.21999999, 0.10313727, 0.41848409), (-0.22, 0.23254679, 0.90144697)]  # fmt: skip
    order = [4, 6, 5, 7, 0, 2, 1, 3]  # to the demo box's vertex order (x, y, z bits)
    slab_mesh = bpy.data.meshes.new("Slab")
    slab_mesh.from_pydata([corners[i] for i in order], [],
                          [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
                           (1, 5, 7, 3)])  # fmt: skip
    slab = bpy.data.objects.new("Slab", slab_mesh)
    scene.collection.objects.link(slab)
    ev = slab.evaluated_get(bpy.context.evaluated_depsgraph_get())
    co, tris, closed = clearance._mesh_arrays(ev, np.eye(4))
    tree = BVHTree.FromPolygons(co.tolist(), tris.tolist())
    point = np.array([[0.21998563, 0.11497785, 0.85967648]])
    assert closed and inside(point, tree)[0] == 0.0
    assert inside(np.array([[0.0, 0.19, 0.65]]), tree)[0] > 0.01  # the slab's middle
    plane = bpy.data.meshes.new("Plane")
    plane.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
    sheet = bpy.data.objects.new("Sheet", plane)
    scene.collection.objects.link(sheet)
    ev = sheet.evaluated_get(bpy.context.evaluated_depsgraph_get())
    assert not clearance._mesh_arrays(ev)[2]


def test_the_design_check_names_what_each_body_passes_through(scene):
    from ergoreach.addon import convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_target(scene, "Floor", tuple(convert.model_to_world(obj, [0.30, 0.40, -0.40])))
    add_target(scene, "Open", tuple(convert.model_to_world(obj, [0.60, 0.10, 0.10])))
    rows = workflow.design_check(bpy.context, "Floor", "M50", hand="RIGHT")
    assert "Desk" in rows[0]["collides_with"].split(", ")
    assert workflow.design_check(bpy.context, "Open", "M50", hand="RIGHT")[0]["collides_with"] == ""
    # side by side, the bodies moved away from the furniture are not checked
    rows = workflow.design_check(bpy.context, "Floor", "F5,M50", layout="SIDE_BY_SIDE",
                                 hand="RIGHT")  # fmt: skip
    assert "Desk" in rows[0]["collides_with"] and rows[1]["collides_with"] is None


def test_the_design_check_seats_every_body_against_the_same_backrest(scene):
    """The Design Check's bodies sit as in the active mannequin's chair: each skin's back (its
    rearmost torso point, at rest) within 3 mm of the active one's, their L5/S1 apart along
    the seat's forward axis only; a reach forward and down then takes none of them (F5, M50,
    M95) through the demo's backrest, which M95 leaned through when seated by its L5/S1."""
    from ergoreach.addon import clearance, convert, demo, ids, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_target(scene, "Low", tuple(convert.model_to_world(obj, [0.60, 0.00, 0.20])))

    def back(o):  # the rearmost torso point of the rest pose, along the active one's forward
        body = clearance._body_object(o)
        spine = body.vertex_groups[ids.SPINE].index
        rows = [v.index for v in body.data.vertices
                if any(g.group == spine and g.weight > 0.5 for g in v.groups)]  # fmt: skip
        co = np.array([tuple(body.matrix_world @ body.data.vertices[i].co) for i in rows])
        return float(np.min(convert.world_to_model(obj, co)[:, 1]))

    rows = workflow.design_check(bpy.context, "Low", "F5,M50,M95", hand="RIGHT")
    assert all("Backrest" not in r["collides_with"] for r in rows), rows
    for r in rows:
        other = bpy.data.objects[r["mannequin"]]
        assert abs(back(other) - back(obj)) < 0.003, r["body"]
        offset = convert.world_to_model(obj, np.array(other.matrix_world.translation))
        assert abs(offset[0]) < 1e-6
    big = bpy.data.objects[rows[2]["mannequin"]]
    ahead = convert.world_to_model(obj, np.array(big.matrix_world.translation))
    assert ahead[1] > convert.world_to_model(obj, np.array(obj.matrix_world.translation))[1] + 0.005


def test_the_design_check_seats_its_bodies_on_a_scaled_mannequins_seat(scene):
    """The active mannequin scaled 0.9 (a smaller body, on a seat 0.9 as high): the Design
    Check's bodies sit on that seat, not on one of its unscaled height, backs aligned too."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    obj.scale = (0.9, 0.9, 0.9)
    bpy.context.view_layer.update()
    add_target(scene, "Ahead", tuple(convert.model_to_world(obj, [0.30, 0.50, 0.20])))
    rows = workflow.design_check(bpy.context, "Ahead", "F5,M95", hand="RIGHT")
    for r in rows:
        other = bpy.data.objects[r["mannequin"]]
        assert other.ergoreach.seat_height == pytest.approx(0.9 * obj.ergoreach.seat_height)
        # L5/S1 above the seat: the body's own (its pelvis height less its seat), in metres
        z = convert.model_to_world(other, [0.0, 0.0, 0.0])[2]
        own = other.ergoreach.pelvis_height - other.ergoreach.seat_height
        assert z - 0.9 * obj.ergoreach.seat_height == pytest.approx(own, abs=1e-4)


def test_an_action_keeps_the_contacts_of_each_reach_appended_to_it(scene):
    """Two reaches in one action (the second appended with Replace, the first at negative
    frames): the action's contacts hold both reaches' frames; baking the first one's frames
    again without the check drops only its own."""
    from ergoreach.addon import convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_target(scene, "Floor", tuple(convert.model_to_world(obj, [0.30, 0.40, -0.40])))
    add_target(scene, "Desk top", tuple(convert.model_to_world(obj, [0.25, 0.45, 0.25])))
    action, first, _ = workflow.bake_reach(bpy.context, target="Desk top", hand="RIGHT",
                                           frame_start=-40)  # fmt: skip
    assert contact_lines(first, "Desk")  # up through the desk's edge from the thigh
    end = -40 + len(first.theta) - 1
    desk_first = workflow.contacts(action)["Desk"]
    assert desk_first and -40 < min(desk_first) and max(desk_first) <= end
    workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT", replace=True,
                        frame_start=end + 10, allow_clamp=True)  # fmt: skip
    both = workflow.contacts(action)["Desk"]
    assert set(desk_first) <= set(both) and max(both) > end + 10
    workflow.bake_reach(bpy.context, target="Desk top", hand="RIGHT", frame_start=-40,
                        replace=True, check_scene=False)  # fmt: skip
    left = workflow.contacts(action)["Desk"]
    assert left and min(left) > end + 10


def test_the_command_line_can_skip_the_scene_check(scene, capsys):
    from ergoreach.addon import command, convert

    obj = mannequin(scene)
    goal = [0.30, 0.55, 0.25]
    world = convert.model_to_world(obj, goal) * convert.metres_per_unit(scene)
    panel_across(scene, obj, goal)
    target = ",".join(f"{v:.4f}" for v in world)
    assert command.main(["bake", "--target", target, "--no-gaze"]) == 0
    assert "through the scene's 'Panel'" in capsys.readouterr().out
    assert command.main(["bake", "--target", target, "--no-scene-check"]) == 0
    assert "through the scene's" not in capsys.readouterr().out


def rolling_chair(scene, how):
    """A mannequin on a chair (an empty) that rolls 0.6 m to its right over frames 1-26, into a
    tall wall beside it, carrying it as its parent or by a Child Of constraint (``how``); a
    target "Goal" ahead. The scene is at frame 1."""
    from ergoreach.addon import convert

    obj = mannequin(scene)
    chair = add_target(scene, "Chair", tuple(obj.matrix_world.translation))
    if how == "parent":
        obj.parent = chair
        obj.matrix_parent_inverse = chair.matrix_world.inverted()
    else:
        child_of = obj.constraints.new("CHILD_OF")
        child_of.target = chair
        child_of.inverse_matrix = chair.matrix_world.inverted()
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, [0.25, 0.45, 0.30])))
    right = np.array(convert.model_to_world(obj, [1.0, 0.0, 0.0])) - np.array(
        convert.model_to_world(obj, [0.0, 0.0, 0.0])
    )
    wall = add_box(scene, "Wall", (0.02, 1.2, 1.2),
                   tuple(convert.model_to_world(obj, [0.55, 0.0, 0.3])))  # fmt: skip
    wall.rotation_euler = obj.matrix_world.to_euler()
    chair.keyframe_insert("location", frame=1)
    chair.location = tuple(np.array(chair.location) + 0.6 * right)
    chair.keyframe_insert("location", frame=26)
    scene.frame_set(1)
    return obj


def test_a_mannequin_carried_into_an_object_by_its_chair_is_found(scene):
    """The mannequin parented to a chair that rolls 0.6 m to its right during the reach, into
    a tall panel beside it: the panel is named in the late frames only (the scene is taken at
    the first frame, the mannequin's place in every frame)."""
    from ergoreach.addon import workflow

    obj = rolling_chair(scene, "parent")
    _, pred, _ = workflow.bake_reach(bpy.context, obj.name, target="Goal", frame_start=1,
                                     duration=1.0, gaze=False)  # fmt: skip
    (line,) = contact_lines(pred, "Wall")
    frames = frames_of(line)
    assert frames[0] > 5 and frames[-1] == len(pred.theta)


def _over(points, half, metres):
    """The most any of ``points`` (a box's own frame) lies inside the box of half sizes
    ``half`` beyond the threshold there (5 mm, or a quarter of the box's thickness across its
    nearest face), m; -inf when none is inside."""
    from ergoreach.addon import clearance

    room = half - np.abs(points)
    axis = np.argmin(room, axis=1)
    d = room[np.arange(len(points)), axis] * metres
    need = np.minimum(clearance.TOUCH_DEPTH_M, 0.25 * 2 * half[axis] * metres)
    return float(np.where(d > 0, d - need, -np.inf).max(initial=-np.inf))


@pytest.mark.parametrize(
    "goal",
    [
        (0.30, 0.40, -0.40),
        (0.25, 0.45, 0.25),
        (-0.62, 0.35, 0.15),
        (0.50, -0.15, 0.30),
        (0.05, 0.78, 0.70),
    ],  # fmt: skip
)
def test_the_check_agrees_with_an_exact_test_of_the_skin_in_each_box(scene, goal):
    """The demo's furniture is boxes: a skin vertex is inside one exactly when it lies within
    its half sizes in the box's own frame. Over the hard reaches (floor under the desk, up
    through the desk's edge, far left, behind through the backrest, to the shelf), the frames
    the check reports for each box are those where a tested skin vertex lies at least 5 mm
    inside it, or an edge of a tested skin polygon runs through it (both ends outside) with the
    middle of its stretch inside at least 5 mm deep (to within 0.5 mm of that threshold, the
    trees being single precision)."""
    from ergoreach.addon import clearance, convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    action, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="AUTO", frame_start=1,
                                          allow_clamp=True)  # fmt: skip
    hand = action[convert.HAND_KEY]
    reported = {k: set(v) for k, v in workflow.contacts(action).items()}
    body = clearance._body_object(obj)
    bones = clearance._dominant_bones(body)
    own = "hand.R" if hand == "RIGHT" else "hand.L"
    size = obj.ergoreach.stature * convert.body_scale(obj)
    reach = clearance.TOUCH_SHARE * size
    # (the hand starts on the thigh, in nothing: only the path's end excuses it)
    touching = np.linalg.norm(pred.hand - pred.target[-1], axis=1) <= reach
    big = [o for o in scene.objects if o.type == "MESH" and o.parent is None
           and o.name not in ("Button", "Shelf item", "Desk item left", "Floor item right")
           and not clearance._belongs_to_mannequin(o)]  # fmt: skip
    polygons = [tuple(p.vertices) for p in body.data.polygons]
    seated = np.isin(bones, clearance.SEATED)
    ends = [(p[i], p[(i + 1) % len(p)]) for p in polygons for i in range(len(p))]
    edge_of = np.repeat(np.arange(len(polygons)), [len(p) for p in polygons])
    seated_p = np.array([seated[list(p)].any() for p in polygons])
    hand_p = np.array([(bones[list(p)] == own).any() for p in polygons])
    ends = np.array(ends)
    exact: dict[str, set] = {}
    near_threshold: dict[str, set] = {}
    metres = convert.metres_per_unit(scene)
    for k in range(len(pred.theta)):
        scene.frame_set(1 + k)
        ev = body.evaluated_get(bpy.context.evaluated_depsgraph_get())
        co = clearance._vertices(ev) @ np.array(body.matrix_world)[:3, :3].T
        co += np.array(body.matrix_world)[:3, 3]
        tested = ~seated & ~((bones == own) & touching[k])
        tested_edges = ends[~(seated_p | (hand_p & touching[k]))[edge_of]]
        for box in big:
            m = np.array(box.matrix_world)
            inv = np.linalg.inv(m[:3, :3])
            local = (co - m[:3, 3]) @ inv.T
            half = np.abs(np.array([v.co[:] for v in box.data.vertices])).max(axis=0)
            inner = np.min(half - np.abs(local), axis=1)
            depth = _over(local[tested], half, metres)
            # edges through the box, both ends outside: the slab test on each
            a, b = local[tested_edges[:, 0]], local[tested_edges[:, 1]]
            out = (inner[tested_edges[:, 0]] < 0) & (inner[tested_edges[:, 1]] < 0)
            d = b - a
            with np.errstate(divide="ignore", invalid="ignore"):
                t0 = np.where(d != 0, (-half - a) / d, -np.inf)
                t1 = np.where(d != 0, (half - a) / d, np.inf)
            lo = np.max(np.minimum(t0, t1), axis=1).clip(0.0, 1.0)
            hi = np.min(np.maximum(t0, t1), axis=1).clip(0.0, 1.0)
            flat_out = np.any((d == 0) & (np.abs(a) > half), axis=1)
            through = out & ~flat_out & (hi > lo)
            mid = a + (0.5 * (lo + hi))[:, None] * d
            if through.any():
                depth = max(depth, _over(mid[through], half, metres))
            if depth >= 0.0:
                exact.setdefault(box.name, set()).add(1 + k)
            if abs(depth) < 5e-4:
                near_threshold.setdefault(box.name, set()).add(1 + k)
    assert exact, "no reach went into the furniture: the test would test nothing"
    for box in big:
        got, want = reported.get(box.name, set()), exact.get(box.name, set())
        assert got ^ want <= near_threshold.get(box.name, set()), (box.name, got, want)


def test_a_thin_panel_turned_across_the_path_is_found(scene):
    """A 6 mm panel turned 45 deg about the vertical, across the path: no skin vertex lies a
    quarter of its thickness inside it in most frames, but the skin's edges run through it."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    goal = np.array([0.30, 0.55, 0.25])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    panel, _ = panel_across(scene, obj, goal)
    panel.scale = (1.0, 0.3, 1.0)  # 6 mm
    panel.rotation_euler.z += math.radians(45.0)
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1)
    (line,) = contact_lines(pred, "Panel")
    assert len(frames_of(line)) >= 3


def test_a_bead_inside_the_head_is_found(scene):
    """A 2 cm cube inside the head: no skin vertex is inside it, it is inside the skin."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    bone = ev.pose.bones["head"]
    middle = obj.matrix_world @ ((bone.head + bone.tail) / 2)
    size = 0.02 / convert.metres_per_unit(scene)
    add_box(scene, "Bead", (size, size, size), tuple(middle))
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, [0.30, 0.55, 0.25])))
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1,
                                     gaze=False)  # fmt: skip
    (line,) = contact_lines(pred, "Bead")
    assert line.startswith("the head passes through") and frames_of(line)[0] == 1
    # the line says how deep the bead lies inside the head, not that the head reaches into it
    assert "into it" not in line
    deep = float(line.split("it lies up to ")[1].split(" cm inside the body")[0])
    assert 3.0 < deep < 15.0, line


def test_what_a_scene_may_hold_does_not_stop_the_check(scene):
    """An empty curve, an object with a 70-character name, a room (a closed box around the
    mannequin, its normals in or out), a box with one face flipped (not consistently wound:
    taken as open) and a Subdivision Surface on the skin: the check runs, finds the panel in
    the path (under its long name), not the room, and leaves the skin's modifier on."""
    from ergoreach.addon import clearance, convert, workflow

    obj = mannequin(scene)
    body = clearance._body_object(obj)
    sub = body.modifiers.new("Smooth", "SUBSURF")
    curve = bpy.data.objects.new("Nothing", bpy.data.curves.new("Nothing", "CURVE"))
    scene.collection.objects.link(curve)
    goal = np.array([0.30, 0.55, 0.25])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    long_name = "Panel " + "x" * 56  # Blender's names stop at 63 bytes
    panel, _ = panel_across(scene, obj, goal, name=long_name)
    room = add_box(scene, "Room", (6.0, 6.0, 4.0), tuple(convert.model_to_world(obj, [0, 0, 0.5])))
    room.scale = (-1.0, 1.0, 1.0)  # normals inwards
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1)
    assert not [w for w in pred.warnings if workflow.CHECK_FAILED in w], pred.warnings
    assert contact_lines(pred, panel.name)
    assert not contact_lines(pred, "Room")
    assert sub.show_viewport
    # one face flipped: two faces per edge, but not wound the same way
    flipped = bpy.data.meshes.new("Flipped")
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.faces.ensure_lookup_table()
    bm.faces[0].normal_flip()
    bm.to_mesh(flipped)
    bm.free()
    odd = bpy.data.objects.new("Odd", flipped)
    scene.collection.objects.link(odd)
    ev = odd.evaluated_get(bpy.context.evaluated_depsgraph_get())
    assert clearance._mesh_arrays(ev)[2] is False
    ev = room.evaluated_get(bpy.context.evaluated_depsgraph_get())
    assert clearance._mesh_arrays(ev)[2] is True


@pytest.mark.parametrize("how", ["keyed", "driven", "driven by index"])
def test_a_skin_modifier_whose_visibility_is_animated_does_not_stop_the_check(scene, how):
    """A Subdivision Surface on the skin whose viewport visibility is keyframed (off when the
    bake starts, on from frame 10) or driven (on): the check still tests the armature's skin
    alone, finds the panel, and leaves the modifier, its keys and its driver as they were."""
    from ergoreach.addon import clearance, convert, workflow

    obj = mannequin(scene)
    body = clearance._body_object(obj)
    sub = body.modifiers.new('Smooth "skin"', "SUBSURF")
    if how == "keyed":
        sub.show_viewport = False
        sub.keyframe_insert("show_viewport", frame=1)
        sub.show_viewport = True
        sub.keyframe_insert("show_viewport", frame=10)
        scene.frame_set(1)
        assert not sub.show_viewport
    elif how == "driven":
        fc = sub.driver_add("show_viewport")
        fc.driver.expression = "1"
    else:  # a path by the modifier's index, as a script may write it
        index = list(body.modifiers).index(sub)
        fc = body.driver_add(f"modifiers[{index}].show_viewport")
        fc.driver.expression = "1"
        assert fc.data_path != sub.path_from_id("show_viewport")
    goal = np.array([0.30, 0.55, 0.25])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    panel, _ = panel_across(scene, obj, goal)
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1)
    assert not [w for w in pred.warnings if workflow.CHECK_FAILED in w], pred.warnings
    assert contact_lines(pred, panel.name)
    if how == "keyed":
        assert scene.frame_current == 1 and not sub.show_viewport
        scene.frame_set(12)
        assert sub.show_viewport
    else:
        assert not body.animation_data.drivers[0].mute
        assert sub.show_viewport


@pytest.mark.parametrize("offset", [0.0, 0.9, 2.5])
def test_inside_an_inward_corner_of_an_l_shaped_block(scene, offset):
    """Points inside an L-shaped block near its inward edge, where the nearest face may be
    either wall of the corner: inside by the rays' crossings, at coordinates near 0 and far
    from it (the trees are single precision: a ray must step off each face it crosses)."""
    from ergoreach.addon import clearance
    from mathutils.bvhtree import BVHTree

    mesh = bpy.data.meshes.new("L")
    bm = bmesh.new()
    outline = [(0, 0), (1, 0), (1, 0.4), (0.4, 0.4), (0.4, 1), (0, 1)]
    bottom = [bm.verts.new((x + offset, y + offset, offset)) for x, y in outline]
    face = bm.faces.new(bottom)
    bmesh.ops.extrude_face_region(bm, geom=[face])
    bm.verts.ensure_lookup_table()
    for v in bm.verts[len(outline) :]:
        v.co.z = offset + 0.9
    bmesh.ops.recalc_face_normals(bm, faces=bm.faces)
    bm.to_mesh(mesh)
    bm.free()
    block = bpy.data.objects.new("L", mesh)
    scene.collection.objects.link(block)
    ev = block.evaluated_get(bpy.context.evaluated_depsgraph_get())
    co, tris, closed = clearance._mesh_arrays(ev)
    assert closed
    tree = BVHTree.FromPolygons(co.tolist(), tris.tolist())
    corner = [[0.4 - d, 0.4 - d, 0.45] for d in (0.01, 0.03, 0.05, 0.08)]
    near_corner = np.array(corner) + offset
    assert np.all(clearance._inside(near_corner, tree)[0] > 0.0)
    outside = np.array([[0.45, 0.45, 0.45], [0.7, 0.7, 0.45]]) + offset
    assert np.all(clearance._inside(outside, tree)[0] == 0)


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.3, -0.5, 1.0), (1.2, -1.5, 1.3)])
def test_an_edge_through_a_thin_slab_and_one_grazing_a_corner(scene, offset):
    """Oblique segments through a 6 mm slab (as the skin's edges cross a thin panel) are found
    going in and out, with the depth of their middle; a segment that only grazes the slab's
    corner edge is not a pass; one that ends inside goes in without coming out. At coordinates
    near 0 and far from it (single precision)."""
    from ergoreach.addon import clearance
    from mathutils.bvhtree import BVHTree

    slab = add_box(scene, "Slab", (0.5, 0.006, 0.5), offset)
    bpy.context.view_layer.update()
    ev = slab.evaluated_get(bpy.context.evaluated_depsgraph_get())
    co, tris, _ = clearance._mesh_arrays(ev, np.array(slab.matrix_world))
    tree = BVHTree.FromPolygons(co.tolist(), tris.tolist())
    o = np.array(offset)
    rng = np.random.default_rng(5)
    found = 0
    for _ in range(60):
        x, z = rng.uniform(-0.2, 0.2, 2)
        tilt = rng.uniform(-0.6, 0.6, 2)
        a = o + [x, -0.02, z]
        b = o + [x + 0.04 * tilt[0], 0.02, z + 0.04 * tilt[1]]
        depth, thick = clearance._through(a, b, tree)
        found += depth > 0.0
        assert depth == pytest.approx(0.003, abs=2e-4) and thick == pytest.approx(0.006, abs=4e-4)
    assert found == 60
    # grazing the slab's top edge, 0.6 mm deep at most
    a, b = o + [0.0, -0.02, 0.25 - 0.0006 + 0.0194], o + [0.0, 0.02, 0.25 - 0.0006 - 0.0206]
    depth, _ = clearance._through(a, b, tree)
    assert depth < clearance.TOUCH_DEPTH_M
    # ending inside: in, not out
    assert clearance._through(o + [0.0, -0.02, 0.0], o + [0.0, 0.001, 0.0], tree) == (0.0, 0.0)


def test_a_mannequin_moved_by_a_constraint_is_followed(scene):
    """The chair's motion given to the mannequin by a Child Of constraint instead of parenting:
    the wall beside it is found in the late frames all the same."""
    from ergoreach.addon import clearance, workflow

    obj = rolling_chair(scene, "constraint")
    assert clearance._moves(obj)
    _, pred, _ = workflow.bake_reach(bpy.context, obj.name, target="Goal", frame_start=1,
                                     duration=1.0, gaze=False)  # fmt: skip
    (line,) = contact_lines(pred, "Wall")
    assert frames_of(line)[0] > 5


def test_a_failed_check_says_so_and_keeps_what_was_stored(scene, monkeypatch):
    """A check that fails (here made to) leaves the reach baked with a warning; the action
    drops the contacts of the motion it replaced and keeps its frames as not checked (until a
    check of them succeeds); the Design Check gives None, not a clear result."""
    from ergoreach.addon import clearance, convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_target(scene, "Floor", tuple(convert.model_to_world(obj, [0.30, 0.40, -0.40])))
    action, _, _ = workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT",
                                       allow_clamp=True, frame_start=1)  # fmt: skip
    before = workflow.contacts(action)
    assert "Desk" in before

    def broken(*args, **kwargs):
        raise RuntimeError("made to fail")

    monkeypatch.setattr(clearance, "scene_contacts", broken)
    _, pred, _ = workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT",
                                     allow_clamp=True, frame_start=1, replace=True)  # fmt: skip
    assert any(w.startswith(workflow.CHECK_FAILED) and "made to fail" in w for w in pred.warnings)
    assert workflow.contacts(action) == {}
    assert workflow.unchecked_runs(action) == f"1-{len(pred.theta)}"
    rows = workflow.design_check(bpy.context, "Floor", "M50", hand="RIGHT")
    assert rows[0]["collides_with"] is None
    monkeypatch.undo()
    workflow.bake_reach(bpy.context, obj.name, target="Floor", hand="RIGHT", allow_clamp=True,
                        frame_start=1, replace=True)  # fmt: skip
    assert workflow.contacts(action) == before and workflow.unchecked_runs(action) == ""


def test_a_mannequin_added_inside_an_object_says_so(scene, capfd):
    """Blender's default Cube (2 m, at the origin) around a mannequin added at the origin: the
    mannequin is told to stand in it, naming the parts; in the demo's workstation (seated on
    its chair, at its desk) and in an empty scene, nothing is said."""
    from ergoreach.addon import demo, workflow

    obj = mannequin(scene)
    assert workflow.standing_in(bpy.context, obj) == []
    demo.build_workstation(scene, obj)
    assert workflow.standing_in(bpy.context, obj) == []
    for ob in list(scene.objects):
        if ob.type == "MESH" and not ob.name.startswith(obj.name) and ob.parent is None:
            bpy.data.objects.remove(ob)
    bpy.ops.mesh.primitive_cube_add(size=2.0, location=(0.0, 0.0, 0.0))
    cube = bpy.context.object
    lines = workflow.standing_in(bpy.context, obj)
    assert len(lines) == 1 and f"{obj.name} overlaps {cube.name!r}" in lines[0], lines
    assert "torso" in lines[0] and "move or hide" in lines[0]
    # keyed far away and moved back by hand, not keyed: the hint sees it where it stands and
    # leaves it there (no frame is set, which would apply the keys again)
    cube.location.x = 5.0
    cube.keyframe_insert("location", frame=scene.frame_current)
    assert workflow.standing_in(bpy.context, obj) == []
    cube.location.x = 0.0
    assert len(workflow.standing_in(bpy.context, obj)) == 1 and cube.location.x == 0.0
    # the operator adds the mannequin and warns, without failing
    capfd.readouterr()
    assert bpy.ops.ergoreach.add_mannequin(stature=1.6, sex="FEMALE") == {"FINISHED"}
    said = capfd.readouterr()
    assert f"overlaps {cube.name!r}" in said.out + said.err


def test_far_objects_are_skipped_by_their_bounding_box(scene, monkeypatch):
    """A mesh far from the mannequin is not converted for the check (its bounding box says it
    is far): a large scene's meshes cost nothing; a near one still is."""
    from ergoreach.addon import clearance, workflow

    obj = mannequin(scene)
    add_box(scene, "Far", (1.0, 1.0, 1.0), (40.0, 0.0, 0.0))
    add_box(scene, "Near", (2.0, 2.0, 2.0), (0.0, 0.0, 0.0))
    seen = []
    real = clearance._mesh_arrays
    monkeypatch.setattr(
        clearance, "_mesh_arrays", lambda ob, *a: seen.append(ob.name) or real(ob, *a)
    )
    lines = workflow.standing_in(bpy.context, obj)
    assert "Far" not in seen and "Near" in seen
    assert len(lines) == 1 and "'Near'" in lines[0]


def held_lines(pred, name):
    return [w for w in pred.warnings
            if f"inside {name!r} as it arrives" in w or f"into {name!r} near the target" in w]  # fmt: skip


def held_frames(line):
    return frames_of(" in frame" + line.split(" (frame")[1].split(")")[0])


def test_a_hand_that_ends_inside_the_wall_behind_its_target_is_told_not_as_a_pass(scene):
    """A target on the face of a wall, grasped with the palm: the check spares the hand where
    it arrives (it holds or presses what it reaches), so no pass is said; but the fingers end
    inside the wall, which a render shows, so a line says how deep and when. Pressed with the
    fingertips, the hand stays in front of the wall; the wall 0.2 m farther back, nothing."""
    from ergoreach.addon import convert, workflow
    from ergoreach.core.assess import HELD

    obj = mannequin(scene)
    goal = np.array([0.30, 0.55, 0.25])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    wall = add_box(scene, "Wall", (0.4, 0.06, 0.4),
                   tuple(convert.model_to_world(obj, goal + [0, 0.03, 0])))  # fmt: skip
    wall.rotation_euler = obj.matrix_world.to_euler()

    def bake(grip):
        scene.frame_set(1)
        _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1,
                                         grip=grip, replace=True)  # fmt: skip
        assert not [w for w in pred.warnings if workflow.CHECK_FAILED in w], pred.warnings
        return pred

    pred = bake("PALM")
    held = held_lines(pred, "Wall")
    assert len(held) == 1 and held[0].startswith("the right hand is up to "), pred.warnings
    assert HELD in held[0] and not contact_lines(pred, "Wall"), pred.warnings
    frames = held_frames(held[0])
    assert frames[-1] == len(pred.theta) and frames[0] > len(pred.theta) // 2
    depth = float(held[0].split("is up to ")[1].split(" cm")[0])
    assert 1.0 <= depth <= 6.0  # inside the 6 cm wall
    move = int(held[0].split("move the target about ")[1].split(" cm out")[0])
    assert depth <= move < depth + 1.1
    pred = bake("FINGERTIPS")
    assert not held_lines(pred, "Wall") and not contact_lines(pred, "Wall"), pred.warnings
    wall.location = tuple(convert.model_to_world(obj, goal + [0, 0.23, 0]))
    pred = bake("PALM")
    assert not held_lines(pred, "Wall") and not contact_lines(pred, "Wall"), pred.warnings
    # A plane through the target has no inside to end in; a block around it is passed
    # through on the way in, which its own line says (not twice).
    bpy.data.objects.remove(wall)
    bpy.ops.mesh.primitive_plane_add(size=0.4, location=convert.model_to_world(obj, goal),
                                     rotation=(math.pi / 2, 0.0, 0.0))  # fmt: skip
    bpy.context.object.name = "Face"
    bpy.context.view_layer.objects.active = obj
    pred = bake("FINGERTIPS")
    assert not held_lines(pred, "Face"), pred.warnings
    bpy.data.objects.remove(bpy.data.objects["Face"])
    add_box(scene, "Block", (0.3, 0.3, 0.3), tuple(convert.model_to_world(obj, goal)))
    pred = bake("PALM")
    passes, held = contact_lines(pred, "Block"), held_lines(pred, "Block")
    assert len(passes) == 1 and len(held) == 1, pred.warnings
    # the frames the pass's line does not name (between its runs: "also"), after its line
    assert held[0].startswith("the right hand is also up to") and HELD not in held[0]
    assert not set(held_frames(held[0])) & set(frames_of(passes[0]))
    assert pred.warnings.index(passes[0]) < pred.warnings.index(held[0])


def test_the_check_pauses_the_cycle_collector_and_leaves_it_as_it_was(scene, monkeypatch):
    """The check turns Python's cycle collector off while it runs (each frame's trees take
    thousands of short-lived lists, which set off full collections of Blender's heap) and
    back on after, also when it fails; a collector that was off stays off."""
    import gc

    from ergoreach.addon import clearance, demo

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    seen, real = [], clearance._test

    def spy(*args, **kwargs):
        seen.append(gc.isenabled())
        return real(*args, **kwargs)

    def check():
        clearance.scene_contacts(bpy.context, obj, 1, 3, "RIGHT", np.zeros(3, bool), own={})

    monkeypatch.setattr(clearance, "_test", spy)
    check()
    assert seen and not any(seen) and gc.isenabled()

    def broken(*args, **kwargs):
        raise RuntimeError("made to fail")

    monkeypatch.setattr(clearance, "_test", broken)
    with pytest.raises(RuntimeError, match="made to fail"):
        check()
    assert gc.isenabled()
    monkeypatch.setattr(clearance, "_test", spy)
    gc.disable()
    try:
        check()
        assert not gc.isenabled()
    finally:
        gc.enable()
