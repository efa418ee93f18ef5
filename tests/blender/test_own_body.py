"""The baked arms against their own body (addon/clearance.py's own-body check), on the real
rig and skin: the model has no body, so a reach across the lap takes the forearm through the
belly; the bake must say so, and say nothing on ordinary reaches."""

import collections

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from test_workflow import add_target  # noqa: E402

#: Targets in the model frame (m from L5/S1; x right, y forward, z up) for a right hand.
ACROSS = (-0.45, 0.30, 0.35)  # far to the left at chest height, from the thigh
FLOOR = (0.20, 0.30, -0.45)  # the floor beside the right knee
ORDINARY = {
    "desk": (0.25, 0.45, 0.25),
    "shelf": (0.30, 0.50, 0.60),
    "right": (0.60, 0.10, 0.20),
    "behind": (0.35, -0.30, 0.30),
    "overhead": (0.20, 0.20, 1.00),
    "mouth": (0.00, 0.15, 0.62),
    "beside the resting hand": (0.17, 0.30, 0.00),
}


def bake(scene, goal, hand="RIGHT", sex="MALE", **options):
    """A reach to ``goal`` from rest; along the straight path unless ``avoid_body`` is given
    (these tests are of the check; the bow around the body has its own)."""
    from ergoreach.addon import convert, workflow

    options.setdefault("avoid_body", False)
    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex=sex)
    obj = bpy.context.object
    if hand == "LEFT":
        goal = (-goal[0], goal[1], goal[2])
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, goal)))
    action, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand=hand,
                                          allow_clamp=True, **options)  # fmt: skip
    return obj, action, pred


def own_lines(pred):
    """The bake's lines about its own body (the skin's check; not the torso core's line)."""
    return [w for w in pred.warnings
            if "inside it" in w and "scene's" not in w and " arm passes " not in w
            and not w.startswith("the straight path took")]  # fmt: skip


def no_failed_check(pred):
    from ergoreach.addon.workflow import CHECK_FAILED

    assert not [w for w in pred.warnings if CHECK_FAILED in w], pred.warnings


def depth_cm(line):
    return float(line.split("(up to ")[1].split(" cm")[0])


def deepest_by_parity(obj, frame, moving, part_bones):
    """Independently of the check: the deepest vertex of the bones ``moving`` inside the
    skin's piece whose vertices mostly follow one of ``part_bones``, by counting crossings of
    a ray along +x (odd: inside) and its distance to that piece's surface (m)."""
    from ergoreach.addon import clearance
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree

    body = clearance._body_object(obj)
    bones = clearance._dominant_bones(body)
    polygons = [tuple(p.vertices) for p in body.data.polygons]
    bpy.context.scene.frame_set(frame)
    co = clearance._vertices(body.evaluated_get(bpy.context.evaluated_depsgraph_get()))
    best = 0.0
    for polys, verts in clearance._islands(body, clearance._Loops.read(body.data)):
        if collections.Counter(bones[verts]).most_common(1)[0][0] not in part_bones:
            continue
        tree = BVHTree.FromPolygons(co.tolist(), [polygons[i] for i in polys])
        for p in co[np.isin(bones, moving)]:
            at, hits = Vector(p), 0
            while True:
                hit = tree.ray_cast(at, Vector((1.0, 0.0, 0.0)))[0]
                if hit is None:
                    break
                hits += 1
                at = hit + Vector((1e-5, 0.0, 0.0))
            if hits % 2:
                best = max(best, tree.find_nearest(Vector(p))[3])
    return best


