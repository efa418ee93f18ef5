"""``python -m core``: the core's command line, for scripts, batch jobs and our own checks.

Errors a user can fix print one line to stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .criteria import CRITERIA, ReachProblem
from .errors import ErgoReachError
from .kinematics import ANGLE_NAMES
from .linkage import grip_linkage
from .paths import rate_from_times
from .predict import expand_weights, millimetres, predict
from .readers import trial_file
from .trials import TrialOptions, implausible_angles, prepare_trial
from .writers import write_json

EXAMPLE_TRIAL = Path(__file__).resolve().parent.parent / "assets" / "example_reach.csv"


#: What argparse takes as a value although it starts with '-': a number, or numbers separated by
#: commas (``--weights -1,2,3,4``, ``--target -0.2,0.4,1e-1``). Its own pattern (Python 3.11)
#: only knows ``-1`` and ``-.5``, so such values needed ``--weights=-1,2,3,4``.
_NEGATIVE_VALUES = re.compile(
    r"^-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?:,\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)*,?$"
)


class Parser(argparse.ArgumentParser):
    """argparse with the project's one-line errors: ``error: ...`` on stderr, status 2, and
    values that start with '-' taken as values when they are numbers (see _NEGATIVE_VALUES)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUES

    def error(self, message: str):
        if "expected one argument" in message:
            message += " (for a value that starts with '-', write --option=VALUE)"
        self.exit(2, f"error: {self.prog.split()[-1]}: {message}\n")


def number(lo: float, hi: float, what: str, integer: bool = False, above: bool = False):
    """An argparse type: a finite number in ``lo..hi`` (``above``: strictly above ``lo``)."""

    def parse(text: str):
        try:
            v = int(text) if integer else float(text)
        except ValueError:
            kind = "a whole number" if integer else "a number"
            raise argparse.ArgumentTypeError(f"{what} {text!r} is not {kind}") from None
        ok = math.isfinite(v) and (v > lo if above else v >= lo) and v <= hi
        if not ok:
            show = (lambda x: str(int(x))) if integer else (lambda x: f"{x:g}")
            side = f"above {show(lo)} and at most" if above else f"from {show(lo)} to"
            raise argparse.ArgumentTypeError(f"{what} {text!r} must be {side} {show(hi)}")
        return v

    return parse


RATE = number(0.01, 10000.0, "rate (Hz)")
SEED = number(0, 2**32 - 1, "seed", integer=True)


def trial_options(args: argparse.Namespace) -> TrialOptions:
    filt = str(args.filter).strip().lower()
    if filt in ("off", "none", "0"):
        filter_hz = None
    else:
        try:
            filter_hz = float(filt)
        except ValueError:
            raise ErgoReachError(
                f"--filter {args.filter!r}: give a cutoff in Hz or 'off'"
            ) from None
        if not (math.isfinite(filter_hz) and filter_hz > 0):
            raise ErgoReachError(f"--filter {args.filter!r}: give a positive cutoff in Hz or 'off'")
    return TrialOptions(
        preset=args.markers,
        mapping=args.map,
        side=args.side,
        vertical=args.vertical,
        max_gap=args.max_gap,
        cut=args.cut,
        filter_hz=filter_hz,
        rate=args.rate,
        segment=args.segment,
        pelvis=args.pelvis,
    )


def _prepare(path: str | Path, args: argparse.Namespace):
    """The trial file at ``path`` prepared with the command's trial options; its warnings go
    to stderr."""
    prepared = prepare_trial(path, trial_options(args))
    for msg in prepared.warnings:
        print(f"warning: {msg}", file=sys.stderr)
    return prepared


def load_trial(args: argparse.Namespace):
    """``(times, measured reach, prepared trial)`` for the command's trial and options."""
    prepared = _prepare(args.trial, args)
    return prepared.times, prepared.reach, prepared


def csv_rows(path: str | Path, what: str = "") -> tuple[list[str], list[dict[str, str]], list[int]]:
    """The header, the rows and each row's line number in the file (blank lines are skipped
    but counted) of a UTF-8 CSV file; one-line errors for a missing file or a file that is
    not UTF-8 text (both command lines read their CSVs through this)."""
    p = Path(path)
    if not p.is_file():
        raise ErgoReachError(f"{what + ' ' if what else ''}{p}: no such file")
    try:
        text = p.read_text(encoding="utf-8-sig")  # Excel's "CSV UTF-8" starts with a BOM
    except UnicodeDecodeError:
        raise ErgoReachError(f"{p.name}: not a text CSV (not UTF-8)") from None
    reader = csv.DictReader(io.StringIO(text, newline=""))
    header = [str(name).strip() for name in reader.fieldnames or []]
    twice = sorted({name for name in header if name and header.count(name) > 1})  # not ,,
    if twice:  # a dict row keeps only the last of them
        raise ErgoReachError(
            f"{p.name}: column(s) {', '.join(repr(n) for n in twice)} appear twice in its header "
            "line: give each column once"
        )
    rows, lines = [], []
    for row in reader:
        rows.append(row)
        lines.append(reader.line_num)  # the record's last line (a quoted field may span lines)
    return list(reader.fieldnames or []), rows, lines


def target_xyz(row: dict[str, str], where: str) -> np.ndarray | None:
    """A targets CSV row's ``x, y, z`` (metres), or None when the row gives none."""
    if all(row.get(k) in (None, "") for k in ("x", "y", "z")):
        return None
    try:
        xyz = np.array([float(row[k]) for k in ("x", "y", "z")])
    except (KeyError, TypeError, ValueError):
        raise ErgoReachError(f"{where}: needs numbers in all of x, y and z") from None
    if not np.all(np.isfinite(xyz)):
        raise ErgoReachError(f"{where}: x, y, z must be finite")
    return xyz


def parse_weights(text: str) -> np.ndarray:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ErgoReachError(f"--weights {text!r}: give 4 or 7 comma-separated numbers") from None
    return expand_weights(values)


def write_angles_csv(path: str | Path, times: np.ndarray, theta: np.ndarray) -> None:
    """``frame, time, theta1..theta7`` with the angles in degrees."""
    deg = np.degrees(theta)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "time"] + [f"theta{i}" for i in range(1, 8)])
        for i, (t, row) in enumerate(zip(times, deg)):
            w.writerow([i + 1, f"{t:.6f}"] + [f"{v:.6f}" for v in row])


