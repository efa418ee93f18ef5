"""Build the ErgoReach extension zip(s) with Blender's own extension tool.

    python .ci/build_extension.py                      # every platform: the release build
    python .ci/build_extension.py --platform linux-x64 # one platform (what the tests build)

Downloads the wheels the core needs and Blender lacks (scipy for Python 3.11 and 3.13 per
platform, the pure-Python c3d reader) into ``wheels/`` (a cache, ignored by git), stages the
package in ``build/stage`` with a manifest that lists them, validates it and builds into
``dist/`` with ``blender_ext.py build --split-platforms``. The repository never holds wheels.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Blender platform -> pip platform tag.
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_14_0_arm64",
    "macos-x64": "macosx_12_0_x86_64",
}
#: Blender 4.2-5.0 run Python 3.11; 5.1 and later 3.13. One zip per platform and Python line,
#: each with the one SciPy its Blender installs (``blender_version_min`` / ``_max``, the max
#: excluded): half the size of a zip that carries both.
PYTHON_LINES = {"3.11": ("4.2.0", "5.1.0"), "3.13": ("5.1.0", None)}
#: Blender 5.0 and later are built for Apple silicon only (download.blender.org has no macOS x64
#: build of 5.x): the 5.1+ line has no Intel Mac zip.
LINE_PLATFORMS = {"3.13": ("linux-x64", "windows-x64", "macos-arm64")}
#: SciPy 1.15.3: the newest release that supports NumPy 1.24.3 (Blender 4.2 LTS); 1.16+ need 1.25.2+.
PLATFORM_WHEELS = ("scipy==1.15.3",)
PURE_WHEELS = ("c3d==0.6.0",)
#: What ships: the package itself. Tests, CI, tooling and docs stay behind.
SHIP = ("__init__.py", "blender_manifest.toml", "LICENSE", "README.md", "addon", "core", "assets")


def blender_ext() -> Path:
    """Blender's extension command line, from the bpy module installed here."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("build: the bpy module is not installed (make venv)")
    base = Path(next(iter(spec.submodule_search_locations)))
    found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        sys.exit(f"build: blender_ext.py not found under {base}")
    return found[-1]


def pip_download(
    requirement: str, dest: Path, platform: str | None, python: str | None
) -> list[Path]:
    name = requirement.split("==")[0].replace("-", "_")
    version = requirement.split("==")[1]
    tag_py = f"cp{python.replace('.', '')}" if python else None

    def matching() -> list[Path]:
        return [p for p in dest.glob(f"{name}-{version}-*.whl")
                if (tag_py is None or f"-{tag_py}-" in p.name) and (platform is None or _matches(p.name, platform))]  # fmt: skip

    cached = matching()
    if cached:  # wheels/ is a cache keyed by the exact pinned version: no index query
        return cached
    before = set(dest.glob("*.whl"))
    cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:",
           "--dest", str(dest), requirement]  # fmt: skip
    if platform:
        for tag in (platform, *OLDER_TAGS.get(platform, ())):
            cmd += ["--platform", tag]
        cmd += ["--python-version", python or "3.11"]
    subprocess.run(cmd, check=True)
    out = matching()
    if not out:
        sys.exit(
            f"build: no wheel for {requirement} ({platform}, Python {python}) in {dest}: {sorted(set(dest.glob('*.whl')) - before)}"
        )
    return out


#: Older tags the same machines run, for wheels built against an older glibc or macOS (pip does
#: not widen a given tag by itself: SciPy 1.15.3 ships manylinux_2_17 wheels only).
OLDER_TAGS = {
    "manylinux_2_28_x86_64": ("manylinux_2_17_x86_64", "manylinux2014_x86_64"),
    "macosx_14_0_arm64": ("macosx_12_0_arm64",),
    "macosx_12_0_x86_64": ("macosx_10_14_x86_64", "macosx_10_13_x86_64"),
}
#: Substrings of a wheel's file name that mark it as built for each pip platform tag.
_WHEEL_TAGS = {
    "manylinux_2_28_x86_64": ("manylinux", "x86_64"),
    "win_amd64": ("win_amd64",),
    "macosx_14_0_arm64": ("macosx", "arm64"),
    "macosx_12_0_x86_64": ("macosx", "x86_64"),
}


def _matches(wheel: str, platform: str) -> bool:
    return all(tag in wheel for tag in _WHEEL_TAGS[platform])