@pytest.mark.parametrize("hand", ["RIGHT", "LEFT"])
def test_a_reach_across_the_lap_says_the_forearm_passes_through_the_torso(scene, hand):
    """From the thigh to far left at chest height the straight path sweeps the right forearm
    through the belly (5 cm deep mid-reach). The bake names the forearm, the torso, the frames
    and the depth; the action keeps them (own_contacts 'torso'); the model's own coarser test
    of the torso's core says nothing more (one line); a ray-parity count of the skin agrees on
    the depth. The left hand's mirrored reach says the same of the left forearm."""
    from ergoreach.addon import ids, workflow
    from ergoreach.core.assess import INTRUSION

    obj, action, pred = bake(scene, ACROSS, hand)
    side = hand.lower()
    lines = own_lines(pred)
    assert len(lines) == 1, pred.warnings
    line = lines[0]
    assert line.startswith(f"the {side} forearm passes through the torso in frames ")
    assert "the model has no body to keep the arm out" in line and "Source: Curve" in line
    assert 3.0 <= depth_cm(line) <= 8.0
    assert [w for w in pred.warnings if INTRUSION in w] == [line]
    assert workflow.contacts(action) == {}  # no scene object
    frames = workflow.own_contacts(action)["torso"]
    assert frames and frames[0] > 1 and frames[-1] < len(pred.theta)  # mid-reach
    assert workflow.contact_runs(action, workflow.OWN_CONTACTS_KEY)["torso"] in line
    forearm = ids.FOREARM if hand == "RIGHT" else ids.FOREARM_L
    deepest = max(frames, key=lambda f: deepest_by_parity(obj, f, [forearm], ["pelvis", "spine"]))
    exact = deepest_by_parity(obj, deepest, [forearm], ["pelvis", "spine"])
    assert exact * 100 == pytest.approx(depth_cm(line), abs=0.06)
    # before and after the frames reported the forearm is outside (by the parity count too)
    for f in (frames[0] - 1, frames[-1] + 1):
        assert deepest_by_parity(obj, f, [forearm], ["pelvis", "spine"]) < 0.015


@pytest.mark.parametrize("sex", ["MALE", "FEMALE"])
def test_ordinary_reaches_do_not_touch_the_body(scene, sex):
    """Reaches to a desk, a shelf, the right, behind, overhead, the mouth and next to the
    resting hand: the arms stay clear of the body (or press it less than the soft tissue
    gives), and the shoulder's ball, which overlaps the torso by design, is not reported."""
    from conftest import clear_scene
    from ergoreach.addon import workflow

    for name, goal in ORDINARY.items():
        clear_scene()
        _, action, pred = bake(scene, goal, sex=sex)
        no_failed_check(pred)
        assert own_lines(pred) == [], (name, pred.warnings)
        assert workflow.own_contacts(action) == {}, name


def test_a_reach_to_the_floor_names_the_hand_in_the_thigh_and_the_resting_hand_stays_out(scene):
    """To the floor beside the right knee the right hand goes down through the right thigh:
    named, with the model's advice. The torso bends so far that the resting left hand slides
    over the knee and down the shin; its track rounds the kneecap (rig.KNEE_ROUND), so it stays
    out of the leg (before, 4.9 cm into the thigh and 3.3 cm into the shin). The resting
    forearm, folded against the belly at the deepest bend, is said to lie 1.6 cm in (just
    over the soft tissue's 1.5 cm), as the add-on's pose."""
    from ergoreach.addon import workflow

    _, action, pred = bake(scene, FLOOR)
    no_failed_check(pred)
    lines = own_lines(pred)
    thigh = [w for w in lines if " through the right thigh " in w]
    assert len(thigh) == 1 and "right hand" in thigh[0] and depth_cm(thigh[0]) > 3.0
    assert "the model has no body" in thigh[0]
    assert "right thigh" in workflow.own_contacts(action)
    resting = [k for k in workflow.own_contacts(action) if "resting" in k]
    assert resting in ([], ["torso (resting arm)"]), pred.warnings
    for line in [w for w in lines if "the resting arm is the add-on's pose" in w]:
        assert line.startswith("the left forearm passes through the torso ")
        assert depth_cm(line) < 2.0


