"""Render the hard reaches (far left, floor, behind, overhead) at their last frame, with the hand
on the target's side, and a left-hand reach across the lap, to docs/images/hard_*.png; print
each bake's warnings. Run from the repository root:

    .venv/bin/python docs/render_hard_cases.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
pkg = Path(tempfile.mkdtemp(prefix="ergoreach-pkg-"))
(pkg / "ergoreach").symlink_to(ROOT, target_is_directory=True)
sys.path.insert(0, str(pkg))

import bpy  # noqa: E402
import ergoreach  # noqa: E402
from ergoreach.addon import convert, demo, workflow  # noqa: E402

#: name, model-frame target (m from L5/S1: x right, y forward, z up), grip, hand
CASES = (
    ("far_left", (-0.62, 0.35, 0.15), "PALM", "AUTO"),
    ("floor", (0.30, 0.40, -0.40), "PALM", "AUTO"),
    ("behind", (0.50, -0.15, 0.30), "PALM", "AUTO"),
    ("overhead", (-0.10, 0.30, 1.00), "PALM", "AUTO"),
    ("across_lap", (0.35, 0.25, 0.0), "PALM", "LEFT"),  # the forearm through the abdomen
)

#: Cameras other than the demo's (model-frame eye and aim, m): from the right and above for
#: the reaches behind and overhead, from the left and low under the desk for the lap.
CAMERAS = {
    "behind": ((1.6, 1.2, 0.9), (0.1, 0.1, 0.4)),
    "overhead": ((1.6, 1.2, 0.9), (0.1, 0.1, 0.4)),
    "across_lap": ((-1.3, 0.9, 0.15), (0.05, 0.15, 0.05)),
}


def main(out: Path) -> None:
    ergoreach.register()
    out.mkdir(parents=True, exist_ok=True)
    for name, goal, grip, hand in CASES:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.fps = 25
        bpy.ops.ergoreach.add_mannequin(stature=1.75, sex="MALE")
        obj = bpy.context.object
        demo.build_workstation(scene, obj)
        target = bpy.data.objects.new(f"Target {name}", None)
        target.empty_display_type = "SPHERE"
        target.empty_display_size = 0.03
        scene.collection.objects.link(target)
        target.location = tuple(convert.model_to_world(obj, goal))
        marker = bpy.data.meshes.new("marker")
        ball = bpy.data.objects.new(f"Ball {name}", marker)
        import bmesh

        bm = bmesh.new()
        bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=0.025)
        bm.to_mesh(marker)
        bm.free()
        ball.location = target.location
        scene.collection.objects.link(ball)
        _, pred, described = workflow.bake_reach(bpy.context, obj.name, target=target.name,
                                                 hand=hand, grip=grip, allow_clamp=True,
                                                 frame_start=1)  # fmt: skip
        print(f"{name}: {described}; ends {pred.final_error * 1000:.0f} mm from the target")
        for line in pred.warnings:
            print(f"  warning: {line}")
        demo.setup_render(scene, obj, samples=1, size=480)
        scene.render.engine = "BLENDER_WORKBENCH"
        scene.display.shading.light = "STUDIO"
        scene.display.shading.color_type = "MATERIAL"
        if name in CAMERAS:
            eye, aim = CAMERAS[name]
            cam = scene.camera
            cam.location = convert.vector(convert.model_to_world(obj, eye))
            look = convert.model_to_world(obj, aim) - convert.model_to_world(obj, eye)
            cam.rotation_euler = convert.vector(look).to_track_quat("-Z", "Y").to_euler()
        scene.frame_set(len(pred.theta))
        scene.render.filepath = str(out / f"hard_{name}.png")
        bpy.ops.render.render(write_still=True)
    print("rendered", ", ".join(f"hard_{c[0]}.png" for c in CASES), "to", out)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "images")
