"""Run in a fresh process: install the built zip into a fresh Blender user folder and use it.

scipy and c3d are hidden from this interpreter's own site-packages first, so they can only
come from the wheels bundled in the extension. Prints one JSON line with what it saw.
"""

import importlib.machinery
import json
import sys
import sysconfig

HIDDEN = ("scipy", "c3d")
VENV_SITE = sysconfig.get_paths()["purelib"]


class HideVenvCopies:
    """Find HIDDEN top-level packages anywhere but in the venv's site-packages."""

    def find_spec(self, name, path=None, target=None):
        if name not in HIDDEN:
            return None
        elsewhere = [p for p in sys.path if not p.startswith(VENV_SITE)]
        spec = importlib.machinery.PathFinder.find_spec(name, elsewhere)
        if spec is None:
            raise ModuleNotFoundError(
                f"No module named {name!r} (hidden from the venv for this test)", name=name
            )
        return spec


sys.meta_path.insert(0, HideVenvCopies())

import bpy  # noqa: E402

zip_path = sys.argv[1]
result = {"version": bpy.app.version_string}
try:
    import scipy

    result["scipy_before_install"] = True
except ModuleNotFoundError:
    result["scipy_before_install"] = False
bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True
)
import addon_utils  # noqa: E402

result["enabled"] = "bl_ext.user_default.ergoreach" in {
    m.__name__ for m in addon_utils.modules() if addon_utils.check(m.__name__)[1]
}
result["op"] = sorted(bpy.ops.ergoreach.add_mannequin())
obj = bpy.context.object
result["mannequin"] = bool(obj and obj.ergoreach.is_mannequin)
from pathlib import Path  # noqa: E402

import bl_ext.user_default.ergoreach as installed  # noqa: E402
from bl_ext.user_default.ergoreach import core  # noqa: E402

# A user's first session with the installed copy: the bundled trial (read by the bundled c3d),
# fitted, and a reach baked from it to an object.
trial = Path(installed.__file__).parent / "assets" / "example_reach.c3d"
result["import"] = sorted(bpy.ops.ergoreach.import_trial(filepath=str(trial)))
result["fit"] = sorted(bpy.ops.ergoreach.fit_weights())
target = bpy.data.objects.new("Target", None)
bpy.context.scene.collection.objects.link(target)
mannequin = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o.ergoreach.is_mannequin)
bpy.context.view_layer.objects.active = mannequin
target.location = mannequin.matrix_world @ mannequin.pose.bones["hand.R"].head
target.location.y -= 0.15
target.location.z += 0.1
result["bake"] = sorted(
    bpy.ops.ergoreach.bake_reach(source="TARGET", target="Target", duration=0.8, weights="TRIAL")
)
action = mannequin.animation_data.action if mannequin.animation_data else None
result["baked_action"] = action.name if action else None
from bl_ext.user_default.ergoreach.core.fit import fit_fast  # noqa: E402
from bl_ext.user_default.ergoreach.core.synthetic import synthetic_reach  # noqa: E402

L = core.Linkage.from_stature(1.7)
fit = fit_fast(synthetic_reach(L, core.protocol_paths(L)[0].path, [2, 1, 1, 1]), starts=1)
result["fit_shares"] = [round(v, 3) for v in fit.segment_percent.tolist()]
import c3d  # noqa: E402
import numpy  # noqa: E402
import scipy  # noqa: E402

result["scipy_from"] = scipy.__file__
result["scipy_version"] = scipy.__version__
result["numpy_version"] = numpy.__version__
result["blender"] = list(bpy.app.version)
result["c3d_from"] = c3d.__file__
print("PROBE " + json.dumps(result))