def test_a_hand_that_ends_in_and_leaves_its_own_thigh_is_not_reported(scene):
    """A target on the lap, inside the left thigh: the right hand ends 4.5 cm inside it, which
    is not reported (it touches what it reaches, as for the scene's objects); the next reach,
    from there to the desk, leaves it, which is not reported either. A ray-parity count shows
    the hand really is inside at that frame."""
    from ergoreach.addon import convert, ids, workflow

    obj, action, pred = bake(scene, (-0.12, 0.36, -0.06))
    end = len(pred.theta)
    assert deepest_by_parity(obj, end, [ids.HAND], ["thigh.L"]) > 0.03
    assert not [k for k in workflow.own_contacts(action) if "thigh" in k], pred.warnings
    add_target(scene, "Desk", tuple(convert.model_to_world(obj, ORDINARY["desk"])))
    scene.frame_set(end)
    action, pred, _ = workflow.bake_reach(bpy.context, target="Desk", hand="RIGHT")
    no_failed_check(pred)
    assert deepest_by_parity(obj, end, [ids.HAND], ["thigh.L"]) > 0.03  # it starts inside
    assert not [k for k in workflow.own_contacts(action) if "thigh" in k], pred.warnings


def test_a_scene_object_named_like_a_part_of_the_body_stays_apart(scene):
    """An object called 'torso' (and one 'own torso') where the hand passes: each is reported
    as the scene's, and the forearm's pass through the body's own torso as well."""
    from ergoreach.addon import convert, workflow
    from test_clearance import add_box

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
    obj = bpy.context.object
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, ACROSS)))
    start = np.array([0.17, 0.31, -0.03])  # about where the resting hand's palm is
    for name, share in (("torso", 0.3), ("own torso", 0.45)):  # along the straight path
        at = start + share * (np.array(ACROSS) - start)
        add_box(scene, name, (0.06, 0.06, 0.06), tuple(convert.model_to_world(obj, at)))
    action, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT",
                                          avoid_body=False, avoid_scene=False)  # fmt: skip
    assert sorted(workflow.contacts(action)) == ["own torso", "torso"]
    assert len([w for w in pred.warnings if "the scene's 'torso'" in w]) == 1
    assert len([w for w in pred.warnings if "the scene's 'own torso'" in w]) == 1
    assert "torso" in workflow.own_contacts(action)
    assert len([w for w in own_lines(pred) if w.startswith("the right forearm passes")]) == 1


def test_the_check_off_tests_nothing_and_the_body_alone_can_be_asked(scene):
    """With the scene check off the skin is not tested against itself either (and the
    model's test of the torso's core says nothing on this reach: the forearm stays outside
    the core); ``check_body=True`` tests the body alone, as for the Design Check's bodies
    side by side, with no scene object."""
    from ergoreach.addon import convert, workflow
    from test_clearance import add_box

    obj, action, pred = bake(scene, ACROSS, check_scene=False)
    assert own_lines(pred) == [] and [w for w in pred.warnings if "torso" in w] == []
    assert workflow.own_contacts(action) == {} and workflow.contacts(action) == {}
    add_box(scene, "Box", (0.06, 0.06, 0.06),
            tuple(convert.model_to_world(obj, (-0.30, 0.30, 0.35))))  # fmt: skip
    scene.frame_set(1)
    action, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT",
                                          check_scene=False, check_body=True, replace=True,
                                          avoid_body=False)  # fmt: skip
    assert list(workflow.own_contacts(action)) == ["torso"] and workflow.contacts(action) == {}


