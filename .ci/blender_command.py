"""Run ErgoReach's Blender command line with the bpy module from PyPI.

    python .ci/blender_command.py demo --out out
    python .ci/blender_command.py bake --target 0.3,-0.4,1.0 --out scene.blend

This is what ``blender -b [FILE] --command ergoreach ...`` runs inside Blender; here, with no
Blender executable, the repository is imported as the add-on package ``ergoreach`` (through a
symbolic link: the checkout's folder name need not be a valid package name) and registered.
A leading ``--file FILE.blend`` opens that file first.
"""

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    pkg_dir = Path(tempfile.mkdtemp(prefix="ergoreach-run-"))
    (pkg_dir / "ergoreach").symlink_to(ROOT, target_is_directory=True)
    sys.path.insert(0, str(pkg_dir))
    import bpy

    argv = sys.argv[1:]
    if argv[:1] == ["--file"]:
        if len(argv) < 2 or not Path(argv[1]).is_file():
            print(f"error: --file {argv[1] if len(argv) > 1 else ''}: no such .blend file",
                  file=sys.stderr)  # fmt: skip
            return 2
        bpy.ops.wm.open_mainfile(filepath=argv[1])
        argv = argv[2:]
    import ergoreach

    ergoreach.register()
    from ergoreach.addon import command

    return command.main(argv)


if __name__ == "__main__":
    sys.exit(main())
