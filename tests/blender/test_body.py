"""The mannequin's body: skinned with weights that sum to 1, two sexes, a modest polygon count,
and a skin that follows the bones at postures across the range of motion."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HAND_BONES = {"RIGHT": "hand.R", "LEFT": "hand.L"}


def add(sex, stature):
    bpy.ops.ergoreach.add_mannequin(sex=sex, stature=stature)
    obj = bpy.context.object
    return obj, obj.children[0]


def weight_matrix(body):
    """(n vertices, n groups) weights of ``body``'s vertex groups, in group order."""
    w = np.zeros((len(body.data.vertices), len(body.vertex_groups)))
    for v in body.data.vertices:
        for g in v.groups:
            w[v.index, g.group] = g.weight
    return w


def evaluated_verts(body) -> np.ndarray:
    """World positions (n, 3) of ``body``'s vertices after the armature deforms them."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = body.evaluated_get(dg)
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    m = np.array(body.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def segment_distance(points, a, b) -> np.ndarray:
    ab = b - a
    t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def bone_world(obj, name):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    pb = ev.pose.bones[name]
    m = ev.matrix_world
    return np.array(m @ pb.head), np.array(m @ pb.tail)


@pytest.mark.parametrize("sex, stature", [("MALE", 1.75), ("FEMALE", 1.6)])
def test_every_vertex_is_weighted_and_the_weights_sum_to_one(scene, sex, stature):
    obj, body = add(sex, stature)
    w = weight_matrix(body)
    assert [g.name for g in body.vertex_groups] == [b.name for b in obj.data.bones]
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-5)
    assert (w > 0).sum(axis=1).max() <= 3  # a vertex blends at most three bones
    # the joints that move blend over a few centimetres: some vertices share two bones there
    names = [g.name for g in body.vertex_groups]
    for a, b in (("spine", "pelvis"), ("upper_arm.R", "forearm.R"), ("forearm.L", "hand.L"),
                 ("neck", "spine"), ("head", "neck"), ("shoulder.R", "spine")):  # fmt: skip
        both = (w[:, names.index(a)] > 0.2) & (w[:, names.index(b)] > 0.2)
        assert both.sum() >= 10, (a, b)
    assert body.modifiers.keys() == ["Armature"]  # nothing else is evaluated every frame


def test_both_sexes_build_with_their_own_proportions(scene):
    """Per metre of stature, the woman's hips are wider against her shoulders and her chest
    deeper at the bust; both bodies stay within a modest polygon count."""
    measures = {}
    for sex in ("MALE", "FEMALE"):
        obj, body = add(sex, 1.7)
        n_faces = len(body.data.polygons)
        assert 3000 < n_faces < 15000, n_faces
        w = weight_matrix(body)
        names = [g.name for g in body.vertex_groups]
        co = np.array([v.co for v in body.data.vertices]) / 1.7  # armature space, rest layout

        def part(*bones, co=co, w=w, names=names):
            return co[w[:, [names.index(b) for b in bones]].sum(axis=1) > 0.9]

        hips = np.ptp(part("pelvis")[:, 0])
        shoulders = np.ptp(part("upper_arm.R", "upper_arm.L")[:, 0])
        chest = part("spine")
        depth = np.ptp(chest[np.abs(chest[:, 2] - np.median(chest[:, 2])) < 0.03][:, 1])
        measures[sex] = (hips / shoulders, depth)
        bpy.data.objects.remove(body)
        bpy.data.objects.remove(obj)
    assert measures["FEMALE"][0] > measures["MALE"][0] + 0.03, measures
    assert measures["FEMALE"][1] > measures["MALE"][1], measures


@pytest.fixture(scope="module")
def postures():
    """Seeded postures within the default range of motion, for either hand."""
    from ergoreach.core.rom import default_rom

    rom = default_rom()
    rng = np.random.default_rng(13)
    return rng.uniform(rom.lower, rom.upper, (12, 7))


@pytest.mark.parametrize("hand", ["RIGHT", "LEFT"])
def test_the_skin_follows_the_bones_across_the_range_of_motion(scene, postures, hand):
    from ergoreach.addon import convert

    obj, body = add("FEMALE", 1.6)
    s = obj.ergoreach.stature
    w = weight_matrix(body)
    names = [g.name for g in body.vertex_groups]
    bone = HAND_BONES[hand]
    rigid = w[:, names.index(bone)] > 0.9
    convert.set_angles(obj, np.zeros(7), hand)
    a, b = bone_world(obj, bone)
    rest = segment_distance(evaluated_verts(body)[rigid], a, b)
    assert rest.max() < 0.04 * s  # the mitten and its thumb, around the hand's bone
    for theta in postures:
        convert.set_angles(obj, theta, hand)
        verts = evaluated_verts(body)
        a, b = bone_world(obj, bone)
        near = segment_distance(verts[rigid], a, b)
        # the hand's skin goes with the hand: each vertex keeps its distance to the bone
        assert np.abs(near - rest).max() < 0.005 * s, np.degrees(theta)
        # and nothing flies off: the seated body stays within a stature of its pelvis
        l5s1 = np.array(obj.matrix_world @ obj.data.bones["spine"].head_local)
        assert np.linalg.norm(verts - l5s1, axis=1).max() < 0.8 * s, np.degrees(theta)


def test_the_resting_hands_lie_on_the_thighs_not_in_them(scene):
    from ergoreach.addon import convert

    obj, body = add("MALE", 1.75)
    s = obj.ergoreach.stature
    w = weight_matrix(body)
    names = [g.name for g in body.vertex_groups]
    verts = convert.world_to_model(obj, evaluated_verts(body))
    for side in ("R", "L"):
        hand = verts[w[:, names.index(f"hand.{side}")] > 0.9]
        thigh = verts[w[:, names.index(f"thigh.{side}")] > 0.9]
        # where the hand is over the thigh, it is above the thigh's top (a few mm of skin
        # contact allowed) and close to it (resting, not hovering)
        gaps = []
        for p in hand:
            under = thigh[np.linalg.norm(thigh[:, :2] - p[:2], axis=1) < 0.012 * s]
            if len(under):
                gaps.append(p[2] - under[:, 2].max())
        assert len(gaps) > 10, side
        assert min(gaps) > -0.004 * s, (side, min(gaps))
        assert min(gaps) < 0.01 * s, (side, min(gaps))


def test_the_arms_and_trunk_carry_the_posture_zone_slots(scene):
    obj, body = add("MALE", 1.75)
    slots = np.array([p.material_index for p in body.data.polygons])
    w = weight_matrix(body)
    names = [g.name for g in body.vertex_groups]
    dominant = np.array([w[list(p.vertices)].sum(axis=0).argmax() for p in body.data.polygons])
    for bone, slot in (("spine", 1), ("upper_arm.R", 2), ("upper_arm.L", 4), ("forearm.R", 3),
                       ("hand.L", 5), ("head", 0), ("thigh.R", 0)):  # fmt: skip
        on = dominant == names.index(bone)
        assert on.any() and np.all(slots[on] == slot), bone


@pytest.mark.parametrize("sex", ["MALE", "FEMALE"])
@pytest.mark.parametrize("stature", [1.55, 1.90])
def test_the_torso_core_lies_within_the_body(scene, sex, stature):
    """``core.assess.TORSO_CORE``, the cylinder the bake's through-the-torso warning reads, lies
    within the skin: at heights along the torso line over its span, every vertex of the body
    is farther from the line than the core's radius, upright and with the torso bent forward
    (to 0.9 rad), sideways and twisted."""
    from ergoreach.addon import convert, workflow
    from ergoreach.core.assess import TORSO_CORE
    from ergoreach.core.kinematics import forward_kinematics

    obj, body = add(sex, stature)
    radius = TORSO_CORE["radius"] * obj.ergoreach.stature * convert.body_scale(obj)
    rest = convert.get_angles(obj, "RIGHT")
    for torso in (
        (0.0, 0.0, 0.0),
        (-0.5, 0.25, 0.45),
        (-0.3, -0.2, -0.45),
        (-0.9, 0.0, 0.0),
        (0.25, 0.0, 0.0),
        (-0.7, 0.3, 0.6),
    ):
        theta = np.concatenate([torso, rest[3:]])
        convert.set_angles(obj, theta, "RIGHT")
        bpy.context.view_layer.update()
        j = forward_kinematics(workflow.mannequin_linkage(obj), theta)
        verts = convert.world_to_model(obj, evaluated_verts(body)) - j[0]
        length = np.linalg.norm(j[1] - j[0])
        up = (j[1] - j[0]) / length
        h = verts @ up
        radial = np.linalg.norm(verts - h[:, None] * up, axis=1)
        for share in np.linspace(TORSO_CORE["bottom"], TORSO_CORE["top"], 12):
            slab = np.abs(h - share * length) < 0.01
            assert slab.sum() > 20, (torso, share)  # the slab cuts the torso's skin
            assert radial[slab].min() > radius, (torso, share, radial[slab].min(), radius)