def line_label(python: str) -> str:
    """``blender-4.2-5.0`` / ``blender-5.1+``: the Blender versions a zip is for."""
    lo, hi = PYTHON_LINES[python]
    short = ".".join(lo.split(".")[:2])
    if hi is None:
        return f"blender-{short}+"
    major, minor = (int(v) for v in hi.split(".")[:2])
    return f"blender-{short}-{major}.{minor - 1}"


def stage(platforms: list[str], wheel_dir: Path, stage_dir: Path, python: str) -> list[str]:
    if stage_dir.exists():
        shutil.rmtree(stage_dir)
    stage_dir.mkdir(parents=True)
    for name in SHIP:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(
                src, stage_dir / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc")
            )
        else:
            shutil.copy2(src, stage_dir / name)
    wheels: list[Path] = []
    for req in PURE_WHEELS:
        wheels += pip_download(req, wheel_dir, None, None)
    for plat in platforms:
        for req in PLATFORM_WHEELS:
            wheels += pip_download(req, wheel_dir, PLATFORMS[plat], python)
    (stage_dir / "wheels").mkdir()
    listed = []
    for w in sorted(set(wheels)):
        shutil.copy2(w, stage_dir / "wheels" / w.name)
        listed.append(f"./wheels/{w.name}")
    manifest = (stage_dir / "blender_manifest.toml").read_text()
    lo, hi = PYTHON_LINES[python]
    manifest = re.sub(
        r'blender_version_min = "[^"]+"\n', f'blender_version_min = "{lo}"\n', manifest
    )
    lines = [] if hi is None else [f'blender_version_max = "{hi}"', ""]
    lines += ["wheels = ["] + [f'  "{w}",' for w in listed] + ["]", ""]
    lines += ["platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]", ""]
    manifest = re.sub(
        r'(blender_version_min = "[^"]+"\n)',
        lambda m: m.group(1) + "\n" + "\n".join(lines),
        manifest,
        count=1,
    )
    (stage_dir / "blender_manifest.toml").write_text(manifest)
    return listed


@contextlib.contextmanager
def wheels_locked(wheel_dir: Path):
    """The wheel cache held by this build alone (the test runs of two Blender lines may build
    at once); where there is no ``fcntl`` (Windows), unlocked."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(wheel_dir / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--platform", action="append", choices=sorted(PLATFORMS), help="repeatable; default: all"
    )
    ap.add_argument("--python", action="append", choices=sorted(PYTHON_LINES),
                    help="Python line (3.11: Blender 4.2-5.0, 3.13: 5.1+); repeatable; default: all")  # fmt: skip
    ap.add_argument("--wheels", default=str(ROOT / "wheels"))
    ap.add_argument("--output-dir", default=str(ROOT / "dist"))
    ap.add_argument("--build-dir", default=str(ROOT / "build"),
                    help="where the package is staged and zipped (one per build run at once)")  # fmt: skip
    args = ap.parse_args()
    platforms = args.platform or list(PLATFORMS)
    wheel_dir = Path(args.wheels)
    wheel_dir.mkdir(parents=True, exist_ok=True)
    stage_dir = Path(args.build_dir) / "stage"
    tool = blender_ext()
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    for python in args.python or list(PYTHON_LINES):
        line = [p for p in platforms if p in LINE_PLATFORMS.get(python, PLATFORMS)]
        if not line:
            print(
                f"no Blender of Python {python} ({line_label(python)}) runs on {', '.join(platforms)}: no zip"
            )
            continue
        with wheels_locked(wheel_dir):
            listed = stage(line, wheel_dir, stage_dir, python)
        print(
            f"staged {stage_dir} with {len(listed)} wheels for {', '.join(line)}, Python {python}"
        )
        subprocess.run([sys.executable, str(tool), "validate", str(stage_dir)], check=True)
        tmp = Path(args.build_dir) / "zips"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        subprocess.run([sys.executable, str(tool), "build", "--source-dir", str(stage_dir), "--output-dir", str(tmp),
                        "--split-platforms"], check=True)  # fmt: skip
        for z in sorted(tmp.glob("*.zip")):
            # ergoreach-0.1.0-linux_x64.zip -> ergoreach-0.1.0-blender-4.2-5.0-linux_x64.zip
            stem, plat = z.stem.rsplit("-", 1)
            final = out / f"{stem}-{line_label(python)}-{plat}.zip"
            z.replace(final)
            print(f"built {final.name}: {final.stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