@pytest.mark.parametrize("layout", ["OVERLAID", "SIDE_BY_SIDE"])
def test_the_design_check_reports_the_forearm_in_the_torso(scene, layout):
    """The Design Check's row says what passes through the torso (the skin's line) and which
    parts of its own body its arms pass through, for bodies overlaid and side by side; the
    scene's objects are listed apart."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
    obj = bpy.context.object
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, ACROSS)))
    rows = workflow.design_check(bpy.context, "Goal", "F5,M50", hand="RIGHT", layout=layout,
                                 avoid_body=False)  # fmt: skip
    m50 = rows[1]
    assert m50["through_torso"].startswith("the right forearm passes through the torso")
    assert m50["through_body"] == "torso"
    assert m50["collides_with"] == ("" if layout == "OVERLAID" else None)
    # by default the path bows around the torso: nothing passes through it
    rows = workflow.design_check(bpy.context, "Goal", "M50", hand="RIGHT", layout=layout)
    assert rows[0]["through_torso"] == "" and rows[0]["through_body"] == ""


def test_the_body_check_can_be_left_out_and_the_scene_still_checked(scene, capsys):
    """``check_body=False`` (``--no-body-check``) tests the scene's objects but not the body:
    nothing of the body is said or kept, and the frames are not marked as not checked. The
    Design Check passes it on to its bodies overlaid and side by side (``through_body`` None:
    not checked); ``check_scene=False, check_body=True`` checks its bodies against themselves.
    ``--straight`` and the operator's ``avoid_body=False`` keep the path through the torso."""
    from ergoreach.addon import command, convert, workflow

    obj, action, pred = bake(scene, ACROSS, check_body=False)
    assert own_lines(pred) == [] and workflow.own_contacts(action) == {}
    assert workflow.unchecked_runs(action) == ""
    # the core's test of the torso's core speaks for the body again: on this reach it is clear
    assert not [w for w in pred.warnings if "torso" in w]
    for layout in ("OVERLAID", "SIDE_BY_SIDE"):
        rows = workflow.design_check(bpy.context, "Goal", "M50", hand="RIGHT", layout=layout,
                                     check_body=False)  # fmt: skip
        assert rows[0]["through_body"] is None, layout
        rows = workflow.design_check(bpy.context, "Goal", "M50", hand="RIGHT", layout=layout,
                                     check_scene=False, check_body=True, avoid_body=False)  # fmt: skip
        assert rows[0]["through_body"] == "torso", layout
        assert rows[0]["collides_with"] is None, layout  # the scene not checked
    world = convert.model_to_world(obj, ACROSS) * convert.metres_per_unit(scene)
    target = ",".join(f"{v:.4f}" for v in world)
    capsys.readouterr()
    assert command.main(["bake", "--target", target, "--hand", "right"]) == 0
    assert "the straight path took the right forearm through the torso" in capsys.readouterr().out
    assert command.main(["bake", "--target", target, "--hand", "right", "--no-body-check"]) == 0
    assert "through the torso" not in capsys.readouterr().out
    # --straight (the operator's avoid_body, the sidebar's toggle) keeps the path straight
    assert command.main(["bake", "--target", target, "--hand", "right", "--straight"]) == 0
    out = capsys.readouterr().out
    assert "the right forearm passes through the torso" in out and "straight path took" not in out
    assert bpy.ops.ergoreach.bake_reach(target="Goal", hand="RIGHT", avoid_body=False,
                                        replace=True) == {"FINISHED"}  # fmt: skip
    assert "torso" in workflow.own_contacts(obj.animation_data.action)
    assert bpy.ops.ergoreach.bake_reach(target="Goal", hand="RIGHT", replace=True) == {"FINISHED"}
    assert workflow.own_contacts(obj.animation_data.action) == {}


def resting_hand_gaps(obj, first, count):
    """Per frame, how far (m) the resting left hand's skin lies off its own leg's skin
    (thigh and shin): the nearest hand vertex's distance, negative when inside by that much."""
    from ergoreach.addon import clearance, ids
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree

    body = clearance._body_object(obj)
    bones = clearance._dominant_bones(body)
    polygons = [tuple(p.vertices) for p in body.data.polygons]
    legs = [polys for polys, verts in clearance._islands(body, clearance._Loops.read(body.data))
            if collections.Counter(bones[verts]).most_common(1)[0][0] in ("thigh.L", "shin.L")]  # fmt: skip
    out = []
    for f in range(first, first + count):
        bpy.context.scene.frame_set(f)
        co = clearance._vertices(body.evaluated_get(bpy.context.evaluated_depsgraph_get()))
        hand = co[bones == ids.HAND_L]
        best = np.inf
        for polys in legs:
            tree = BVHTree.FromPolygons(co.tolist(), [polygons[i] for i in polys])
            depth, _ = clearance._inside(hand, tree)
            near = np.array([tree.find_nearest(Vector(p))[3] for p in hand])
            best = min(best, float(np.min(np.where(depth > 0, -depth, near))))
        out.append(best)
    return np.array(out)


