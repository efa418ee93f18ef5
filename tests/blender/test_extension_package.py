"""Build the Linux zip of the running Python line with Blender's extension tool, install it
into a fresh Blender user folder in a separate process, enable it, and use it as a user's first
session does (add a mannequin, import the bundled trial, fit, bake a reach). A file missing from
the zip, an absolute import or an unbundled dependency fails here."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
#: The zip for the Python line of the Blender under test: (its Blender range in the name, its
#: SciPy wheel's tag, the manifest's version lines). Blender 4.2-5.0 run Python 3.11, 5.1+ 3.13.
LINES = {
    (3, 11): (
        "4.2-5.0",
        "cp311",
        ('blender_version_min = "4.2.0"', 'blender_version_max = "5.1.0"'),
    ),
    (3, 13): ("5.1+", "cp313", ('blender_version_min = "5.1.0"',)),
}
LINE = LINES[sys.version_info[:2]]


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    # its own build folder and output: the test runs of two Blender lines may build at once
    build = tmp_path_factory.mktemp("build")
    out = build / "dist"
    python = "{}.{}".format(*sys.version_info[:2])
    run = subprocess.run([sys.executable, str(ROOT / ".ci" / "build_extension.py"), "--platform", "linux-x64",
                          "--python", python, "--build-dir", str(build), "--output-dir", str(out)],
                         capture_output=True, text=True, timeout=900)  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    zips = sorted(out.glob(f"ergoreach-*-blender-{LINE[0]}-linux_x64.zip"))
    assert zips, run.stdout
    return zips[-1]


def test_zip_ships_the_package_and_nothing_else(built_zip):
    names = zipfile.ZipFile(built_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names and "LICENSE" in names
    assert any(n.startswith("core/") for n in names) and any(n.startswith("addon/") for n in names)
    wheels = [n for n in names if n.startswith("wheels/")]
    # one SciPy: the one this Blender line's Python installs; the other line has a zip of its own
    scipy = [w for w in wheels if "scipy" in w]
    assert len(scipy) == 1 and LINE[1] in scipy[0]
    assert any(w.startswith("wheels/c3d-") for w in wheels)
    for banned in ("tests/", ".ci/", "bench/", "docs/", "Makefile", "pyproject.toml", ".venv"):
        assert not any(n.startswith(banned) for n in names), banned
    manifest = zipfile.ZipFile(built_zip).read("blender_manifest.toml").decode()
    assert (
        'platforms = ["linux-x64"]' in manifest and f"./wheels/scipy-1.15.3-{LINE[1]}" in manifest
    )
    assert all(line in manifest for line in LINE[2])
    assert ("blender_version_max" in manifest) == (len(LINE[2]) == 2)


def test_installs_into_a_fresh_blender_and_runs(built_zip, tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "blender-user"))
    env.pop("PYTHONPATH", None)
    run = subprocess.run([sys.executable, str(Path(__file__).with_name("install_probe.py")), str(built_zip)],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)  # fmt: skip
    line = next((ln for ln in run.stdout.splitlines() if ln.startswith("PROBE ")), None)
    assert run.returncode == 0 and line, run.stdout[-3000:] + run.stderr[-3000:]
    probe = json.loads(line[len("PROBE ") :])
    assert probe["scipy_before_install"] is False  # the venv's copy really is hidden
    assert probe["enabled"] and probe["op"] == ["FINISHED"] and probe["mannequin"]
    # the bundled trial imported (c3d from the bundled wheel), fitted and a reach baked from it
    assert probe["import"] == probe["fit"] == probe["bake"] == ["FINISHED"], probe
    assert probe["baked_action"], probe
    assert (
        str(tmp_path) in probe["scipy_from"] and str(tmp_path) in probe["c3d_from"]
    )  # from the bundled wheels
    assert abs(probe["fit_shares"][0] - 40.0) < 0.5  # weights 2, 1, 1, 1
    # The NumPy each Blender line ships (4.2 LTS: 1.24.3; 5.1 and later: 2.3.4, see
    # requirements-blender51.txt), with the bundled SciPy built for it. The bpy module uses the
    # venv's NumPy, so this guards the pins of requirements-blender*.txt. (4.5 LTS: its own
    # NumPy is not known here; it runs with the venv's, 1.26.4)
    shipped = {
        (4, 2): "1.24.3",
        (5, 0): "1.26.4",
        (5, 1): "2.3.4",
        (5, 2): "2.3.4",
        (5, 3): "2.3.4",
    }.get(tuple(probe["blender"][:2]))
    assert shipped is None or probe["numpy_version"] == shipped
    assert probe["scipy_version"] == "1.15.3"
