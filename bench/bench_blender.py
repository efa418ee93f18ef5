"""Blender-side speed, medians of repeated runs in one process (bpy module, headless).

    bake_reach, 250 frames end to end (operator: pose, path, closed-loop prediction, keyframes),
    in an empty scene, with the scene check (only the arms against the body) and without;
    the same prediction in core alone, for the share Blender adds; the bake in the demo's
    workstation with and without the scene check (addon/clearance.py);
    importing the pyomeca box-lift C3D (580 frames, 51 markers): the file read alone, the
    core preparation (landmarks, gaps, filter, segments, angles), and the whole operator.

Targets: bake under 0.25 s (without the scene check, which evaluates the skin each frame; in
the empty scene it tests the arms against their own body), import under 1 s.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BOXLIFT = ROOT.parent / "shared" / "data" / "pyomeca-irsst-boxlift" / "markers_analogs.c3d"


def timed(fn, repeats: int) -> tuple[float, list[float]]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out), out


def main() -> None:
    pkg = Path(tempfile.mkdtemp(prefix="ergoreach-bench-"))
    (pkg / "ergoreach").symlink_to(ROOT, target_is_directory=True)
    sys.path.insert(0, str(pkg))
    import bpy
    import ergoreach
    import numpy as np

    ergoreach.register()
    from ergoreach.addon import workflow
    from ergoreach.core import minimum_jerk_path, predict, wrist_position
    from ergoreach.core.readers import read_trial
    from ergoreach.core.trials import prepare_trial

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 25
    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    target = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(target)
    target.location = (-0.25, -0.45, 1.05)
    duration = 249 / 25.0  # 250 frames

    def bake(use_limits=True, check_scene=True):
        bpy.ops.ergoreach.bake_reach(
            source="TARGET", target="Target", duration=duration, frame_start=1,
            use_limits=use_limits, check_scene=check_scene,
        )  # fmt: skip

    L = workflow.mannequin_linkage(obj)
    th0 = np.zeros(7)
    path = minimum_jerk_path(wrist_position(L, th0), np.array([0.0, 0.4, 0.35]), duration, 25)

    def core_only():
        predict(L, th0, path, [10, 45, 25, 20], closed_loop=True)

    # In the empty scene the check tests the arms against their own body only.
    rows = [("bake_reach, 250 frames (operator), limits", *timed(bake, 15)),
            ("bake_reach, 250 frames (operator), no limits", *timed(lambda: bake(False), 15)),
            ("bake_reach, 250 frames (operator), no check",
             *timed(lambda: bake(True, False), 15)),
            ("  closed-loop prediction (core), no limits", *timed(core_only, 15))]  # fmt: skip
    obj.ergoreach.use_limits = True
    # The same bake in the demo's workstation (12 boxes): the scene check evaluates the skin
    # every frame and overlaps it with each box.
    from ergoreach.addon import demo

    demo.build_workstation(scene, obj)

    def bake_at_desk(check_scene=True):  # the check's cost: no bow is tried
        bpy.ops.ergoreach.bake_reach(
            source="TARGET", target="Target", duration=duration, frame_start=1,
            check_scene=check_scene, avoid_body=False, avoid_scene=False,
        )  # fmt: skip

    rows += [("bake_reach, 250 frames, at the desk, scene check", *timed(bake_at_desk, 5)),
             ("bake_reach, 250 frames, at the desk, no scene check",
              *timed(lambda: bake_at_desk(False), 5))]  # fmt: skip
    if BOXLIFT.exists():
        rows.append(("read pyomeca C3D (580 x 51 markers)", *timed(lambda: read_trial(BOXLIFT), 7)))
        rows.append(
            (
                "  + prepare (landmarks, gaps, filter, angles)",
                *timed(lambda: prepare_trial(BOXLIFT, max_gap=15), 7),
            )
        )

        def import_op():
            bpy.ops.ergoreach.import_trial(filepath=str(BOXLIFT), max_gap=15)

        rows.append(("import_trial operator (whole)", *timed(import_op, 7)))
    else:
        print(f"(shared data not found at {BOXLIFT}: import rows skipped)")
    print("median wall time, seconds (2-core machine; compare within the table)")
    for name, med, all_ in rows:
        print(f"{name:<48} {med:8.4f}   (min {min(all_):.4f}, max {max(all_):.4f}, n={len(all_)})")


if __name__ == "__main__":
    main()