@pytest.mark.parametrize("goal", [FLOOR, (0.20, 0.55, -0.20)], ids=["floor", "low ahead"])
def test_the_resting_hand_over_the_knee_neither_sinks_nor_floats_far(scene, goal):
    """Reaches that lean the torso far enough to slide the resting hand past the knee: its
    skin sinks at most the soft tissue's 1.5 cm into the leg (before the rounded track, 4.9 cm
    on the floor reach) and hovers at most 5.5 cm off it (the hand is rigid with the forearm:
    over the knee it cannot lie along the leg; 0.8-1.2 cm at rest)."""
    from conftest import clear_scene

    for sex in ("MALE", "FEMALE"):
        clear_scene()
        obj, action, pred = bake(scene, goal, sex=sex)
        gaps = resting_hand_gaps(obj, int(action.frame_range[0]), len(pred.theta))
        assert gaps.min() > -0.015 and gaps.max() < 0.055, (sex, gaps.min(), gaps.max())
        assert 0.005 < gaps[0] < 0.015  # at rest, on the thigh


def test_a_straight_path_through_the_torso_is_bowed_around_it(scene):
    """By default a reach to a target whose straight path takes the reaching arm through the
    torso is baked again along bowed paths until the arm stays out: far left
    at chest height from the thigh clears with the first bow (0.06 x stature = 0.105 m). The
    first line says what the straight path did and what was done; the action is the one bake
    made (no other action is added, the frames are the same), its hand path bows by that much
    at its middle, and the hand still arrives at the target. A bow that would take the body
    through a scene object (a 5 cm box where the first bow's hand passes) is passed over for
    the next one that does not (the first outward and up). A target at the hip, where the hand
    ends against the body: the best bow keeps it out of the other thigh but not the forearm out
    of the torso (the smallest such bow, no deeper in it), and the line says so. Behind on the left, out of reach: no bow helps, the line says so and the
    straight path is kept."""
    from conftest import clear_scene
    from ergoreach.addon import convert, workflow
    from ergoreach.core.predict import REACH_TOLERANCE_M

    before = len(bpy.data.actions)
    obj, action, pred = bake(scene, ACROSS, avoid_body=True)
    no_failed_check(pred)
    assert len(bpy.data.actions) == before + 1 and action.frame_range[:] == (1.0, len(pred.theta))
    first = pred.warnings[0]
    assert first.startswith("the straight path took the right forearm through the torso "
                            "(frames 9-15, up to 5.0 cm inside it); the hand's path bows 0.105 m")  # fmt: skip
    assert workflow.own_contacts(action) == {} and own_lines(pred) == []
    assert pred.final_error <= REACH_TOLERANCE_M
    path = np.array(action[convert.BAKE_KEY]["path"]).reshape(-1, 3)
    chord = path[-1] - path[0]
    off = path - path[0] - np.outer((path - path[0]) @ chord / (chord @ chord), chord)
    assert np.max(np.linalg.norm(off, axis=1)) == pytest.approx(0.06 * 1.75, abs=0.01)
    # a box where the first bow would take the hand: the next bow, which misses it, is taken
    clear_scene()
    from test_clearance import add_box

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
    obj = bpy.context.object
    start = np.array([0.17, 0.31, -0.03])  # about where the resting hand's palm is
    toward = workflow.BOW_DIRECTIONS["FORWARD_UP"]
    first_bow = (start + np.array(ACROSS)) / 2 + 0.06 * 1.75 * toward
    add_box(scene, "Box", (0.05, 0.05, 0.05), tuple(convert.model_to_world(obj, first_bow)))
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, ACROSS)))
    action, pred, _ = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT")
    assert "the hand's path bows 0.105 m outward and up around it instead" in pred.warnings[0]
    assert workflow.contacts(action) == {} and workflow.own_contacts(action) == {}
    # the hip: the hand ends against the body; no bow keeps the forearm out of the torso, and
    # the smallest that keeps the hand out of the left thigh, 0.105 m outward and up, takes the
    # forearm no deeper into the torso than the straight path (9.6 cm against 9.5, within 5 mm)
    clear_scene()
    obj, action, pred = bake(scene, (-0.25, 0.15, -0.05), avoid_body=True)
    assert pred.warnings[0].startswith("the straight path took the right forearm through the torso")
    assert ("; the hand's path bows 0.105 m outward and up, which keeps it out of the left thigh "
            "but not of the torso") in pred.warnings[0], pred.warnings[0]  # fmt: skip
    assert set(workflow.own_contacts(action)) == {"torso"}
    assert [
        w for w in own_lines(pred) if w.startswith("the right forearm passes through the torso")
    ]
    # behind on the left, out of reach: every bow also passes through the torso and the left
    # arm, and the straight path is kept
    clear_scene()
    obj, action, pred = bake(scene, (-0.35, -0.30, 0.30), avoid_body=True)
    assert (
        "; bowing the hand's path up to 0.315 m forward and up or outward and up did not "
        "keep it out"
    ) in pred.warnings[0]
    assert "torso" in workflow.own_contacts(action)


