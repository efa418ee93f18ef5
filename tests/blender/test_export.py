"""A baked reach leaves through Blender's own exporters; BVH comes back with the same motion."""

import numpy as np
import pytest
from conftest import bpy
from test_workflow import add_target, evaluated_wrist


def _bone_directions(obj, frames, names):
    """World-space unit direction (head to tail) of each bone at each frame, (F, B, 3)."""
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        ev = obj.evaluated_get(dg)
        mw = np.array(ev.matrix_world)
        rows = []
        for n in names:
            pb = ev.pose.bones[n]
            h = mw @ np.append(np.array(pb.head), 1.0)
            t = mw @ np.append(np.array(pb.tail), 1.0)
            d = (t - h)[:3]
            rows.append(d / np.linalg.norm(d))
        out.append(rows)
    return np.array(out)


def test_bvh_round_trip_and_fbx_gltf_exports(scene, tmp_path):
    from ergoreach.addon import convert
    from ergoreach.addon.export import export_reach

    bpy.ops.ergoreach.add_mannequin()
    m = bpy.context.object
    scene.render.fps = 25
    goal = evaluated_wrist(m) + convert.model_to_world_matrix(m)[:3, :3] @ [0.1, 0.3, 0.15]
    add_target(scene, "T", tuple(goal))
    assert bpy.ops.ergoreach.bake_reach(source="TARGET", target="T", grip="WRIST") == {"FINISHED"}
    names = ["spine", "shoulder.R", "upper_arm.R", "forearm.R", "hand.R"]
    frames = list(range(1, 27, 5))
    before = _bone_directions(m, frames, names)
    path = export_reach(bpy.context, str(tmp_path / "reach.bvh"), "BVH")
    text = path.read_text()
    assert text.startswith("HIERARCHY") and "Frames: 26" in text
    # BVH is written in Blender's axes (Z up): read it back without an axis conversion
    assert bpy.ops.import_anim.bvh(
        filepath=str(path), global_scale=1.0, axis_forward="Y", axis_up="Z"
    ) == {"FINISHED"}
    imported = bpy.context.object
    assert imported is not m and imported.type == "ARMATURE"
    after = _bone_directions(imported, frames, names)
    # every bone points the same way at every frame: the joint rotations came back
    angle = np.degrees(np.arccos(np.clip(np.sum(before * after, axis=2), -1, 1)))
    print(f"BVH round trip: largest bone direction change {angle.max():.4f} deg")
    assert angle.max() < 0.5, angle.max()
    assert np.ptp(before[:, 3], axis=0).max() > 0.1  # the forearm really moved
    for fmt, ext in (("FBX", ".fbx"),):
        p = export_reach(bpy.context, str(tmp_path / "reach"), fmt, mannequin=m.name)
        assert p.suffix == ext and p.stat().st_size > 1000
    with pytest.raises(Exception, match="no such folder"):
        export_reach(bpy.context, str(tmp_path / "nope" / "x.bvh"), "BVH", mannequin=m.name)
    with pytest.raises(Exception, match="use one of"):
        export_reach(bpy.context, str(tmp_path / "x.obj"), "OBJ", mannequin=m.name)


def test_export_operator_and_api(scene, tmp_path):
    from ergoreach.addon import api

    bpy.ops.ergoreach.add_mannequin()
    with pytest.raises(RuntimeError, match="no motion to export"):
        bpy.ops.ergoreach.export_reach(filepath=str(tmp_path / "a.bvh"))
    add_target(scene, "T", tuple(evaluated_wrist(bpy.context.object) + np.array([0.0, -0.2, 0.1])))
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="T")
    assert bpy.ops.ergoreach.export_reach(filepath=str(tmp_path / "a.bvh")) == {"FINISHED"}
    assert (tmp_path / "a.bvh").is_file()
    assert api.export(str(tmp_path / "b.fbx"), "FBX").suffix == ".fbx"


GLTF_SCRIPT = """
import sys, tempfile
from pathlib import Path
pkg = Path(tempfile.mkdtemp())
(pkg / "ergoreach").symlink_to(Path(sys.argv[1]), target_is_directory=True)
sys.path.insert(0, str(pkg))
import bpy, ergoreach
ergoreach.register()
from ergoreach.addon import convert, workflow
from ergoreach.addon.export import export_reach
bpy.ops.ergoreach.add_mannequin()
m = bpy.context.object
t = bpy.data.objects.new("T", None)
bpy.context.scene.collection.objects.link(t)
hand = convert.evaluated_bone_head_world(m, "hand.R", bpy.context.evaluated_depsgraph_get())
t.location = tuple(hand + convert.model_to_world_matrix(m)[:3, :3] @ [0.1, 0.3, 0.15])
workflow.bake_reach(bpy.context, source="TARGET", target="T")
p = export_reach(bpy.context, sys.argv[2], "GLTF")
print("WROTE", p, p.stat().st_size)
"""


def test_gltf_export(tmp_path):
    # In a process of its own: on Blender 4.2 and 4.5 the glTF exporter leaves the process
    # unable to exit (seen under pytest, not in Blender itself), which would stall the suite.
    import subprocess
    import sys

    from conftest import ROOT

    script = tmp_path / "gltf.py"
    script.write_text(GLTF_SCRIPT)
    out = tmp_path / "reach.glb"
    run = subprocess.run([sys.executable, str(script), str(ROOT), str(out)], capture_output=True,
                         text=True, timeout=300)  # fmt: skip
    assert "WROTE" in run.stdout, run.stdout[-2000:] + run.stderr[-2000:]
    assert out.stat().st_size > 1000 and out.read_bytes()[:4] == b"glTF"
