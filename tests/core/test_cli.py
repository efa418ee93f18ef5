import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.cli import EXAMPLE_TRIAL, main

ROOT = Path(__file__).resolve().parents[2]


def read_angles(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["frame", "time"] + [f"theta{i}" for i in range(1, 8)]
    return np.array([[float(v) for v in r] for r in rows[1:]])


def test_angles_and_predict_write_degrees(tmp_path, capsys):
    out = tmp_path / "angles.csv"
    assert main(["angles", str(EXAMPLE_TRIAL), "--out", str(out)]) == 0
    ang = read_angles(out)
    assert ang.shape == (31, 9) and ang[0, 0] == 1 and ang[1, 1] == pytest.approx(0.04)
    assert 30 < ang[:, 2 + 6].max() < 120  # elbow flexion in degrees, not radians
    pred = tmp_path / "pred.csv"
    assert main(["predict", str(EXAMPLE_TRIAL), "--weights", "3,1,1.5,1", "--out", str(pred)]) == 0
    p = read_angles(pred)
    np.testing.assert_allclose(p[0, 2:], ang[0, 2:], atol=1e-5)  # starts from the measured posture
    text = capsys.readouterr().out
    assert "C1" in text and "open-loop" in text
    # The example was made with weights 3,1,1.5,1 and 0.5 mm marker noise: C1 stays small.
    c1 = float(text.split("C1 ")[1].split()[0])
    assert c1 < 1.5
    assert (
        main(
            [
                "predict",
                str(EXAMPLE_TRIAL),
                "--weights",
                "1,1,1,1,1,1,1",
                "--out",
                str(pred),
                "--closed-loop",
            ]
        )
        == 0
    )
    assert "closed-loop" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, words",
    [
        (["angles", "missing.csv", "--out", "x.csv"], "no such file"),
        (["predict", str(EXAMPLE_TRIAL), "--weights", "1,2", "--out", "x.csv"], "4 values"),
        (
            ["predict", str(EXAMPLE_TRIAL), "--weights", "a,b,c,d", "--out", "x.csv"],
            "comma-separated",
        ),
    ],
)
def test_errors_are_one_line_with_status_2(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and words in err and "Traceback" not in err


def test_bad_csv_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,R_ASIS_x\n0,1\n")
    assert main(["angles", str(bad), "--out", str(tmp_path / "o.csv")]) == 2
    assert "R_ASIS" in capsys.readouterr().err


def test_module_entry_point_runs_the_demo():
    run = subprocess.run(
        [sys.executable, "-m", "core", "demo"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "C1 deg" in run.stdout and "elbow flexion" in run.stdout


def test_core_never_imports_blender():
    code = "import sys, core, core.cli; assert 'bpy' not in sys.modules and 'mathutils' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=60)
    for path in (ROOT / "core").glob("*.py"):
        text = path.read_text()
        assert "import bpy" not in text and "from core" not in text and "import core" not in text, (
            path
        )