@pytest.mark.parametrize("hand", ["RIGHT", "LEFT", "AUTO"])
def test_a_reach_to_the_floor_bows_outward_round_the_thigh(scene, hand):
    """The straight path from the thigh to the floor beside the knee takes the hand 6 cm
    through its own thigh and shin; bowing it forward and up does not help (the hand comes
    down onto the knee), outward and up by 0.06 x stature does: nothing passes through the
    body, the hand arrives, and the path's middle lies outward (to the reaching hand's side:
    mirrored for the left) and up of the straight line's. The sidebar's Auto (here the floor
    on the left: the left hand) bows the same way as the hand it picks."""
    from ergoreach.addon import convert, workflow
    from ergoreach.core.predict import REACH_TOLERANCE_M

    goal = (-FLOOR[0], *FLOOR[1:]) if hand == "AUTO" else FLOOR  # Auto: the floor on the left
    straight = bake(scene, goal, hand)[2]
    assert [w for w in own_lines(straight) if "through the right thigh" in w
            or "through the left thigh" in w]  # fmt: skip
    from conftest import clear_scene

    clear_scene()
    obj, action, pred = bake(scene, goal, hand, avoid_body=True)
    no_failed_check(pred)
    asked, hand = hand, convert.action_hand(action)
    assert hand == ("LEFT" if asked == "AUTO" else asked)
    side = hand.lower()
    assert pred.warnings[0].startswith(f"the straight path took the {side} forearm and {side} "
                                       f"hand through the {side} thigh (frames 6-14, up to 6.1 "
                                       "cm inside it)")  # fmt: skip
    assert "the hand's path bows 0.105 m outward and up around it instead" in pred.warnings[0]
    assert workflow.own_contacts(action) == {} and own_lines(pred) == []
    assert pred.final_error <= REACH_TOLERANCE_M
    path = np.array(action[convert.BAKE_KEY]["path"]).reshape(-1, 3)  # the mannequin's frame
    chord = path[-1] - path[0]
    off = path - path[0] - np.outer((path - path[0]) @ chord / (chord @ chord), chord)
    widest = off[np.argmax(np.linalg.norm(off, axis=1))]
    # the bow's part across the chord (the chord runs nearly straight down: mostly outward)
    bow = (
        0.06
        * 1.75
        * workflow.BOW_DIRECTIONS["OUTWARD_UP"]
        * ((1.0, 1.0, 1.0) if hand == "RIGHT" else workflow.MIRROR_X)
    )
    across = bow - (bow @ chord) / (chord @ chord) * chord
    np.testing.assert_allclose(widest, across, atol=0.01)
    assert abs(widest[0]) > 0.06 and np.sign(widest[0]) == (1 if hand == "RIGHT" else -1)


def test_a_bad_bow_is_refused_before_any_work(scene):
    from ergoreach.core.errors import ErgoReachError

    before = len(bpy.data.actions)
    for bad, said in ((dict(bow_toward="SIDEWAYS"), "use FORWARD_UP, OUTWARD_UP"),
                      (dict(bow=-0.1), r"use 0 \(straight\) or more"),
                      (dict(bow=float("nan")), r"use 0 \(straight\) or more")):  # fmt: skip
        with pytest.raises(ErgoReachError, match=said):
            bake(scene, FLOOR, **bad)
    assert len(bpy.data.actions) == before


