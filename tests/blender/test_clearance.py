"""The baked body against the scene's objects (addon/clearance.py), on the real rig and skin."""

import bmesh
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


def add_empty(scene, name, location):
    empty = bpy.data.objects.new(name, None)
    scene.collection.objects.link(empty)
    empty.location = location
    return empty


def add_box(scene, name, size, location):
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.scale(bm, vec=size, verts=bm.verts)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    obj.location = location
    return obj


def mannequin(scene):
    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
    return bpy.context.object


def contact_lines(pred, name):
    return [w for w in pred.warnings if f"through the scene's {name!r}" in w]


def frames_of(line):
    """The frame numbers a warning line names ("frames 12-14, 20 (...").)"""
    runs = line.split(" in frames ")[1].split(" (")[0].split(":")[0]
    out = []
    for run in runs.split(", "):
        a, _, b = run.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def test_a_reach_to_the_floor_under_the_desk_says_it_takes_the_head_through_the_desk(scene):
    """The demo's workstation and a target on the floor under the desk: the torso bends
    forward under the desk top, so the head and torso pass through it. The warning names the
    desk, the parts and scene frames within the bake; the action keeps them; the scene is back
    at the reach's start and no mesh is left behind; the seat the thighs sit on is not named."""
    from ergoreach.addon import convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_empty(scene, "Floor", tuple(convert.model_to_world(obj, [0.30, 0.40, -0.40])))
    meshes = len(bpy.data.meshes)
    scene.frame_set(10)
    action, pred, _ = workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT",
                                          allow_clamp=True)  # fmt: skip
    desk = contact_lines(pred, "Desk")
    assert len(desk) == 1
    assert desk[0].startswith("the head, neck, torso")
    frames = frames_of(desk[0])
    assert 10 < frames[0] and frames[-1] <= 10 + len(pred.theta) - 1
    assert "cm inside it" in desk[0]
    assert not contact_lines(pred, "Seat") or "thigh" not in contact_lines(pred, "Seat")[0]
    assert "Desk" in action[workflow.CONTACTS_KEY]
    assert scene.frame_current == 10
    assert len(bpy.data.meshes) == meshes
    # switched off: no such warning, nothing kept
    scene.frame_set(10)
    action, pred, _ = workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT",
                                          allow_clamp=True, replace=True,
                                          check_scene=False)  # fmt: skip
    assert not [w for w in pred.warnings if "through the scene's" in w]


