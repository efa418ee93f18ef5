"""Big trial files under ``python -m core info``: time and peak memory (issue 15).

    python bench/bench_big_csv.py make [--frames 950000]
    python bench/bench_big_csv.py run [--repeat 3] [--before DIR [--before-repeat 1]]
                                      [--only NAME ...]

``make`` writes the files into ``out/big/`` (ignored by git; about 600 MB in all):

- ``valid.csv``: a valid landmark CSV of ``--frames`` frames at 100 Hz (about 169 MB): the 12
  synthetic protocol reaches, each out and back, 0.5 mm seeded marker noise, repeated.
- ``gaps.csv``: the same with a 1-10 frame gap (empty cells) every 1,000 frames or so in each
  landmark, so it is read line by line.
- ``tennis.csv``: the real tennis serves (Kinetics Toolkit) as landmarks, played forwards and
  backwards to ``--frames`` frames; the pelvis moves, so each frame gets its own base frame,
  and the arm passes near the singular postures.
- ``blank.csv``: a header and 200 MB of blank lines.
- ``wide.csv``: 20,001 columns (the six landmarks and 6,661 more markers), 200 frames.
- ``big.c3d``: a float C3D of about 192 MB (the six landmarks and 44 more markers).

``run`` times ``/usr/bin/time -v python -m core info FILE`` on each, ``--repeat`` times, and
prints the medians of the wall time and the maximum resident set size. ``--before DIR`` runs the
same with the ``core`` package in DIR (for example ``git archive HEAD core | tar -x -C DIR``) and
prints both side by side.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.linkage import Linkage  # noqa: E402
from core.markers import LANDMARKS, BaseFrame  # noqa: E402
from core.paths import PROTOCOL_TRIALS, protocol_paths  # noqa: E402
from core.synthetic import landmarks_from_angles, synthetic_reach  # noqa: E402

OUT = ROOT / "out" / "big"
TENNIS = ROOT.parent / "shared" / "data" / "kineticstoolkit" / "kinematics_tennis_serve.c3d"
NAMES = ("valid", "gaps", "tennis", "blank", "wide", "c3d")
FILES = {
    "valid": "valid.csv",
    "gaps": "gaps.csv",
    "tennis": "tennis.csv",
    "blank": "blank.csv",
    "wide": "wide.csv",
    "c3d": "big.c3d",
}


def _tile(marks: dict[str, np.ndarray], frames: int) -> dict[str, np.ndarray]:
    """Play ``marks`` (each (T, 3)) forwards and backwards until ``frames`` frames."""
    out = {}
    for k, v in marks.items():
        loop = np.concatenate([v, v[-2:0:-1]])
        reps = -(-frames // len(loop))
        out[k] = np.tile(loop, (reps, 1))[:frames]
    return out


def _write_csv(path: Path, rate: float, marks: dict[str, np.ndarray]) -> None:
    """Our landmark CSV, written in blocks (np.savetxt row by row would take minutes)."""
    names = list(marks)
    n = len(marks[names[0]])
    data = np.column_stack([np.arange(n) / rate] + [marks[k] for k in names])
    fmt = ",".join(["%.6f"] * data.shape[1]) + "\n"
    empty = np.isnan(data).any()
    with path.open("w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(["time"] + [f"{k}_{a}" for k in names for a in "xyz"]) + "\n")
        for i in range(0, n, 20000):
            block = data[i : i + 20000]
            text = (fmt * len(block)) % tuple(block.ravel())
            fh.write(text.replace("nan", "") if empty else text)  # missing: an empty cell


def _protocol_landmarks(rate: float, seed: int) -> dict[str, np.ndarray]:
    """The 12 protocol reaches out and back, in a Blender-like lab (as ``synth`` writes)."""
    linkage = Linkage.from_stature(1.75, "male")
    paths = {p.code: p for p in protocol_paths(linkage, 1.5, rate)}
    frame = BaseFrame(np.array([0.0, 0.0, 0.55]), np.diag([-1.0, -1.0, 1.0]))
    parts: dict[str, list[np.ndarray]] = {k: [] for k in LANDMARKS}
    for code in PROTOCOL_TRIALS:
        reach = synthetic_reach(linkage, paths[code].path, np.ones(4))
        marks = landmarks_from_angles(linkage, reach.theta, frame)
        for k in LANDMARKS:
            parts[k] += [marks[k], marks[k][::-1]]
    rng = np.random.default_rng(seed)
    return {
        k: np.concatenate(v) + rng.normal(0.0, 0.0005, (sum(map(len, v)), 3))
        for k, v in parts.items()
    }


def _tennis_landmarks() -> tuple[float, dict[str, np.ndarray]]:
    from core.presets import resolve_landmarks
    from core.readers import read_trial

    trial = read_trial(TENNIS)
    lm = resolve_landmarks(trial, "auto", None, "right", "auto")
    keep = np.all([np.all(np.isfinite(v), axis=1) for v in lm.positions.values()], axis=0)
    return trial.rate, {k: lm.positions[k][keep] for k in LANDMARKS}


def make(frames: int) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    _write_csv(OUT / FILES["valid"], 100.0, _tile(_protocol_landmarks(100.0, 15), frames))
    gaps = _tile(_protocol_landmarks(100.0, 15), frames)
    rng = np.random.default_rng(19)
    for k in gaps:  # a 1-10 frame gap every 1,000 frames or so in each landmark
        for start in rng.integers(1, frames - 20, frames // 1000):
            gaps[k][start : start + rng.integers(1, 11)] = np.nan
    _write_csv(OUT / FILES["gaps"], 100.0, gaps)
    if TENNIS.is_file():
        rate, marks = _tennis_landmarks()
        _write_csv(OUT / FILES["tennis"], rate, _tile(marks, frames))
    with (OUT / FILES["blank"]).open("w", encoding="utf-8") as fh:
        fh.write("time,R_WRIST_x,R_WRIST_y,R_WRIST_z\n")
        for _ in range(200):
            fh.write("\n" * 1_000_000)
    base = _tile(_protocol_landmarks(100.0, 16), 200)
    wide = dict(base)
    rng = np.random.default_rng(17)
    for i in range(6661):
        wide[f"M{i:04d}"] = base["R_WRIST"] + rng.normal(0.0, 0.05, 3)
    _write_csv(OUT / FILES["wide"], 100.0, wide)
    from core.writers import write_c3d

    c3d_frames = 192_000_000 // (50 * 16)
    marks = _tile(_protocol_landmarks(100.0, 18), c3d_frames)
    for i in range(44):
        marks[f"M{i:02d}"] = marks["R_WRIST"] + rng.normal(0.0, 0.05, 3)
    write_c3d(OUT / FILES["c3d"], 100.0, marks)
    for name in NAMES:
        p = OUT / FILES[name]
        if p.is_file():
            print(f"{p.relative_to(ROOT)}  {p.stat().st_size / 1e6:.0f} MB")


def measure(path: Path, cwd: Path) -> tuple[float, float, int]:
    """``(wall s, max RSS MB, exit status)`` of one ``info`` run under ``/usr/bin/time -v``."""
    cmd = ["/usr/bin/time", "-v", sys.executable, "-m", "core", "info", str(path)]
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    wall = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", proc.stderr)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
    if wall is None or rss is None:
        raise RuntimeError(proc.stderr[-2000:])
    h, m, s = wall.groups()
    seconds = int(h or 0) * 3600 + int(m) * 60 + float(s)
    status = int(re.search(r"Exit status: (\d+)", proc.stderr).group(1))  # type: ignore[union-attr]
    return seconds, int(rss.group(1)) / 1024.0, status


def run(repeat: int, before: Path | None, before_repeat: int, only: list[str]) -> None:
    trees = [("after", ROOT, repeat)] + ([("before", before, before_repeat)] if before else [])
    head = f"{'file':<8} {'MB':>5}"
    for label, _, _ in trees:
        head += f" | {label + ' s':>9} {label + ' MB':>10} {'rc':>3}"
    runs_of = ", ".join(f"{label} {n}" for label, _, n in trees)
    print(f"medians of runs ({runs_of}) of `python -m core info FILE` under /usr/bin/time -v")
    print(head)
    for name in only or NAMES:
        p = OUT / FILES[name]
        if not p.is_file():
            print(f"{name:<8} (missing: run `make` first)")
            continue
        line = f"{name:<8} {p.stat().st_size / 1e6:>5.0f}"
        for _, tree, n in trees:
            runs = [measure(p, tree) for _ in range(n)]
            wall = statistics.median(r[0] for r in runs)
            rss = statistics.median(r[1] for r in runs)
            line += f" | {wall:>9.2f} {rss:>10.0f} {runs[-1][2]:>3}"
        print(line, flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    m = sub.add_parser("make")
    m.add_argument("--frames", type=int, default=950_000)
    r = sub.add_parser("run")
    r.add_argument("--repeat", type=int, default=3)
    r.add_argument("--before", type=Path)
    r.add_argument("--before-repeat", type=int, default=1, help="runs of the before tree")
    r.add_argument("--only", nargs="*", choices=NAMES, default=[])
    args = ap.parse_args()
    if args.what == "make":
        make(args.frames)
    else:
        run(args.repeat, args.before, args.before_repeat, args.only)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
