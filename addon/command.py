"""``blender -b scene.blend --command ergoreach <subcommand> ...`` (Blender 4.2 and later).

bake   reaches of a mannequin to targets (objects, coordinates or a CSV), save, render
fit    fit trial files and write a summary CSV (the paper's Table 2 statistics)
assess RULA and posture zones of the scene's mannequins' actions, one JSON each
demo   build the demo workstation scene, fit, bake, save and render
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import bpy

from ..core.cli import Parser, number
from ..core.errors import ErgoReachError, span
from ..core.writers import write_json
from . import convert, render, workflow


def _parser() -> argparse.ArgumentParser:
    ap = Parser(prog="blender -b [FILE] --command ergoreach", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="sub", required=True)
    b = sub.add_parser("bake", help="bake reaches to targets, save the .blend, optionally render")
    b.add_argument("--mannequin", help="mannequin object (default: the only or active one)")
    b.add_argument(
        "--target", action="append", default=[], help="object name, or x,y,z in metres (repeatable)"
    )
    b.add_argument("--targets", help="CSV with columns name or x,y,z, and optional duration")
    b.add_argument("--duration", type=float, default=1.0)
    b.add_argument(
        "--preset",
        default="AP",
        help="strategy preset: AP, ML, UD, EQUAL, AUTO (each reach's movement type), or MODEL "
        "(the saved strategy model)",
    )
    b.add_argument("--weights", help="4 or 7 comma-separated weights (instead of the preset)")
    b.add_argument("--strategy", help="a saved strategy's name (instead of the preset)")
    b.add_argument(
        "--pause",
        type=number(0, 100000, "--pause", integer=True),
        default=10,
        help="frames between successive reaches",
    )
    b.add_argument(
        "--grip",
        default="palm",
        choices=["palm", "fingertips", "wrist"],
        help="the point of the hand that arrives at each target",
    )
    b.add_argument(
        "--no-limits",
        action="store_true",
        help="ignore the mannequin's range of motion (the paper's unlimited model)",
    )
    b.add_argument(
        "--hand",
        default="right",
        choices=["right", "left", "auto"],
        help="the hand that reaches (auto: the one on each target's side)",
    )
    b.add_argument(
        "--no-gaze",
        action="store_true",
        help="keep the head still (default: it looks at the target)",
    )
    b.add_argument(
        "--no-scene-check",
        action="store_true",
        help="do not test the baked body against the scene's objects nor its arms against the "
        "body itself (default: warn of each one it passes through)",
    )
    b.add_argument(
        "--no-body-check",
        action="store_true",
        help="do not test the arms against the body itself (default: warn of each part of it "
        "an arm passes through)",
    )
    b.add_argument(
        "--straight",
        action="store_true",
        help="keep each target's path straight where it takes an arm through the body, or "
        "only the arm through a scene object on the way (default: bow it around, forward and "
        "up or outward and up)",
    )
    b.add_argument("--out", help="save the scene to this .blend")
    b.add_argument("--render", help="frames to render, e.g. 1,25,50 or 'last'")
    b.add_argument("--render-dir", default="render")
    from ..core.cli import trial_parent

    # The trial options are the core's own (--markers, --map, --side, --filter, --rate, ...).
    f = sub.add_parser("fit", parents=[trial_parent()], help="fit trial files, write a summary CSV")
    f.add_argument("trials", nargs="+")
    f.add_argument("--out", default="summary.csv")
    f.add_argument("--criterion", default="C1")
    f.add_argument("--scenario", default="4")
    f.add_argument("--method", default="fast")
    f.add_argument("--jobs", type=number(1, 256, "--jobs", integer=True), default=1)
    a = sub.add_parser("assess", help="RULA and posture zones of the scene's baked actions")
    a.add_argument("--mannequin", help="mannequin object (default: every mannequin)")
    a.add_argument("--action", help="action to assess (default: each mannequin's active one)")
    a.add_argument("--out", required=True, help="folder for one JSON per action")
    d = sub.add_parser("demo", help="build, fit, bake, save and render the demo scene")
    d.add_argument("--out", default="out", help="folder for demo.blend and the frames")
    d.add_argument("--trial", help="trial file (default: the bundled example)")
    d.add_argument("--samples", type=number(1, 4096, "--samples", integer=True), default=16)
    d.add_argument("--size", type=number(16, 8192, "--size", integer=True), default=480)
    d.add_argument(
        "--frames",
        type=number(0, 4, "--frames", integer=True),
        default=4,
        help="how many of the reaches' last frames to render (0-4)",
    )
    return ap


def _targets(args, scene) -> list[tuple[str, tuple[float, float, float] | None, float]]:
    out = []
    for t in args.target:
        parts = t.split(",")
        if len(parts) == 3:
            try:
                out.append(
                    (f"Target {len(out) + 1}", tuple(float(v) for v in parts), args.duration)
                )
                continue
            except ValueError:
                pass
        out.append((t, None, args.duration))
    if args.targets:
        from ..core.cli import csv_rows, target_xyz

        path = Path(args.targets)
        _, rows, lines = csv_rows(path, "--targets")
        for row, line in zip(rows, lines):
            where = f"{path.name} line {line}"
            try:
                dur = float(row.get("duration") or args.duration)
            except ValueError:
                raise ErgoReachError(
                    f"{where}: duration {row.get('duration')!r} is not a number of seconds"
                ) from None
            if not (dur > 0 and dur <= 3600):
                raise ErgoReachError(
                    f"{where}: duration {dur:g} s must be above 0 and at most 3600"
                )
            xyz = target_xyz(row, where)
            if xyz is not None:
                out.append((row.get("name") or f"Target {len(out) + 1}", tuple(xyz.tolist()), dur))
            elif row.get("name"):
                out.append((row["name"], None, dur))
            else:
                raise ErgoReachError(f"{where}: needs a name or x, y, z")
    if not out:
        raise ErgoReachError("give targets with --target NAME|x,y,z or --targets file.csv")
    return out


def _frames(spec: str, first: int | None = None, last: int | None = None) -> list[int]:
    """The frames of ``--render`` (numbers and 'last', comma-separated), each within the scene's
    ``first..last`` once those are known (the syntax is checked before the bake)."""
    out = []
    for v in (w.strip() for w in spec.split(",")):
        if not v:
            continue
        if v == "last":
            out.append(last if last is not None else 0)
            continue
        try:
            out.append(int(v))
        except ValueError:
            raise ErgoReachError(
                f"--render {spec!r}: give frame numbers like 1,25,50 or 'last'"
            ) from None
    if not out:
        raise ErgoReachError(f"--render {spec!r}: give frame numbers like 1,25,50 or 'last'")
    if first is not None and last is not None:
        outside = [f for f in out if not first <= f <= last]
        if outside:
            raise ErgoReachError(
                f"--render: frame(s) {', '.join(map(str, outside))} are outside the scene's "
                f"{span(first, last)}: give frames of the bake (or 'last')"
            )
    return out


def _bake(args) -> int:
    if args.render:
        _frames(args.render)  # its syntax, before the bake
    context = bpy.context
    scene = context.scene
    name = args.mannequin
    if not name:
        found = [o for o in scene.objects if o.ergoreach.is_mannequin]
        if len(found) != 1 and workflow.active_mannequin(context) is None:
            raise ErgoReachError(
                f"the scene has {len(found)} mannequins: name one with --mannequin"
            )
        name = (workflow.active_mannequin(context) or found[0]).name
    choice = args.preset.upper()
    weights = (
        {"weights": choice}
        if choice in workflow.REACH_DEPENDENT
        else {"weights": "PRESET", "preset": args.preset}
    )
    if args.weights:
        from ..core.cli import parse_weights

        weights = {"weights": "CUSTOM", "custom": parse_weights(args.weights)}
    elif args.strategy:
        weights = {"weights": "SAVED", "strategy": args.strategy}
    frame = scene.frame_current
    for i, (label, xyz, dur) in enumerate(_targets(args, scene)):
        if xyz is not None:
            empty = bpy.data.objects.new(label, None)
            (context.collection or scene.collection).objects.link(empty)
            empty.location = tuple(v / convert.metres_per_unit(scene) for v in xyz)  # metres
            label = empty.name
        action, pred, described = workflow.bake_reach(
            context,
            mannequin=name,
            source="TARGET",
            target=label,
            duration=dur,
            frame_start=frame,
            replace=i > 0,
            grip=args.grip.upper(),
            use_limits=not args.no_limits,
            hand=args.hand.upper(),
            gaze=not args.no_gaze,
            check_scene=not args.no_scene_check,
            check_body=False if args.no_body_check else None,
            avoid_body=not args.straight,
            avoid_scene=not args.straight,
            **weights,
        )
        print(
            f"baked {label}: frames {span(frame, frame + len(pred.theta) - 1)} into {action.name} ({described}), "
            f"hand error {pred.max_hand_error * 1000:.2f} mm"
        )
        for line in pred.warnings:
            print(f"  warning: {line}")
        rom = convert.mannequin_rom(bpy.data.objects[name], convert.action_hand(action))
        for line in workflow.limit_report(pred, rom, frame):
            print(f"  {line}")
        frame += len(pred.theta) - 1 + args.pause
    scene.frame_end = max(scene.frame_end, frame - args.pause)
    if args.out:
        bpy.ops.wm.save_as_mainfile(filepath=str(Path(args.out).resolve()))
        print(f"saved {args.out}")
    if args.render:
        for p in render.render_frames(
            scene, _frames(args.render, scene.frame_start, scene.frame_end), Path(args.render_dir)
        ):
            print(f"rendered {p}")
    return 0


def _fit(args) -> int:
    from ..core.batch import print_batch, run_batch
    from ..core.cli import batch_status, trial_options

    items, summary, warnings = run_batch(
        args.trials,
        out=args.out,
        criterion=args.criterion,
        scenario=args.scenario,
        method=args.method,
        jobs=args.jobs,
        trial_options=trial_options(args),
    )
    print_batch(summary, warnings, args.out)
    return batch_status(items)


def _assess(args) -> int:
    context = bpy.context
    if args.mannequin:
        mannequins = [workflow.active_mannequin(context, args.mannequin)]
    else:
        mannequins = [o for o in context.scene.objects if o.ergoreach.is_mannequin]
    if not mannequins:
        raise ErgoReachError("the scene has no mannequin to assess")
    action = None
    if args.action:
        action = bpy.data.actions.get(args.action)
        if action is None:
            names = ", ".join(a.name for a in bpy.data.actions) or "none"
            raise ErgoReachError(f"no action named {args.action!r}; actions: {names}")
        if len(mannequins) > 1:  # each would score it and write the one file over the other's
            raise ErgoReachError(
                f"--action {args.action}: the scene has {len(mannequins)} mannequins "
                f"({', '.join(o.name for o in mannequins)}); say whose with --mannequin"
            )
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ErgoReachError(f"cannot write to {out}: {exc.strerror or exc}") from None
    print(
        f"{'mannequin':<20} {'action':<28} {'frames':>6} {'RULA max':>8} {'mean':>5}  worst joint zone"
    )
    for obj in mannequins:
        result = workflow.assess_action(context, obj, action)
        act = action or obj.animation_data.action
        s = result.summary()
        path = out / f"{act.name.replace('/', '_')}.json"
        write_json(
            path,
            {
                "mannequin": obj.name,
                "action": act.name,
                "frames": result.frames_json(),
                "summary": s,
            },
        )
        print(
            f"{obj.name:<20} {act.name:<28} {s['frames']:>6} {s['rula_max']:>8} "
            f"{s['rula_mean']:>5.2f}  {s['worst_joint']}: {s['worst_zone']}"
        )
    return 0


def _demo(args) -> int:
    from . import demo

    demo.run(
        Path(args.out), trial=args.trial, samples=args.samples, size=args.size, frames=args.frames
    )
    return 0


def main(argv: list[str]) -> int:
    """The command's entry point: ``argv`` are the words after ``--command ergoreach``."""
    # "--target -0.3,-0.4,0.9": a coordinate may start with a minus sign; bind it to --target.
    words: list[str] = []
    it = iter(argv)
    for w in it:
        words.append(f"--target={next(it, '')}" if w == "--target" else w)
    try:
        args = _parser().parse_args(words)
    except SystemExit as exc:
        return int(exc.code or 0)
    # The files and folders each command writes, checked before any work (core.cli)
    files, folders = {
        "bake": (["out"], ["render_dir"] if args.sub == "bake" and args.render else []),
        "fit": (["out"], []),
        "assess": ([], ["out"]),
        "demo": ([], ["out"]),
    }[args.sub]
    try:
        from ..core.cli import check_outputs

        check_outputs(args, files, folders)
        return {"bake": _bake, "fit": _fit, "assess": _assess, "demo": _demo}[args.sub](args)
    except ErgoReachError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path to read or write: missing, a folder, no permission, disk full
        print(f"error: cannot use {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2


_handle = None


def register() -> None:
    global _handle
    if hasattr(bpy.utils, "register_cli_command"):
        from . import ids

        _handle = bpy.utils.register_cli_command(ids.CLI_COMMAND, main)


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
