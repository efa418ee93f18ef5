"""Headless Blender tests on the bpy module from PyPI; skipped cleanly where it is absent."""

import sys
import tempfile
from pathlib import Path

import pytest

bpy = pytest.importorskip(
    "bpy", reason="the bpy module (Blender as a Python module) is not installed"
)

ROOT = Path(__file__).resolve().parents[2]
_PKG_DIR = Path(tempfile.mkdtemp(prefix="ergoreach-pkg-"))
# The checkout's folder name need not be a valid package name: import it as "ergoreach".
(_PKG_DIR / "ergoreach").symlink_to(ROOT, target_is_directory=True)
sys.path.insert(0, str(_PKG_DIR))


@pytest.fixture(scope="session")
def ergoreach():
    import ergoreach as pkg

    pkg.register()
    yield pkg
    pkg.unregister()


def clear_scene() -> None:
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.materials, bpy.data.actions,
                 bpy.data.cameras, bpy.data.lights, bpy.data.curves, bpy.data.images):  # fmt: skip
        for block in list(coll):
            coll.remove(block)
    for coll in (bpy.data.collections, bpy.data.worlds):
        for block in list(coll):
            coll.remove(block)
    scene = bpy.context.scene
    scene.cursor.location = (0.0, 0.0, 0.0)
    scene.frame_start, scene.frame_end, scene.frame_current = 1, 250, 1
    scene.render.fps, scene.render.fps_base = 24, 1.0
    if hasattr(scene, "ergoreach"):
        scene.ergoreach.trials.clear()
        scene.ergoreach.active_trial = -1


@pytest.fixture(autouse=True)
def _own_user_folder(monkeypatch, tmp_path_factory):
    """The extension's user folder (saved strategies, strategy model, bone maps) in a folder
    of the test run's, never the user's own Blender config."""
    from ergoreach.addon import workflow

    folder = tmp_path_factory.mktemp("user")
    monkeypatch.setattr(workflow, "user_dir", lambda: folder)


@pytest.fixture
def scene(ergoreach):
    clear_scene()
    yield bpy.context.scene
    clear_scene()