def test_a_panel_across_the_hands_path_is_named_and_one_beside_it_is_not(scene):
    """A thin panel standing across the straight path of a reach in the open is passed through
    by the hand (or the forearm behind it) in the middle of the reach; moved 0.4 m aside, the
    same reach says nothing."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    goal = np.array([0.30, 0.55, 0.25])
    add_empty(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    # the panel: square to the forward axis, 0.1 m before the goal, 2 cm thick, 0.5 m wide
    centre = goal - [0.0, 0.10, 0.0]
    panel = add_box(scene, "Panel", (0.5, 0.02, 0.5), tuple(convert.model_to_world(obj, centre)))
    panel.rotation_euler = obj.matrix_world.to_euler()
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1)
    lines = contact_lines(pred, "Panel")
    assert len(lines) == 1, pred.warnings
    assert "right hand" in lines[0] or "right forearm" in lines[0]
    frames = frames_of(lines[0])
    assert 1 < frames[0] < len(pred.theta)
    panel.location = tuple(convert.model_to_world(obj, centre + [0.0, 0.0, 0.40]))
    _, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT", frame_start=1,
                                     replace=True)  # fmt: skip
    assert not contact_lines(pred, "Panel"), pred.warnings


def test_the_target_itself_and_what_the_hand_holds_are_not_collisions(scene):
    """A mesh box as the target: the grip point ends inside it, which is the reach's point, not
    a collision; another mannequin sitting in the same seat is not an obstacle either."""
    from ergoreach.addon import convert, workflow

    obj = mannequin(scene)
    box = add_box(scene, "Cup", (0.08, 0.08, 0.10),
                  tuple(convert.model_to_world(obj, [0.30, 0.50, 0.25])))  # fmt: skip
    box.rotation_euler = obj.matrix_world.to_euler()
    bpy.ops.ergoreach.add_mannequin(stature=1.60, sex="FEMALE")  # in the same place
    other = bpy.context.object
    other.location = obj.location
    bpy.context.view_layer.objects.active = obj
    _, pred, _ = workflow.bake_reach(bpy.context, obj.name, target="Cup", frame_start=1)
    assert not [w for w in pred.warnings if "through the scene's" in w], pred.warnings


def test_depth_inside_a_closed_box(scene):
    """The depth of points inside a closed mesh: 0 outside, the distance to the nearest face
    inside (a 1 m cube at the origin)."""
    from ergoreach.addon import clearance
    from mathutils.bvhtree import BVHTree

    box = add_box(scene, "Cube", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    co, tris, closed = clearance._mesh_arrays(box, bpy.context.evaluated_depsgraph_get())
    assert closed
    tree = BVHTree.FromPolygons(co.tolist(), tris.tolist())
    assert clearance._depth_inside(np.array([[0.0, 0.0, 0.7], [0.8, 0.0, 0.0]]), tree) == 0.0
    assert clearance._depth_inside(np.array([[0.0, 0.0, 0.45]]), tree) == pytest.approx(0.05)
    # the deeper of two: 0.4 m from the face x = 0.5, against 0.2 m from y = 0.5
    assert clearance._depth_inside(np.array([[0.1, 0.0, 0.0], [0.0, 0.3, 0.0]]), tree) == (
        pytest.approx(0.4)
    )
    plane = bpy.data.meshes.new("Plane")
    plane.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
    sheet = bpy.data.objects.new("Sheet", plane)
    scene.collection.objects.link(sheet)
    assert not clearance._mesh_arrays(sheet, bpy.context.evaluated_depsgraph_get())[2]


def test_the_design_check_names_what_each_body_passes_through(scene):
    from ergoreach.addon import convert, demo, workflow

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_empty(scene, "Floor", tuple(convert.model_to_world(obj, [0.30, 0.40, -0.40])))
    add_empty(scene, "Open", tuple(convert.model_to_world(obj, [0.60, 0.0, 0.20])))
    rows = workflow.design_check(bpy.context, "Floor", "M50", hand="RIGHT")
    assert "Desk" in rows[0]["collides_with"].split(", ")
    assert workflow.design_check(bpy.context, "Open", "M50", hand="RIGHT")[0]["collides_with"] == ""


def test_the_command_line_can_skip_the_scene_check(scene, capsys):
    from ergoreach.addon import command, convert

    obj = mannequin(scene)
    goal = [0.30, 0.55, 0.25]
    world = convert.model_to_world(obj, goal) * convert.metres_per_unit(scene)
    add_box(scene, "Panel", (0.5, 0.02, 0.5),
            tuple(convert.model_to_world(obj, np.array(goal) - [0.0, 0.10, 0.0])))  # fmt: skip
    bpy.data.objects["Panel"].rotation_euler = obj.matrix_world.to_euler()
    target = ",".join(f"{v:.4f}" for v in world)
    assert command.main(["bake", "--target", target, "--no-gaze"]) == 0
    assert "through the scene's 'Panel'" in capsys.readouterr().out
    assert command.main(["bake", "--target", target, "--no-scene-check"]) == 0
    assert "through the scene's" not in capsys.readouterr().out


def test_an_action_keeps_the_contacts_of_each_reach_appended_to_it(scene):
    """Two reaches in one action (the second appended with Replace): the action's contacts hold
    both reaches' frames; baking the first one's frames again without the check drops only its
    own."""
    from ergoreach.addon import convert, demo, workflow
    from ergoreach.core.assess import parse_runs

    obj = mannequin(scene)
    demo.build_workstation(scene, obj)
    add_empty(scene, "Floor", tuple(convert.model_to_world(obj, [0.30, 0.40, -0.40])))
    add_empty(scene, "Desk top", tuple(convert.model_to_world(obj, [0.25, 0.45, 0.25])))
    action, first, _ = workflow.bake_reach(bpy.context, target="Desk top", hand="RIGHT",
                                           frame_start=1)  # fmt: skip
    assert contact_lines(first, "Desk")  # up through the desk's edge from the thigh
    end = len(first.theta)
    desk_first = parse_runs(action[workflow.CONTACTS_KEY]["Desk"])
    assert desk_first and max(desk_first) <= end
    _, second, _ = workflow.bake_reach(bpy.context, target="Floor", hand="RIGHT", replace=True,
                                       frame_start=end + 10, allow_clamp=True)  # fmt: skip
    both = parse_runs(action[workflow.CONTACTS_KEY]["Desk"])
    assert set(desk_first) <= set(both) and max(both) > end + 10
    workflow.bake_reach(bpy.context, target="Desk top", hand="RIGHT", frame_start=1,
                        replace=True, check_scene=False)  # fmt: skip
    left = parse_runs(action[workflow.CONTACTS_KEY]["Desk"])
    assert left and min(left) > end + 10