def _table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [
        "  ".join(c.rjust(w) if j else c.ljust(w) for j, (c, w) in enumerate(zip(r, widths)))
        for r in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cmd_angles(args: argparse.Namespace) -> int:
    times, reach, _ = load_trial(args)
    write_angles_csv(args.out, times, reach.theta)
    print(f"wrote {len(times)} frames of 7 angles (degrees) to {args.out}")
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    times, reach, _ = load_trial(args)
    w = parse_weights(args.weights)
    # The trial's linkage is its mean: where the measured arm was longer, the closed loop stops
    # the hand short and says so (the trial cannot be moved closer, nor this refused)
    pred = predict(reach.linkage, reach.theta[0], reach.hand_path, w, closed_loop=args.closed_loop,
                   on_unreachable="clamp")  # fmt: skip
    for msg in pred.warnings:
        print(f"warning: {msg}", file=sys.stderr)
    write_angles_csv(args.out, times, pred.theta)
    crit = ReachProblem(reach.linkage, reach.theta, reach.hand_path).criteria(w)
    form = "closed-loop" if args.closed_loop else "open-loop"
    print(f"wrote {len(times)} frames of {form} predicted angles (degrees) to {args.out}")
    print(
        f"C1 {crit['C1']:.3f} deg  C2 {crit['C2']:.3f} deg/frame  C3 {crit['C3']:.3f} deg  "
        f"(open-loop criteria); max hand error {pred.max_hand_error * 1000:.2f} mm"
    )
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    times, reach, _ = load_trial(args)
    L = reach.linkage
    problem = ReachProblem(L, reach.theta, reach.hand_path)
    print(f"trial {args.trial}: {len(times)} frames at {rate_from_times(times):.1f} Hz")
    print(
        f"linkage: l1 {L.l1:.3f} m, l2 {L.l2:.3f} m, l3 {L.l3:.3f} m, l4 {L.l4:.3f} m, "
        f"alpha {np.degrees(L.alpha):.1f} deg\n"
    )
    rows = [
        [
            "weights (torso, clavicle, upper arm, forearm)",
            "C1 deg",
            "C2 deg/fr",
            "C3 deg",
            "closed-loop hand err mm",
        ]
    ]
    for w in ([1, 1, 1, 1], [4, 1, 1, 1], [1, 4, 1, 1], [1, 1, 4, 1], [1, 1, 1, 4]):
        c = problem.criteria(w)
        pred = predict(L, reach.theta[0], reach.hand_path, w, closed_loop=True)
        rows.append(
            [
                ",".join(map(str, w)),
                f"{c['C1']:.3f}",
                f"{c['C2']:.3f}",
                f"{c['C3']:.3f}",
                f"{pred.max_hand_error * 1000:.3f}",
            ]
        )
    print(_table(rows))
    print("\nangle ranges over the trial (deg):")
    lo, hi = np.degrees(reach.theta.min(axis=0)), np.degrees(reach.theta.max(axis=0))
    for i, name in enumerate(ANGLE_NAMES):
        print(f"  theta{i + 1} {name:<36} {lo[i]:8.2f} .. {hi[i]:8.2f}")
    return 0


def _cmd_synth(args: argparse.Namespace) -> int:
    from .linkage import Linkage
    from .markers import BaseFrame
    from .paths import PROTOCOL_TRIALS, protocol_paths
    from .synthetic import landmarks_from_angles, synthetic_reach
    from .writers import write_trial

    if args.code not in PROTOCOL_TRIALS:
        raise ErgoReachError(f"--code {args.code!r} is not one of {', '.join(PROTOCOL_TRIALS)}")
    linkage = Linkage.from_stature(args.stature, args.sex)
    pp = {p.code: p for p in protocol_paths(linkage, args.duration, args.rate)}[args.code]
    reach = synthetic_reach(linkage, pp.path, parse_weights(args.weights))
    # Place the subject in a Blender-like lab: facing -Y, pelvis 0.55 m above the floor.
    frame = BaseFrame(np.array([0.0, 0.0, 0.55]), np.diag([-1.0, -1.0, 1.0]))
    marks = landmarks_from_angles(linkage, reach.theta, frame)
    rng = np.random.default_rng(args.seed)
    noisy = {k: v + rng.normal(0.0, args.noise_mm / 1000.0, v.shape) for k, v in marks.items()}
    write_trial(args.out, args.rate, noisy)
    print(
        f"wrote {reach.frames} frames of {args.code} ({args.noise_mm} mm marker noise) to {args.out}"
    )
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    from .fit import cross_examine, fit_weights
    from .rom import resolve_limits

    times, reach, prepared = load_trial(args)
    problem = prepared.problem(resolve_limits(args.limits))
    opts: dict = {"rng": args.seed, "starts": args.starts, "search": args.search}
    if args.criterion == "all":
        xe = cross_examine(problem, args.scenario, args.method, **opts)
        result = xe.result
        print("cross-examination: each fit (row) scored with every criterion (columns)")
        print(_table(xe.rows()))
        print(f"chosen: the {xe.chosen} fit (lowest sum of criteria relative to the best in each)")
        extra = {
            "cross_examination": {
                "rows": list(xe.fits),
                "columns": list(CRITERIA),
                "table": xe.table.tolist(),
                "chosen": xe.chosen,
            }
        }
    else:
        result = fit_weights(problem, args.criterion, args.scenario, args.method, **opts)
        extra = {}
    shares = ", ".join(f"{v:.1f}" for v in result.segment_percent)
    print(
        f"{result.method} fit on {result.criterion}: {result.value:.4f} "
        f"({result.evaluations} evaluations, {result.elapsed_s * 1000:.0f} ms, {result.exit_reason})"
    )
    print(f"segment shares % (torso, clavicle, upper arm, forearm): {shares}")
    print("criteria: " + "  ".join(f"{k} {v:.4f}" for k, v in result.criteria.items()))
    for note in result.notes:
        print(f"note: {note}")
    if args.plot:
        from .plots import plot_profiles

        print(f"wrote {plot_profiles(problem, result, args.plot, rate_from_times(times))}")
    if args.json:
        payload = result.as_dict()
        payload.update(extra)
        payload["trial"] = str(args.trial)
        write_json(args.json, payload, indent=2)
        print(f"wrote {args.json}")
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    from .batch import print_batch, run_batch

    for path in args.trials:  # a folder is the study's files, not one that failed to read
        if Path(path).is_dir():
            trial_file(path, many=True)
    items, summary, warnings = run_batch(
        args.trials,
        out=args.out,
        criterion=args.criterion,
        scenario=args.scenario,
        method=args.method,
        jobs=args.jobs,
        seed=args.seed,
        trial_options=trial_options(args),
        scheduler=args.scheduler,
    )
    print_batch(summary, warnings, args.out)
    if args.plot:
        from .plots import plot_shares

        print(f"wrote {plot_shares(items, args.plot)}")
    return batch_status(items)


def batch_status(items) -> int:
    """A batch's exit status: 0 when every trial was fitted, 1 when some could not be (their
    warnings say why; they are in the summary CSV with their error), as scripts expect."""
    failed = sum(1 for it in items if it.error)
    if failed:
        print(f"error: {failed} of {len(items)} trials could not be fitted (see the warnings)",
              file=sys.stderr)  # fmt: skip
    return 1 if failed else 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from .validate import study_problems, table, validate

    given: dict[object, str] = {}
    for trial in args.trials:
        key = (os.stat(trial).st_dev, os.stat(trial).st_ino) if os.path.exists(trial) else trial
        same = given.setdefault(key, trial)  # the same file by any path or link
        if same != trial or args.trials.count(trial) > 1:
            raise ErgoReachError(
                f"{trial} is given twice{'' if same == trial else f' (also as {same})'}: give "
                "each trial once (a held-out trial's copy would train its own prediction)"
            )
    problems, subjects = study_problems(
        args.trials,
        trial_options(args),
        all_segments=args.all_segments,
        warn=lambda msg: print(f"warning: {msg}", file=sys.stderr),
        by_subject=args.group_by == "subject",
    )
    groups = subjects if args.group_by == "subject" else None
    result = validate(
        problems,
        groups,
        seed=args.seed,
        jobs=args.jobs,
        scheduler=args.scheduler,
        progress=lambda msg: print(msg, file=sys.stderr),
    )
    print(table(result))
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.model_out:
        from .strategy_model import StrategyModel

        model = StrategyModel.from_dict(result["model"])
        model.save(args.model_out)
        left = len(problems) - model.trials
        print(
            f"wrote {args.model_out} (the strategy model fitted on {model.trials} of the "
            f"{len(problems)} trials"
            + (f"; {left} whose own fit's criterion was chaotic left out)" if left else ")")
        )
    if args.plot:
        from .plots import plot_validation

        print(f"wrote {plot_validation(result, args.plot)}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from .readers import read_trial

    trial = read_trial(args.trial)
    print(f"file      {args.trial} ({trial.format})")
    print(f"rate      {trial.rate:g} Hz, {trial.frames} frames ({trial.frames / trial.rate:.2f} s)")
    print(f"units     {trial.units} (read as metres)")
    print(f"labels    {len(trial.labels)}: {', '.join(trial.labels)}")
    for w in trial.warnings:
        print(f"warning   {w}")
    from .cleaning import find_gaps
    from .errors import MarkerError
    from .presets import resolve_landmarks

    opts = trial_options(args)
    lm = resolve_landmarks(trial, opts.preset, opts.mapping, opts.side, opts.vertical)
    print(
        f"preset    {lm.preset} (side {lm.side}, vertical {'xyz'[int(np.argmax(np.abs(lm.vertical)))]})"
    )
    for name, src in lm.sources.items():
        print(f"          {name:<14} <- {src}")
    # Every gap as read, and what it takes to use the trial with it.
    gaps = []
    for name, x in lm.positions.items():
        for start, length in find_gaps(np.asarray(x, dtype=float)):
            interior = start > 0 and start + length < trial.frames
            if interior and length <= opts.max_gap:
                need = "filled"
            elif interior:
                need = f"needs --max-gap {length} or --cut"
            else:
                need = "at the " + ("start" if start == 0 else "end") + ": needs --cut"
            gaps.append(f"{name} frames {start + 1}-{start + length} ({length}, {need})")
    print(
        f"gaps      {len(gaps)}"
        + (": " + "; ".join(gaps[:12]) if gaps else " (none)")
        + (f" ... and {len(gaps) - 12} more" if len(gaps) > 12 else "")
    )
    try:
        prepared = prepare_trial(trial, opts)
    except MarkerError as exc:
        print(f"note      with these options the trial cannot be used yet: {exc}")
        return 0
    print(f"segments  {len(prepared.segments)}")
    for s in prepared.segments:
        print(f"          {s.describe()}")
    r = prepared.reach
    L = r.linkage
    print(
        f"linkage   l1 {L.l1:.3f} l2 {L.l2:.3f} l3 {L.l3:.3f} l4 {L.l4:.3f} m, alpha {np.degrees(L.alpha):.1f} deg"
    )
    lo, hi = np.degrees(r.theta.min(axis=0)), np.degrees(r.theta.max(axis=0))
    print(
        "angles    " + "  ".join(f"t{i + 1} {lo[i]:.0f}..{hi[i]:.0f}" for i in range(7)) + " (deg)"
    )
    if abs(prepared.rate - trial.rate) > 1e-9:
        print(
            f"resampled {prepared.rate:g} Hz (--rate): {len(prepared.times)} frames for the model "
            "(the frames above are the file's)"
        )
    for w in prepared.warnings[len(trial.warnings) :]:
        print(f"warning   {w}")
    return 0


def _cmd_rom(args: argparse.Namespace) -> int:
    import math

    from .rom import default_rom, load_rom, save_rom

    rom = load_rom(args.limits) if args.limits else default_rom()
    rows = [["angle", "lower deg", "upper deg", "at the lower limit", "at the upper limit"]]
    for i in range(7):
        rows.append(
            [
                f"theta{i + 1}",
                f"{math.degrees(rom.lower[i]):.0f}",
                f"{math.degrees(rom.upper[i]):.0f}",
                *rom.names[i],
            ]
        )
    print(_table(rows))
    print("signs: the model's (right-hand rule about X right, Y forward, Z up), not clinical ones")
    print("sources:")
    for i, src in enumerate(rom.sources):
        print(f"  theta{i + 1}: {src}")
    if args.json:
        save_rom(args.json, rom)
        print(f"wrote {args.json}")
    return 0


def _parse_degrees(text: str, what: str, count: int) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ErgoReachError(f"{what} {text!r}: give {count} comma-separated numbers") from None
    if len(values) != count or not all(np.isfinite(values)):
        raise ErgoReachError(f"{what} {text!r}: give {count} finite comma-separated numbers")
    return values


def _read_targets(path: str) -> list[tuple[str, np.ndarray]]:
    p = Path(path)
    fields, rows, lines = csv_rows(p, "targets file")
    missing = {"x", "y", "z"} - set(fields)
    if missing:
        raise ErgoReachError(
            f"{p.name}: needs columns name,x,y,z (metres, model frame); missing {sorted(missing)}"
        )
    out = []
    for i, (row, line) in enumerate(zip(rows, lines)):
        xyz = target_xyz(row, f"{p.name} line {line}")
        if xyz is None:
            raise ErgoReachError(f"{p.name} line {line}: needs numbers in all of x, y and z")
        out.append(((row.get("name") or "").strip() or f"target{i + 1}", xyz))
    if not out:
        raise ErgoReachError(f"{p.name}: no targets")
    return out


def _cmd_reach(args: argparse.Namespace) -> int:
    from .paths import SEATED_POSTURE
    from .reach import reach_target
    from .rom import resolve_limits
    from .strategies import preset
    from .strategy_model import StrategyModel, strategy_for_reach

    if bool(args.target) == bool(args.targets):
        raise ErgoReachError("give one of --target X,Y,Z or --targets FILE.csv")
    if bool(args.out) == bool(args.out_dir):
        raise ErgoReachError("give one of --out FILE.csv (one target) or --out-dir DIR")
    if args.targets:
        targets = _read_targets(args.targets)
    else:
        targets = [("target", np.array(_parse_degrees(args.target, "--target", 3)))]
    if args.out and len(targets) > 1:
        raise ErgoReachError(f"{len(targets)} targets need --out-dir DIR, not --out")
    linkage = body_linkage(args)
    start = (
        np.radians(_parse_degrees(args.start, "--start", 7))
        if args.start
        else np.array(SEATED_POSTURE)
    )
    model = StrategyModel.load(args.strategy_model) if args.strategy_model else None
    choice = "MODEL" if model is not None else args.preset
    fixed = parse_weights(args.weights) if args.weights else None
    if fixed is None and choice.upper() not in ("AUTO", "MODEL"):
        fixed = preset(choice).weights
    limits = resolve_limits(args.limits)
    out_dir = Path(args.out_dir) if args.out_dir else None
    stems = _reach_stems([name for name, _ in targets])
    if out_dir is not None:
        _check_reach_files(args, out_dir, targets, stems)
        out_dir.mkdir(parents=True, exist_ok=True)
    summary: list[dict] = []
    worst = 0
    for (name, xyz), stem in zip(targets, stems):
        weights = (
            fixed
            if fixed is not None
            # as a bake reads it: AUTO from the grip point's move (the wrist's move to a
            # fingertip target above it read forward), MODEL in the wrist's terms it learned in
            else strategy_for_reach(
                choice, grip_linkage(linkage, args.grip), start, xyz, model, linkage
            ).weights
        )
        r = reach_target(
            linkage,
            start,
            xyz,
            weights,
            duration=args.duration,
            rate=args.rate,
            grip=args.grip,
            limits=limits,
            clamp=args.clamp,
            name=name,
        )
        csv_path = None
        if r.prediction is not None:
            csv_path = Path(args.out) if args.out else out_dir / f"{stem}.csv"  # type: ignore[operator]
            write_reach_csv(csv_path, linkage, r.prediction.theta, args.rate)
        entry = {
            "name": name,
            "target": xyz.tolist(),
            "weights": [float(w) for w in weights],
            "status": r.status,
            "error_m": None if not np.isfinite(r.error_m) else r.error_m,
            "missing_m": r.missing_m,
            "csv": None if csv_path is None else str(csv_path),
        }
        if r.message:
            entry["message"] = r.message
        summary.append(entry)
        if r.status == "unreachable":
            worst = 2
        shown = f"{r.status}" + (f", {millimetres(r.missing_m)} short" if r.missing_m else "")
        print(f"{name}: {shown}" + (f" -> {csv_path}" if csv_path else f" ({r.message})"))
    if args.json:
        L = linkage
        payload = {
            "linkage": {"l1": L.l1, "l2": L.l2, "l3": L.l3, "l4": L.l4, "alpha": L.alpha},
            "grip": args.grip,
            "strategy": "weights" if args.weights else choice,
            "weights": None if fixed is None else [float(w) for w in fixed],
            "limits_deg": None if limits is None else limits.limits_deg,
            "targets": summary,
        }
        write_json(args.json, payload, indent=2)
        print(f"wrote {args.json}")
    return worst


def _reach_stems(names: Sequence[str]) -> list[str]:
    """The file stem of each target's CSV in ``--out-dir``: two of one name get a suffix (the
    second of them ``_2``, reachable or not, so a target's file does not depend on the others');
    names that differ only in case count as one (macOS and Windows file systems do not tell
    ``Cup.csv`` from ``cup.csv``: the second overwrote the first)."""
    stems: list[str] = []
    taken: set[str] = set()
    for name in names:
        stem = _file_stem(name)
        while stem.casefold() in taken:
            stem += "_2"
        stems.append(stem)
        taken.add(stem.casefold())
    return stems


def _check_reach_files(
    args: argparse.Namespace, out_dir: Path, targets: Sequence[tuple], stems: Sequence[str]
) -> None:
    """Before any reach: no target's CSV in ``out_dir`` is one of the command's input files
    (the targets CSV, the limits, the strategy model) or its ``--json``."""
    inputs = [Path(v) for v in (args.targets, args.limits, args.strategy_model) if v]
    inputs = [p for p in inputs if p.is_file()]
    summary = os.path.realpath(args.json) if args.json else None
    for (name, _), stem in zip(targets, stems):
        path = out_dir / f"{stem}.csv"
        clash = [p for p in inputs if path.exists() and os.path.samefile(path, p)]
        if clash or os.path.realpath(path) == summary:
            what = f"the input {clash[0]}" if clash else f"the --json {args.json}"
            raise ErgoReachError(
                f"--out-dir {out_dir}: target {name!r}'s reach would be written to {path}, over "
                f"{what}: write into another folder (or rename the target)"
            )


def body_linkage(args: argparse.Namespace):
    """The body of ``--stature`` and ``--sex``, or of ``--percentile`` (ANSUR II) when given;
    ``args.stature`` is set to the stature used."""
    from .linkage import Linkage, stature_at_percentile

    if getattr(args, "percentile", None) is not None:
        args.stature = stature_at_percentile(args.sex, args.percentile)
    return Linkage.from_stature(args.stature, args.sex)


def _file_stem(name: str) -> str:
    """A target's name as a file name: letters, digits, '.', '_' and '-' only."""
    import re

    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "target"


def write_reach_csv(path: Path, linkage, theta: np.ndarray, rate: float) -> None:
    """``frame, time, theta1..theta7`` (degrees) and ``wrist_x, wrist_y, wrist_z`` (m)."""
    from .kinematics import wrist_position

    wrist = wrist_position(linkage, theta)
    deg = np.degrees(theta)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            ["frame", "time"]
            + [f"theta{i}" for i in range(1, 8)]
            + ["wrist_x", "wrist_y", "wrist_z"]
        )
        for i, (row, p) in enumerate(zip(deg, wrist)):
            w.writerow(
                [i + 1, f"{i / rate:.6f}"] + [f"{v:.6f}" for v in row] + [f"{v:.6f}" for v in p]
            )


def read_angles_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(times (T,) s, theta (T, 7) rad)`` from a ``frame,time,theta1..theta7`` CSV (degrees),
    as ``angles``, ``predict`` and ``reach`` write it."""
    fields, table, lines = csv_rows(path)
    need = ["time"] + [f"theta{i}" for i in range(1, 8)]
    missing = [c for c in need if c not in fields]
    if missing:
        raise ErgoReachError(f"{path.name}: not an angles CSV (missing columns {missing})")
    rows = []
    for row, line in zip(table, lines):
        for c in need:
            try:
                ok = math.isfinite(float(row[c]))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ErgoReachError(
                    f"{path.name}: line {line}, column {c}: {row[c]!r} is not a finite number"
                )
        rows.append([float(row[c]) for c in need])
    if not rows:
        raise ErgoReachError(f"{path.name}: needs at least one row of numbers")
    data = np.array(rows, dtype=float)
    return data[:, 0], np.radians(data[:, 1:])


def _assessment_input(args: argparse.Namespace, name: str):
    """``(linkage, theta, rate)`` from an angles CSV or a trial file."""
    from .linkage import Linkage

    p = Path(name)
    if p.suffix.lower() == ".csv" and p.is_file():
        with p.open(encoding="utf-8", errors="replace") as fh:
            head = [f.strip() for f in fh.readline().lstrip("\ufeff").split(",")]
        if "theta1" in head:  # marker CSVs name their columns NAME_x, NAME_y, NAME_z
            times, theta = read_angles_csv(p)
            odd = implausible_angles(theta)
            if odd:
                print(
                    f"warning: {p.name}: these are not angles a person can take: {odd}; the "
                    "file's angles must be in degrees, in the model's signs",
                    file=sys.stderr,
                )
            return Linkage.from_stature(args.stature, args.sex), theta, rate_from_times(times)
    prepared = _prepare(p, args)
    return prepared.reach.linkage, prepared.reach.theta, rate_from_times(prepared.times)


def _cmd_assess(args: argparse.Namespace) -> int:
    import json

    from .assess import ZONE_JOINTS, RulaDefaults, assess

    defaults = RulaDefaults()
    if args.defaults:
        try:
            data = json.loads(Path(args.defaults).read_text(encoding="utf-8-sig"))
        except FileNotFoundError:
            raise ErgoReachError(f"{args.defaults}: no such file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            raise ErgoReachError(f"{args.defaults}: not a JSON file ({exc})") from None
        try:
            defaults = RulaDefaults.from_dict(data)
        except TypeError as exc:
            raise ErgoReachError(f"{args.defaults}: {exc}") from None
    results = []
    for name in args.files:
        if Path(name).is_dir():  # the files in it, not the folder (a trial's message says one)
            raise ErgoReachError(
                f"{name}: is a folder; give the files to assess (reach or angle CSVs, trial "
                f"files), e.g. {Path(name) / '*.csv'}"
            )
        L, theta, rate = _assessment_input(args, name)
        results.append((name, assess(L, theta, rate, defaults)))
    rows = [
        [
            "file",
            "frames",
            "RULA max",
            "RULA mean",
            "AL1 s",
            "AL2 s",
            "AL3 s",
            "AL4 s",
            "worst joint zone",
        ]
    ]
    for name, a in results:
        s = a.summary()
        secs = s["action_level_seconds"]
        rows.append(
            [
                Path(name).name,
                str(s["frames"]),
                str(s["rula_max"]),
                f"{s['rula_mean']:.2f}",
                *(f"{secs[k]:.2f}" for k in "1234"),
                f"{s['worst_joint']}: {s['worst_zone']}",
            ]
        )
    print(_table(rows))
    if args.json:
        each = [{"file": n, "frames": a.frames_json(), "summary": a.summary()} for n, a in results]
        payload: dict = each[0] if len(each) == 1 else {"files": each}
        write_json(args.json, payload)
        print(f"wrote {args.json}")
    if args.csv:
        with Path(args.csv).open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(
                [
                    "file",
                    "frame",
                    "time",
                    "upper_arm",
                    "lower_arm",
                    "trunk",
                    "score_a",
                    "score_b",
                    "grand",
                    "action_level",
                    *[j.replace(" ", "_") for j in ZONE_JOINTS],
                ]
            )
            for name, a in results:
                r = a.rula
                for t in range(a.frames):
                    w.writerow(
                        [
                            Path(name).name,
                            t + 1,
                            f"{t / a.rate:.6f}",
                            r.upper_arm[t],
                            r.lower_arm[t],
                            r.trunk[t],
                            r.score_a[t],
                            r.score_b[t],
                            r.grand[t],
                            r.action_level[t],
                            *a.zones.zone[t],
                        ]
                    )
        print(f"wrote {args.csv}")
    if args.plot:
        from .plots import plot_assessment

        print(f"wrote {plot_assessment(results, args.plot)}")
    return 0


def _cmd_envelope(args: argparse.Namespace) -> int:
    from .envelope import ANSUR_II_THUMBTIP_REACH, reach_envelope, wall_reach
    from .rom import resolve_limits

    linkage = body_linkage(args)
    limits = resolve_limits(args.limits)
    if limits is None:
        raise ErgoReachError("an envelope needs a range of motion: --limits default or FILE.json")
    env = reach_envelope(linkage, limits, args.torso, args.grip, args.samples, args.seed)
    data = env.as_dict()
    data.update(
        {
            "stature_m": args.stature,
            "sex": args.sex.lower(),
            "arm_length_m": linkage.arm_length,
            "forward_from_back_m": wall_reach(env.max_forward_m, args.stature),
        }
    )
    near = min(
        ANSUR_II_THUMBTIP_REACH.items(),
        key=lambda kv: (kv[0][0] != args.sex, abs(kv[1][0] - args.stature)),
    )
    (sex, pct), (ref_stature, ref_reach) = near
    data["reference"] = {
        "source": "ANSUR II (Gordon et al. 2014), thumbtip reach",
        "sex": sex.lower(),
        "percentile": pct,
        "stature_m": ref_stature,
        "thumbtip_reach_m": ref_reach,
    }
    print(
        f"envelope ({args.torso} torso, grip {args.grip}): {len(env.vertices)} vertices, "
        f"{env.volume_m3:.3f} m3; forward reach at shoulder height {env.max_forward_m:.3f} m "
        f"from the acromion (arm {linkage.arm_length:.3f} m), "
        f"{data['forward_from_back_m']:.3f} m from the back; ANSUR II thumbtip reach of the "
        f"{pct}th-percentile {sex.lower()} ({ref_stature} m): {ref_reach} m"
    )
    write_json(args.json, data, indent=2)
    print(f"wrote {args.json}")
    if args.obj:
        env.write_obj(args.obj)
        print(f"wrote {args.obj}")
    return 0


SCHEDULER_HELP = (
    "a Dask scheduler address (tcp://HOST:PORT) to run on a cluster instead of local "
    "processes (needs dask[distributed])"
)


def trial_parent() -> Parser:
    """The trial options every command that reads a trial takes (also Blender's command line)."""
    tp = Parser(add_help=False)
    g = tp.add_argument_group("trial options")
    g.add_argument(
        "--markers", default="auto", help="preset: auto, paper, plug-in-gait, isb, xsens"
    )
    g.add_argument("--map", help="landmarks from labels: NAME=LABEL,... (A+B for a midpoint)")
    g.add_argument(
        "--side",
        default="right",
        choices=["right", "left", "auto"],
        help="left mirrors onto the model; auto: the arm whose wrist travels farther",
    )
    g.add_argument("--vertical", default="auto", help="lab up axis: auto, x, y, z, -y ...")
    g.add_argument(
        "--segment",
        type=number(1, 10**6, "--segment", integer=True),
        help="use reach segment N (see info)",
    )
    g.add_argument("--filter", default="6", help="low-pass cutoff in Hz, or off")
    g.add_argument("--rate", type=RATE, help="resample to this rate (Hz)")
    g.add_argument(
        "--max-gap",
        type=number(0, 10**6, "--max-gap", integer=True),
        default=10,
        help="fill gaps up to this many frames",
    )
    g.add_argument(
        "--cut", action="store_true", help="cut to the longest stretch without long gaps"
    )
    g.add_argument(
        "--pelvis",
        default="auto",
        choices=["auto", "trial", "frame"],
        help="one base frame per trial or per frame (auto: per frame if it moves > 2 cm)",
    )
    return tp


def _trial_commands(sub, tp: Parser) -> None:
    """info, angles, predict: reading a trial and predicting along it."""
    i = sub.add_parser(
        "info", parents=[tp], help="what a trial file holds: rate, labels, preset, gaps, segments"
    )
    i.add_argument("trial")
    i.set_defaults(func=_cmd_info)
    a = sub.add_parser("angles", parents=[tp], help="markers -> 7 angles per frame (degrees)")
    a.add_argument("trial")
    a.add_argument("--out", required=True)
    a.set_defaults(func=_cmd_angles)
    p = sub.add_parser(
        "predict", parents=[tp], help="predict from the trial's first posture along its hand path"
    )
    p.add_argument("trial")
    p.add_argument(
        "--weights", required=True, help="4 segment or 7 per-angle weights, comma-separated"
    )
    p.add_argument("--out", required=True)
    p.add_argument("--closed-loop", action="store_true", help="track the path (hand error < 1 mm)")
    p.set_defaults(func=_cmd_predict)


def _fit_commands(sub, tp: Parser) -> None:
    """fit, batch, validate: fitting weights to trials and testing strategies."""
    f = sub.add_parser("fit", parents=[tp], help="fit the weights to a trial")
    f.add_argument("trial")
    f.add_argument("--scenario", default="4", help="4, 7, or 7 comma-separated groups (-1 holds)")
    f.add_argument("--criterion", default="C1", choices=["C1", "C2", "C3", "all"])
    f.add_argument("--method", default="fast", choices=["fast", "anneal"])
    f.add_argument("--seed", type=SEED, default=0)
    f.add_argument(
        "--starts",
        type=number(1, 1000, "--starts", integer=True),
        default=3,
        help="seeded starts of the fast fitter",
    )
    f.add_argument(
        "--search",
        default="auto",
        choices=["auto", "local", "global"],
        help="fast fitter: a population search when the criterion is rugged (auto), never, "
        "or always",
    )
    f.add_argument("--json", help="write the result here")
    f.add_argument("--plot", help="PNG of predicted vs measured angles (needs matplotlib)")
    f.add_argument(
        "--limits",
        default="off",
        help="range of motion for the predictions: off (the paper), default, or FILE.json",
    )
    f.set_defaults(func=_cmd_fit)
    b = sub.add_parser(
        "batch", parents=[tp], help="fit many trials in parallel and summarise like Table 2"
    )
    b.add_argument("trials", nargs="+")
    b.add_argument("--scenario", default="4")
    b.add_argument("--criterion", default="C1", choices=["C1", "C2", "C3"])
    b.add_argument("--method", default="fast", choices=["fast", "anneal"])
    b.add_argument("--seed", type=SEED, default=0)
    b.add_argument("--jobs", type=number(1, 256, "--jobs", integer=True), default=2)
    b.add_argument("--out", help="summary CSV")
    b.add_argument("--plot", help="PNG of the segment shares per trial (needs matplotlib)")
    b.add_argument("--scheduler", help=SCHEDULER_HELP)
    b.set_defaults(func=_cmd_batch)
    v = sub.add_parser(
        "validate",
        parents=[tp],
        help="leave-one-out: how well equal weights, presets, pooled fits and a strategy model "
        "predict reaches they were not fitted on",
    )
    v.add_argument("trials", nargs="+")
    v.add_argument(
        "--all-segments", action="store_true", help="each reach segment of each file is a trial"
    )
    v.add_argument(
        "--group-by",
        default="trial",
        choices=["trial", "subject"],
        help="leave out one trial, or every trial of one subject (marker-label prefix)",
    )
    v.add_argument("--seed", type=SEED, default=0)
    v.add_argument("--jobs", type=number(1, 256, "--jobs", integer=True), default=2)
    v.add_argument("--scheduler", help=SCHEDULER_HELP)
    v.add_argument("--json", help="write the held-out table and summary here")
    v.add_argument("--plot", help="PNG of the held-out C1 per method (needs matplotlib)")
    v.add_argument("--model-out", help="save the strategy model fitted on all trials (JSON; "
                   "those whose own fit's criterion was chaotic left out)")  # fmt: skip
    v.set_defaults(func=_cmd_validate)


def _design_commands(sub, tp: Parser) -> None:
    """demo, rom, reach: the range of motion and reaches to designed targets."""
    d = sub.add_parser(
        "demo", parents=[tp], help="run the core on the bundled example trial and print a table"
    )
    d.add_argument("trial", nargs="?", default=str(EXAMPLE_TRIAL))
    d.set_defaults(func=_cmd_demo)
    r = sub.add_parser("rom", help="the range of motion: per-angle limits in the model's signs")
    r.add_argument("--limits", help="a range-of-motion JSON file to show (default: the defaults)")
    r.add_argument("--json", help="write the table as JSON (edit it and pass it to --limits)")
    r.set_defaults(func=_cmd_rom)
    re_ = sub.add_parser("reach", help="predict reaches to targets within the range of motion")
    re_.add_argument(
        "--target", help="X,Y,Z in metres, model frame (from L5/S1: right, forward, up)"
    )
    re_.add_argument("--targets", help="CSV with columns name,x,y,z (metres, model frame)")
    re_.add_argument("--start", help="start posture, 7 angles in degrees (default: seated)")
    body = re_.add_mutually_exclusive_group()
    body.add_argument(
        "--stature", type=number(1.0, 2.3, "--stature (m)"), default=1.75, help="metres"
    )
    re_.add_argument("--sex", default="male", type=str.upper, choices=["MALE", "FEMALE"])
    body.add_argument(
        "--percentile",
        type=number(1, 99, "--percentile"),
        help="stature percentile of the sex in ANSUR II (instead of --stature)",
    )
    strategy = re_.add_mutually_exclusive_group()
    strategy.add_argument(
        "--preset",
        default="AP",
        help="strategy preset: AP, ML, UD, EQUAL, or AUTO (the type of each reach's direction)",
    )
    strategy.add_argument(
        "--strategy-model", help="a strategy model JSON (from validate --model-out): per target"
    )
    strategy.add_argument(
        "--weights", help="4 or 7 weights, comma-separated (instead of the preset)"
    )
    re_.add_argument(
        "--duration",
        type=number(0.0, 3600.0, "--duration (s)", above=True),
        default=1.0,
        help="seconds per reach",
    )
    re_.add_argument("--rate", type=RATE, default=25.0, help="frames per second")
    re_.add_argument(
        "--grip",
        default="wrist",
        choices=["wrist", "palm", "fingertips"],
        help="the point of the hand that arrives at the target",
    )
    re_.add_argument("--limits", default="default", help="default, off, or a FILE.json")
    re_.add_argument(
        "--clamp",
        action="store_true",
        help="stop short of unreachable targets instead of refusing them",
    )
    re_.add_argument("--out", help="CSV of the one target's reach")
    re_.add_argument("--out-dir", help="folder for one CSV per target")
    re_.add_argument("--json", help="summary JSON")
    re_.set_defaults(func=_cmd_reach)


def _assessment_commands(sub, tp: Parser) -> None:
    """assess, envelope, synth: scoring postures, reach envelopes, test data."""
    asp = sub.add_parser(
        "assess", parents=[tp], help="RULA and posture zones per frame of angle CSVs or trials"
    )
    asp.add_argument("files", nargs="+", help="angles CSVs (frame,time,theta1..7) or trial files")
    asp.add_argument(
        "--stature",
        type=number(1.0, 2.3, "--stature (m)"),
        default=1.75,
        help="for angle CSVs: metres",
    )
    asp.add_argument("--sex", default="male", type=str.upper, choices=["MALE", "FEMALE"])
    asp.add_argument("--defaults", help="JSON of the RULA scores the model cannot see")
    asp.add_argument("--json", help="per-frame scores and the summary")
    asp.add_argument("--csv", help="per-frame scores as CSV")
    asp.add_argument("--plot", help="PNG: score over time and zone bars (needs matplotlib)")
    asp.set_defaults(func=_cmd_assess)
    ev = sub.add_parser("envelope", help="reach envelope of a body within its range of motion")
    ev_body = ev.add_mutually_exclusive_group()
    ev_body.add_argument(
        "--stature", type=number(1.0, 2.3, "--stature (m)"), default=1.75, help="metres"
    )
    ev.add_argument("--sex", default="male", type=str.upper, choices=["MALE", "FEMALE"])
    ev_body.add_argument(
        "--percentile",
        type=number(1, 99, "--percentile"),
        help="stature percentile of the sex in ANSUR II (instead of --stature)",
    )
    ev.add_argument("--torso", default="still", choices=["still", "free"])
    ev.add_argument("--grip", default="wrist", choices=["wrist", "palm", "fingertips"])
    ev.add_argument("--limits", default="default", help="default or FILE.json")
    ev.add_argument(
        "--samples", type=number(200, 2_000_000, "--samples", integer=True), default=20000
    )
    ev.add_argument("--seed", type=SEED, default=0)
    ev.add_argument("--json", required=True)
    ev.add_argument("--obj", help="the envelope as a Wavefront OBJ (model frame, metres)")
    ev.set_defaults(func=_cmd_envelope)
    s = sub.add_parser("synth", help="write a synthetic protocol reach (.csv or .c3d)")
    s.add_argument("out")
    s.add_argument("--code", default="AP13", help="protocol path, AP13 ... UD48")
    s.add_argument("--weights", default="3,1,1.5,1", help="the true segment weights")
    s.add_argument("--stature", type=number(1.0, 2.3, "--stature (m)"), default=1.75)
    s.add_argument("--sex", default="MALE")
    s.add_argument(
        "--duration", type=number(0.0, 3600.0, "--duration (s)", above=True), default=1.2
    )
    s.add_argument("--rate", type=RATE, default=25.0)
    s.add_argument("--noise-mm", type=number(0.0, 1000.0, "--noise-mm"), default=0.5)
    s.add_argument("--seed", type=SEED, default=0)
    s.set_defaults(func=_cmd_synth)


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="python -m core", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    tp = trial_parent()
    for add in (_trial_commands, _fit_commands, _design_commands, _assessment_commands):
        add(sub, tp)
    return ap


#: The options (argparse names) that name files a command writes.
OUTPUT_OPTIONS = ("out", "json", "csv", "plot", "obj", "model_out")


def _plot_types() -> dict[str, str]:
    """The picture types ``--plot`` can write, by suffix (matplotlib's Agg canvas)."""
    from .plots import _pyplot

    _pyplot()  # the error that names the missing matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    types = dict(FigureCanvasAgg.get_supported_filetypes())
    types.pop("pgf", None)  # written through LaTeX (xelatex), which failed after the work
    return types


def check_outputs(
    args: argparse.Namespace,
    files: Sequence[str] = OUTPUT_OPTIONS,
    folders: Sequence[str] = ("out_dir",),
) -> list[Path]:
    """Before any work, the files the command is to write (the options ``files``, returned):
    none of them one of its input files or another of them, each in a folder that exists and
    not itself a folder, a ``--plot`` of a picture type matplotlib writes; the options
    ``folders`` name folders where they exist. So a long fit or study is not lost at the end
    to a mistyped path, and no input is overwritten."""
    for key in (*files, *folders):
        value = getattr(args, key, None)
        if isinstance(value, str) and not value.strip():  # given, but empty: not "not given"
            what = "a folder to write into" if key in folders else "a file to write"
            raise ErgoReachError(f"--{key.replace('_', '-')} is empty: give the name of {what}")
    named = {key: str(v) for key in files if (v := getattr(args, key, None))}
    values = [v for key, v in vars(args).items() if key not in files and key not in folders]
    flat = [x for v in values for x in (v if isinstance(v, list) else [v])]
    inputs = [Path(v) for v in flat if isinstance(v, str) and v and Path(v).is_file()]
    # the folders the command makes (--out-dir): an output may go into one
    made = {os.path.realpath(v) for key in folders if (v := getattr(args, key, None))}
    taken: dict[str, str] = {}
    for key, value in named.items():
        opt, path = "--" + key.replace("_", "-"), Path(value)
        if path.is_dir():
            raise ErgoReachError(f"{opt} {value} is a folder: give the name of a file in it")
        if value.endswith(("/", os.sep)):  # a folder that does not exist (pathlib drops the /)
            raise ErgoReachError(
                f"{opt} {value}: there is no folder {value}, and a file is written here: give "
                "the name of a file in a folder that exists"
            )
        if not path.parent.is_dir() and os.path.realpath(path.parent) not in made:
            raise ErgoReachError(
                f"{opt} {value}: there is no folder {path.parent}; create it first or write "
                "the file elsewhere"
            )
        if path.exists() and any(os.path.samefile(path, p) for p in inputs):
            raise ErgoReachError(
                f"{opt} {value} is one of this command's input files, which writing it would "
                "destroy: write the output to another file"
            )
        real = os.path.realpath(path)
        if real in taken:
            raise ErgoReachError(
                f"{taken[real]} and {opt} both name {value}: give each its own file"
            )
        taken[real] = opt
    if "plot" in named:
        types = _plot_types()
        suffix = Path(named["plot"]).suffix.lower().lstrip(".")
        if suffix not in types:
            known = ", ".join(f".{t}" for t in sorted(types))
            what = f"its type .{suffix} is not one" if suffix else "it has no type"
            raise ErgoReachError(
                f"--plot {named['plot']}: {what} matplotlib writes; end the name with one of "
                f"{known} (e.g. .png)"
            )
    for key in folders:
        folder = getattr(args, key, None)
        if folder and Path(folder).exists() and not Path(folder).is_dir():
            opt = "--" + key.replace("_", "-")
            raise ErgoReachError(f"{opt} {folder} is a file, not a folder: name a folder")
    return [Path(v) for v in named.values()]


def _written_in_part(new: Sequence[Path], failed: str | None) -> list[Path]:
    """Of the outputs this run created (``new``), the one a failed write left cut off: the one
    the error names, or the only one there is (a full disk or a size limit names none; with
    several, which one is not known, and none is removed)."""
    made = [p for p in new if p.is_file()]
    if failed is not None:
        return [p for p in made if os.path.realpath(p) == os.path.realpath(failed)]
    return made if len(new) == 1 else []


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    outputs: list[Path] = []
    new: list[Path] = []  # the outputs this run creates: removed if a write fails
    try:
        outputs = check_outputs(args)
        new = [p for p in outputs if not p.exists()]
        return int(args.func(args))
    except BrokenPipeError:
        # The reader went away (`... | head`): stop quietly, as command-line tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except ErgoReachError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path to read or write: missing, a folder, no permission, disk full
        cut = _written_in_part(new, exc.filename)
        for p in cut:  # a file that looks whole would mislead
            p.unlink(missing_ok=True)
        where = exc.filename if exc.filename is not None else " or ".join(map(str, cut or outputs))
        gone = f" (removed {', '.join(map(str, cut))}: written in part)" if cut else ""
        unsure = [p for p in new if p.is_file()] if exc.filename is None and not cut else []
        if len(unsure) == 1:
            gone = f" (check that {unsure[0]} is whole)"
        elif unsure:
            gone = f" (one of {', '.join(map(str, unsure))} may be cut off: check them)"
        print(
            f"error: cannot use {where or 'a file'}: {exc.strerror or exc}{gone}", file=sys.stderr
        )
        return 2