def test_a_bow_of_an_unlimited_reach_still_says_the_limits_are_off(scene):
    """Without limits the straight bake turns the mannequin's limits off and says so; the
    bowed bake that replaces it finds them off, and its description still says so."""
    from ergoreach.addon import convert, workflow

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
    obj = bpy.context.object
    add_target(scene, "Goal", tuple(convert.model_to_world(obj, ACROSS)))
    _, pred, described = workflow.bake_reach(bpy.context, target="Goal", hand="RIGHT",
                                             use_limits=False)  # fmt: skip
    assert pred.warnings[0].startswith("the straight path took")
    assert described.count("its limits are now off") == 1, described
    assert obj.ergoreach.use_limits is False


def test_which_bow_is_kept_when_none_keeps_the_arm_out(scene, monkeypatch):
    """The rule that picks among bows, on bows whose checks are made up for it (the skin's own
    results are the other tests'): a bow that takes the arm deeper (by more than 5 mm) into a
    part it still passes through, through a new scene object, or whose check failed is passed
    over; of the rest, one out of the torso beats one in it; of equals the smallest bow. The
    kept bow is baked again only when a later bow's bake is in the frames, and the straight
    path only when a bow's is."""
    from dataclasses import replace

    from ergoreach.addon import clearance, ids, workflow
    from ergoreach.core.errors import ErgoReachError

    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
    obj = bpy.context.object
    from ergoreach.addon import convert

    add_target(scene, "Goal", tuple(convert.model_to_world(obj, ACROSS)))
    opts = workflow.BakeOptions.of(target="Goal", hand="RIGHT")
    real = workflow._bake_once(bpy.context, None, replace(opts, avoid_body=False))
    n = len(real.pred.theta)

    def contact(depth_cm, frames):
        on = np.zeros(n, dtype=bool)
        on[5 : 5 + frames] = True
        return clearance.Contact(on, {ids.FOREARM}, depth_cm / 100.0)

    through = {"torso": contact(9.5, 12), "left thigh": contact(5.4, 2)}
    straight = replace(real, found={}, own={(p, False): c for p, c in through.items()})
    calls = []

    def run(bows):
        calls.clear()

        def fake(context, mannequin, o):
            key = (round(o.bow / 1.75, 2), o.bow_toward)
            calls.append(key)
            made = bows.get(key, "raise")
            if made == "raise" or not o.bow:
                if not o.bow:
                    return straight
                raise ErgoReachError("out of reach along this bow")
            found, own = made
            return replace(real, found=found, own=own)

        monkeypatch.setattr(workflow, "_bake_once", fake)
        return workflow._around_the_body(bpy.context, opts, straight, through)

    def own(**parts):
        return {(p.replace("_", " "), False): contact(*c) for p, c in parts.items()}

    FWD, OUT = "FORWARD_UP", "OUTWARD_UP"
    # deeper (12 cm), not as good as 9.0 cm; clear of the body but through a new object; a
    # failed check
    _, pred, _ = run({(0.06, FWD): ({}, own(torso=(12.0, 12))),
                      (0.12, FWD): ({}, own(torso=(9.0, 12))),
                      (0.12, OUT): ({}, own(torso=(9.0, 12), left_thigh=(5.4, 2))),
                      (0.18, FWD): ({"Box": contact(1.0, 1)}, own()),
                      (0.18, OUT): ({}, None)})  # fmt: skip
    assert ("; the hand's path bows 0.210 m forward and up, which keeps it out of the left "
            "thigh but not of the torso") in pred.warnings[0], pred.warnings[0]  # fmt: skip
    assert calls[-1] == (0.12, FWD) and len(calls) == 7  # baked again: 0.18 outward was last
    # out of the torso beats in it; the kept bake is the last one: not baked again
    _, pred, _ = run({(0.06, FWD): ({}, own(torso=(9.0, 12))),
                      (0.06, OUT): ({}, own(left_thigh=(5.0, 2)))})  # fmt: skip
    assert ("; the hand's path bows 0.105 m outward and up, which keeps it out of the torso but "
            "not of the left thigh") in pred.warnings[0], pred.warnings[0]  # fmt: skip
    assert len(calls) == 6
    # every bow refused: the straight bake is still in the frames, not baked again
    _, pred, _ = run({})
    assert "did not keep it out" in pred.warnings[0] and len(calls) == 6
