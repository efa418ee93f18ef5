"""``python -m core``: the core's command line, for scripts, batch jobs and our own checks.

Errors a user can fix print one line to stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .criteria import ReachProblem
from .errors import ErgoReachError
from .kinematics import ANGLE_NAMES
from .predict import expand_weights, predict
from .trials import load_reach

EXAMPLE_TRIAL = Path(__file__).resolve().parent.parent / "assets" / "example_reach.csv"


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
    lines = ["  ".join(c.rjust(w) if j else c.ljust(w) for j, (c, w) in enumerate(zip(r, widths)))
             for r in rows]  # fmt: skip
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cmd_angles(args: argparse.Namespace) -> int:
    times, reach = load_reach(args.trial)
    for msg in reach.warnings:
        print(f"warning: {msg}", file=sys.stderr)
    write_angles_csv(args.out, times, reach.theta)
    print(f"wrote {len(times)} frames of 7 angles (degrees) to {args.out}")
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    times, reach = load_reach(args.trial)
    w = parse_weights(args.weights)
    pred = predict(reach.linkage, reach.theta[0], reach.hand_path, w, closed_loop=args.closed_loop)
    write_angles_csv(args.out, times, pred.theta)
    crit = ReachProblem(reach.linkage, reach.theta, reach.hand_path).criteria(w)
    form = "closed-loop" if args.closed_loop else "open-loop"
    print(f"wrote {len(times)} frames of {form} predicted angles (degrees) to {args.out}")
    print(f"C1 {crit['C1']:.3f} deg  C2 {crit['C2']:.3f} deg/frame  C3 {crit['C3']:.3f} deg  "
          f"(open-loop criteria); max hand error {pred.max_hand_error * 1000:.2f} mm")  # fmt: skip
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    times, reach = load_reach(args.trial)
    L = reach.linkage
    problem = ReachProblem(L, reach.theta, reach.hand_path)
    print(f"trial {args.trial}: {len(times)} frames at {1.0 / np.median(np.diff(times)):.1f} Hz")
    print(f"linkage: l1 {L.l1:.3f} m, l2 {L.l2:.3f} m, l3 {L.l3:.3f} m, l4 {L.l4:.3f} m, "
          f"alpha {np.degrees(L.alpha):.1f} deg\n")  # fmt: skip
    rows = [["weights (torso, clavicle, upper arm, forearm)", "C1 deg", "C2 deg/fr", "C3 deg",
             "closed-loop hand err mm"]]  # fmt: skip
    for w in ([1, 1, 1, 1], [4, 1, 1, 1], [1, 4, 1, 1], [1, 1, 4, 1], [1, 1, 1, 4]):
        c = problem.criteria(w)
        pred = predict(L, reach.theta[0], reach.hand_path, w, closed_loop=True)
        rows.append([",".join(map(str, w)), f"{c['C1']:.3f}", f"{c['C2']:.3f}", f"{c['C3']:.3f}",
                     f"{pred.max_hand_error * 1000:.3f}"])  # fmt: skip
    print(_table(rows))
    print("\nangle ranges over the trial (deg):")
    lo, hi = np.degrees(reach.theta.min(axis=0)), np.degrees(reach.theta.max(axis=0))
    for i, name in enumerate(ANGLE_NAMES):
        print(f"  theta{i + 1} {name:<36} {lo[i]:8.2f} .. {hi[i]:8.2f}")
    return 0


def _cmd_synth(args: argparse.Namespace) -> int:
    from .landmark_csv import write_landmark_csv
    from .linkage import Linkage
    from .markers import BaseFrame
    from .paths import PROTOCOL_TRIALS, protocol_paths
    from .synthetic import landmarks_from_angles, synthetic_reach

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
    times = np.arange(reach.frames) / args.rate
    write_landmark_csv(args.out, times, noisy)
    print(
        f"wrote {reach.frames} frames of {args.code} ({args.noise_mm} mm marker noise) to {args.out}"
    )
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    import json

    from .fit import cross_examine, fit_weights

    times, reach = load_reach(args.trial)
    problem = ReachProblem(reach.linkage, reach.theta, reach.hand_path, name=Path(args.trial).stem)
    opts: dict = {"rng": args.seed}
    if args.method == "fast":
        opts["starts"] = args.starts
    if args.criterion == "all":
        xe = cross_examine(problem, args.scenario, args.method, **opts)
        result = xe.result
        print("cross-examination: each fit (row) scored with every criterion (columns)")
        print(_table(xe.rows()))
        print(f"chosen: the {xe.chosen} fit (lowest sum of criteria relative to the best in each)")
        extra = {"cross_examination": {"rows": list(xe.fits), "columns": ["C1", "C2", "C3"],
                                        "table": xe.table.tolist(), "chosen": xe.chosen}}  # fmt: skip
    else:
        result = fit_weights(problem, args.criterion, args.scenario, args.method, **opts)
        extra = {}
    shares = ", ".join(f"{v:.1f}" for v in result.segment_percent)
    print(f"{result.method} fit on {result.criterion}: {result.value:.4f} "
          f"({result.evaluations} evaluations, {result.elapsed_s * 1000:.0f} ms, {result.exit_reason})")  # fmt: skip
    print(f"segment shares % (torso, clavicle, upper arm, forearm): {shares}")
    print("criteria: " + "  ".join(f"{k} {v:.4f}" for k, v in result.criteria.items()))
    for note in result.notes:
        print(f"note: {note}")
    if args.plot:
        from .plots import plot_profiles

        print(
            f"wrote {plot_profiles(problem, result, args.plot, 1.0 / float(np.median(np.diff(times))))}"
        )
    if args.json:
        payload = result.as_dict()
        payload.update(extra)
        payload["trial"] = str(args.trial)
        Path(args.json).write_text(json.dumps(payload, indent=2))
        print(f"wrote {args.json}")
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    from .batch import fit_many, summarise, summary_table, write_summary_csv

    items = fit_many(args.trials, args.criterion, args.scenario, args.method, jobs=args.jobs,
                     seed=args.seed)  # fmt: skip
    for it in items:
        if it.error:
            print(f"warning: {it.name}: {it.error}", file=sys.stderr)
    if all(it.result is None for it in items):
        raise ErgoReachError("no trial could be fitted (see the warnings above)")
    summary = summarise(items)
    print(summary_table(summary))
    if args.out:
        write_summary_csv(args.out, items, summary)
        print(f"wrote {args.out}")
    if args.plot:
        from .plots import plot_shares

        print(f"wrote {plot_shares(items, args.plot)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m core", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    a = sub.add_parser("angles", help="markers -> 7 angles per frame (degrees)")
    a.add_argument("trial")
    a.add_argument("--out", required=True)
    a.set_defaults(func=_cmd_angles)
    p = sub.add_parser("predict", help="predict from the trial's first posture along its hand path")
    p.add_argument("trial")
    p.add_argument(
        "--weights", required=True, help="4 segment or 7 per-angle weights, comma-separated"
    )
    p.add_argument("--out", required=True)
    p.add_argument("--closed-loop", action="store_true", help="track the path (hand error < 1 mm)")
    p.set_defaults(func=_cmd_predict)
    f = sub.add_parser("fit", help="fit the weights to a trial")
    f.add_argument("trial")
    f.add_argument("--scenario", default="4", help="4, 7, or 7 comma-separated groups (-1 holds)")
    f.add_argument("--criterion", default="C1", choices=["C1", "C2", "C3", "all"])
    f.add_argument("--method", default="fast", choices=["fast", "anneal"])
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--starts", type=int, default=3, help="seeded starts of the fast fitter")
    f.add_argument("--json", help="write the result here")
    f.add_argument("--plot", help="PNG of predicted vs measured angles (needs matplotlib)")
    f.set_defaults(func=_cmd_fit)
    b = sub.add_parser("batch", help="fit many trials in parallel and summarise like Table 2")
    b.add_argument("trials", nargs="+")
    b.add_argument("--scenario", default="4")
    b.add_argument("--criterion", default="C1", choices=["C1", "C2", "C3"])
    b.add_argument("--method", default="fast", choices=["fast", "anneal"])
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--jobs", type=int, default=2)
    b.add_argument("--out", help="summary CSV")
    b.add_argument("--plot", help="PNG of the segment shares per trial (needs matplotlib)")
    b.set_defaults(func=_cmd_batch)
    d = sub.add_parser("demo", help="run the core on the bundled example trial and print a table")
    d.add_argument("trial", nargs="?", default=str(EXAMPLE_TRIAL))
    d.set_defaults(func=_cmd_demo)
    s = sub.add_parser("synth", help="write a synthetic protocol reach as a landmark CSV")
    s.add_argument("out")
    s.add_argument("--code", default="AP13", help="protocol path, AP13 ... UD48")
    s.add_argument("--weights", default="3,1,1.5,1", help="the true segment weights")
    s.add_argument("--stature", type=float, default=1.75)
    s.add_argument("--sex", default="MALE")
    s.add_argument("--duration", type=float, default=1.2)
    s.add_argument("--rate", type=float, default=25.0)
    s.add_argument("--noise-mm", type=float, default=0.5)
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=_cmd_synth)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ErgoReachError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
