"""The Blender workflow as plain functions: import a trial, fit it, bake reaches.

Operators, the console API and the ``--command`` line all call these. They take explicit
arguments (no UI context needed) and raise :class:`ErgoReachError` for user-fixable problems,
leaving nothing half-made behind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields
from dataclasses import replace as dataclass_replace
from pathlib import Path

import bpy
import numpy as np

from ..core.criteria import ReachProblem
from ..core.errors import ErgoReachError, shown, span
from ..core.linkage import Linkage
from ..core.markers import LANDMARKS
from ..core.readers import read_trial
from ..core.trials import TrialOptions, prepare_trial
from . import clearance, convert, ids, rig


def scene_rate(scene) -> float:
    return scene.render.fps / scene.render.fps_base


def active_mannequin(context, name: str | None = None, *, bones: bool = True):
    """The named mannequin, else the active object if it is one, else None. With ``bones`` (for
    whatever reads or writes its pose), a rig that lacks a bone is an error naming it; without
    (its range of motion, its place), it is not."""
    if name:
        obj = bpy.data.objects.get(name)
        if obj is None or not obj.ergoreach.is_mannequin:
            names = [o.name for o in bpy.data.objects if o.ergoreach.is_mannequin]
            raise ErgoReachError(
                f"no mannequin named {name!r}; mannequins: {', '.join(names) or 'none'}"
            )
    else:
        obj = context.view_layer.objects.active if context.view_layer else None
        if obj is None or not obj.ergoreach.is_mannequin:
            return None
    if bones:
        convert.require_bones(obj)
    return obj


def require_mannequin(context, name: str | None = None, *, bones: bool = True):
    """:func:`active_mannequin`, or an error that says how to get one."""
    obj = active_mannequin(context, name, bones=bones)
    if obj is None:
        raise ErgoReachError(
            "no mannequin is active: select one or add one (Add > Armature > Seated Mannequin)"
        )
    return obj


def _unique(coll, base: str) -> str:
    if base not in coll:
        return base
    i = 1
    while f"{base}.{i:03d}" in coll:
        i += 1
    return f"{base}.{i:03d}"


def trial_linkage(item) -> Linkage:
    v = convert.load_array(item, "linkage")
    return Linkage(*[float(x) for x in v])


def trial_problem(item) -> ReachProblem:
    """The stored trial as a core :class:`ReachProblem` (angles, hand path in the model frame)."""
    return ReachProblem(
        trial_linkage(item),
        convert.load_array(item, "theta"),
        convert.load_array(item, "hand"),
        name=item.name,
    )


def find_trial(scene, name: str | None = None):
    """The named stored trial, else the most recently imported one."""
    trials = scene.ergoreach.trials
    if not len(trials):
        raise ErgoReachError(
            "no trial has been imported yet: import one first (File > Import > Marker Trial)"
        )
    if name:
        if name not in trials:
            raise ErgoReachError(
                f"no trial named {name!r}; trials: {', '.join(t.name for t in trials)}"
            )
        return trials[name]
    idx = scene.ergoreach.active_trial
    return trials[idx] if 0 <= idx < len(trials) else trials[len(trials) - 1]


def import_trial(
    context,
    filepath: str,
    *,
    markers: str = "auto",
    mapping: str = "",
    side: str = "right",
    segment: int = 0,
    filter_hz: float = 6.0,
    max_gap: int = 10,
    cut: bool = False,
    vertical: str = "auto",
    adjust_scene: bool = False,
    mannequin: str | None = None,
    note_move: bool = True,
):
    """Import a marker trial: landmark empties, the stored trial, the measured action on the
    mannequin (a new one with the trial's link lengths if none is active), placed at the
    trial's pelvis. Returns ``(trial item, warnings)``; among them, with ``note_move``, that an
    existing mannequin was moved (not for the later files of one import: the first made it)."""
    scene = context.scene
    path = Path(bpy.path.abspath(filepath))
    raw = read_trial(path)
    # The scene's rate is changed only once the import has worked (a refused file changes nothing).
    fps = max(1, int(round(raw.rate)))
    rate = float(fps) if adjust_scene else scene_rate(scene)
    opts = TrialOptions(
        preset=markers,
        mapping=mapping or None,
        side=side,
        vertical=vertical,
        max_gap=max_gap,
        cut=cut,
        filter_hz=filter_hz if filter_hz > 0 else None,
        rate=rate,
        segment=segment or None,
    )
    prepared = prepare_trial(raw, opts)
    reach = prepared.reach
    target = active_mannequin(context, mannequin)
    created: list = []
    placed = None  # an existing mannequin's place before the import moves it (put back on failure)
    try:
        # unique among the objects and the stored trials (whose empties may have been deleted)
        name = _unique(set(bpy.data.objects.keys()) | set(scene.ergoreach.trials.keys()), path.stem)
        W = convert.up_to_z(prepared.landmarks.vertical)
        start = scene.frame_start
        hand = trial_hand(prepared.landmarks.side)
        if hand == "LEFT" and target is not None:
            convert.require_mirrored_left(target)
        bf = reach.base_frame
        root = _landmark_empties(context, name, prepared, W, start, created, hand)
        if target is None:
            target = _mannequin_for(context, reach.linkage, f"{name} mannequin", created)
        unit = convert.metres_per_unit(scene)
        if placed is None and target is not None and target not in created:
            placed = (target, target.matrix_basis.copy(), target.matrix_world.copy(),
                      convert.shown_action(target))  # fmt: skip
        convert.place_mannequin(target, convert.model_frame_world(bf.rotation, bf.origin, W, unit))
        convert.ensure_degree_properties(target)
        measured = convert.write_action(
            target,
            f"{name} measured",
            start,
            arm_channels(target, reach.theta, hand)
            + convert.degree_channels(reach.theta, "measured"),
        )
        measured[convert.HAND_KEY] = hand
        created.append(measured)
        item = _store_trial(scene, name, path, raw.rate, rate, start, prepared, segment)
        item.mannequin, item.markers, item.measured_action = target, root, measured
        if adjust_scene:
            scene.render.fps, scene.render.fps_base = fps, 1.0
            scene.frame_end = start + len(reach.theta) - 1
        # Last, once nothing can fail any more: the mannequin's limits and the assessment.
        assess_action(context, target, measured)
        released = convert.release_limits_for(
            target, reach.theta, f"the measured motion of {name}", hand
        )
        warnings = list(prepared.warnings) + ([released] if released else [])
        moved = _moved_note(target, placed, unit) if note_move else None
        if moved:
            warnings.append(moved)
        item.warnings = "\n".join(warnings)
        return item, warnings
    except Exception:
        rig.remove_blocks(created)
        if placed is not None:
            placed[0].matrix_basis = placed[1]  # its own values back (not through constraints)
            convert.show_again(placed[0], placed[3])  # and the action it showed
        raise


def _moved_note(obj, placed, unit: float) -> str | None:
    """What importing onto an existing mannequin did to its place, if it moved it (by more than
    1 mm or 0.1 deg): its reaches baked where it stood no longer meet their targets."""
    if placed is None:
        return None
    before = placed[2]
    after = obj.matrix_world
    shift = (after.translation - before.translation).length * unit
    turn = math.degrees(before.to_quaternion().rotation_difference(after.to_quaternion()).angle)
    if shift <= 1e-3 and turn <= 0.1:
        return None
    return (
        f"{obj.name} was moved {shift:.2f} m and turned {turn:.0f} deg from where it stood, to "
        "the trial's pelvis: reaches baked where it stood no longer meet their targets; to keep "
        "it there, import with no mannequin active (a new one is added)"
    )


def trial_hand(side: str) -> str:
    """The mannequin's hand that shows a trial of arm ``side`` (``'left'``: the left chain,
    moving as the mirrored model the trial was read into)."""
    return "LEFT" if side == "left" else "RIGHT"


#: Time (s) the other arm takes to settle from where it was onto the thigh when a bake starts.
SETTLE_S = 0.5


def arm_channels(obj, theta, hand: str, rate: float | None = None):
    """Channels animating ``hand``'s seven angles (T, 7) (its model's signs) and the other arm
    resting with its fingertips on the thigh while the torso moves. With ``rate`` (a bake), the
    other arm starts from its current pose and settles onto the thigh in :data:`SETTLE_S`."""
    from ..core.paths import minimum_jerk_profile

    if hand == "LEFT":
        convert.require_mirrored_left(obj)
    other = convert.other_hand(hand)
    if other == "LEFT" and not convert.has_mirrored_left(obj):  # an older rig: its left arm
        return convert.angle_channels(theta, hand)  # stays as it was built
    k = convert.body_scale(obj)
    rest = rig.rest_angles(
        mannequin_linkage(obj),
        obj.ergoreach.stature * k,
        obj.ergoreach.seat_height * k,
        convert.torso_for(other, theta, hand),
        convert.mannequin_rom(obj, other),
    )
    if rate is not None:
        now = convert.get_angles(obj, other)
        n = min(len(rest), max(2, int(round(SETTLE_S * rate)) + 1))
        s = np.ones(len(rest))
        s[:n] = minimum_jerk_profile(n)
        rest[:, 2:] = now[2:] + s[:, None] * (rest[:, 2:] - now[2:])
    convert.ensure_hand_property(obj)
    return (
        convert.angle_channels(theta, hand)
        + convert.angle_channels(rest, other, arm_only=True)
        + convert.hand_channel(hand, len(theta))
    )


def _landmark_empties(context, name: str, prepared, W, start: int, created: list, hand: str):
    """An empty per landmark, animated along its measured path, under one root empty, in the
    active collection; every new block goes into ``created``. Returns the root. A left-arm
    trial's landmarks were mirrored onto the right-arm model: they are shown where they were
    measured (mirrored back through the pelvis' sagittal plane), on the left."""
    unit = convert.metres_per_unit(context.scene)
    bf = prepared.reach.base_frame
    back = bf.rotation.T @ convert.MIRROR @ bf.rotation  # lab reflection x0 -> -x0 at the pelvis
    collection = context.collection or context.scene.collection  # the active collection
    root = bpy.data.objects.new(name, None)
    created.append(root)
    root.empty_display_type = "ARROWS"
    root.empty_display_size = 0.1
    collection.objects.link(root)
    for lm in LANDMARKS:
        empty = bpy.data.objects.new(f"{name} {lm}", None)
        created.append(empty)
        empty.empty_display_type = "SPHERE"
        empty.empty_display_size = 0.015
        collection.objects.link(empty)
        empty.parent = root
        lab = prepared.positions[lm]
        if hand == "LEFT":
            lab = (lab - bf.origin) @ back.T + bf.origin
        world = lab @ W.T / unit  # metres to scene units
        created.append(
            convert.write_action(empty, f"{name} {lm}", start, convert.location_channels(world))
        )
    return root


def _mannequin_for(context, L: Linkage, name: str, created: list):
    """A new mannequin with a trial's link lengths (its stature from the arm, by Drillis &
    Contini's proportions)."""
    stature = (L.l3 + L.l4) / (0.186 + 0.146)
    obj = rig.build_mannequin(
        context, L, stature, "MALE", 0.45, name=_unique(bpy.data.objects, name)
    )
    created.extend(rig.mannequin_blocks(obj))
    return obj


def _store_trial(
    scene, name: str, path: Path, file_rate: float, rate: float, start: int, prepared, segment: int
):
    """The scene's record of an imported trial (its arrays, where it came from), made active."""
    reach = prepared.reach
    item = scene.ergoreach.trials.add()
    item.name = name
    item.filepath = str(path)
    item.file_rate, item.rate, item.frames, item.start_frame = (
        file_rate,
        rate,
        len(reach.theta),
        start,
    )
    item.preset, item.side, item.segment = (
        prepared.landmarks.preset,
        prepared.landmarks.side,
        segment,
    )
    item.landmarks = "\n".join(f"{k} <- {v}" for k, v in prepared.landmarks.sources.items())
    item.segments = "\n".join(s.describe() for s in prepared.segments)
    item.warnings = "\n".join(prepared.warnings)
    L = reach.linkage
    convert.store_array(item, "linkage", [L.l1, L.l2, L.l3, L.l4, L.alpha])
    convert.store_array(item, "theta", reach.theta)
    convert.store_array(item, "hand", reach.hand_path)
    scene.ergoreach.active_trial = len(scene.ergoreach.trials) - 1
    return item


# --- fitting -------------------------------------------------------------------------------------


def run_fit(
    problem: ReachProblem,
    *,
    scenario: str = "4",
    criterion: str = "ALL",
    method: str = "fast",
    seed: int = 0,
    starts: int = 3,
    search: str = "auto",
    callback=None,
):
    """Fit in core (:func:`core.fit.fit_trial`): ``criterion='ALL'`` is the paper's
    cross-examination; ``callback(fraction, best_value) -> bool`` reports progress and stops.
    Returns ``(FitResult, 3x3 table or None)``. Safe off the main thread: no Blender data."""
    from ..core.fit import fit_trial

    fast = {"starts": starts, "search": search} if method == "fast" else {}
    return fit_trial(problem, criterion, scenario, method, progress=callback, rng=seed, **fast)


def store_fit(context, item, result, table, *, write_prediction: bool = True):
    """Keep a fit on the trial and write the open-loop prediction as ``<trial> predicted``.

    A fit that cannot be stored (its mannequin is gone) changes nothing on the trial."""
    obj = item.mannequin
    if write_prediction and (obj is None or not obj.ergoreach.is_mannequin):
        raise ErgoReachError(f"trial {item.name}: its mannequin is gone; import the trial again")
    require_trial_rig(item)
    item.fitted = True
    item.fit_method, item.fit_criterion = result.method, result.criterion
    item.fit_seed = int(result.seed or 0)
    item.fit_exit = result.exit_reason
    item.fit_notes = "\n".join(result.notes)
    item.weights = convert.weights_to_blender(result.weights)
    item.segment_percent = [float(v) if math.isfinite(v) else 0.0 for v in result.segment_percent]
    item.c1, item.c2, item.c3 = result.criteria["C1"], result.criteria["C2"], result.criteria["C3"]
    item.cross_table = [
        float(v) for v in (table.ravel() if table is not None else np.full(9, np.nan))
    ]
    if not write_prediction:
        return None
    problem = trial_problem(item)
    theta = problem.predict_open_loop(result.weights)
    previous = item.predicted_action
    if previous is not None:
        previous.use_fake_user = True  # a new fit never overwrites the old one's keys
    measured = problem.theta
    convert.ensure_degree_properties(obj)
    # Both motions in degrees in both actions: whichever the mannequin shows, the Graph Editor
    # can overlay measured and predicted.
    hand = trial_hand(item.side)
    action = convert.write_action(
        obj,
        f"{item.name} predicted",
        item.start_frame,
        arm_channels(obj, theta, hand)
        + convert.degree_channels(theta, "predicted")
        + convert.degree_channels(measured, "measured"),
    )
    action[convert.HAND_KEY] = hand
    if item.measured_action is not None:
        convert.write_action(
            obj,
            item.measured_action.name,
            item.start_frame,
            convert.degree_channels(theta, "predicted"),
            replace=item.measured_action,
        )
        convert.assign_action(obj, action)
    item.predicted_action = action
    released = convert.release_limits_for(obj, theta, f"the prediction of {item.name}", hand)
    assess_action(context, obj, action)
    if released:
        item.fit_notes = "\n".join(filter(None, [item.fit_notes, released]))
    return action


def require_trial_rig(item) -> None:
    """The trial's mannequin, if it has one, has every bone a fit's prediction is keyed on."""
    obj = item.mannequin
    if obj is not None and obj.ergoreach.is_mannequin:
        convert.require_bones(obj)


def fit_trial(context, trial: str | None = None, **options):
    """Fit a stored trial (default: the most recent) synchronously and store the result."""
    item = find_trial(context.scene, trial)
    require_trial_rig(item)  # before the fit, not after it
    result, table = run_fit(trial_problem(item), **options)
    store_fit(context, item, result, table)
    return item, result


# --- baking reaches --------------------------------------------------------------------------------

SOURCES = ("TARGET", "OBJECT_PATH", "CURVE", "TRIAL", "POSE")
#: Time (s) the hand takes to reach the start of an object's path or a curve when it is not there.
APPROACH_S = 0.5


def mannequin_linkage(obj) -> Linkage:
    """The body of mannequin ``obj`` in metres: its link lengths times its body scale (1 as
    added; a mannequin scaled 0.8 in the scene reaches with an arm 0.8 times as long)."""
    p = obj.ergoreach
    k = convert.body_scale(obj)
    return Linkage(p.l1 * k, p.l2 * k, p.l3 * k, p.l4 * k, p.alpha)


def chaos_caveat(scene, trial: str | None = None) -> str | None:
    """What to know before saving the weights of fitted ``trial`` (default: the most recent)
    as a strategy: its fit's criterion was chaotic (``core.fit.CHAOS_NOTE``), so the weights
    predict no other reach; None otherwise."""
    from ..core.fit import CHAOS_NOTE

    if CHAOS_NOTE not in find_trial(scene, trial).fit_notes:
        return None
    return (f"{CHAOS_NOTE} (see the trial's notes): these weights will not predict other "
            "reaches; fit a shorter segment of the trial")  # fmt: skip


def resolve_weights(
    scene,
    weights: str = "PRESET",
    preset: str = "AP",
    trial: str | None = None,
    custom=None,
    strategy: str = "",
) -> tuple[np.ndarray, str]:
    """Per-angle weights (7,) and a description: a strategy preset, a fitted trial, a saved
    strategy, or typed in."""
    from ..core.predict import expand_weights
    from ..core.strategies import preset as get_preset

    if weights == "PRESET":
        s = get_preset(preset)
        return s.weights, s.source
    if weights == "TRIAL":
        item = find_trial(scene, trial)
        if not item.fitted:
            raise ErgoReachError(
                f"trial {item.name} has not been fitted yet: run Fit Weights first"
            )
        return convert.weights_from_blender(item.weights), f"fitted to {item.name}"
    if weights == "SAVED":
        s = saved_strategy(strategy)
        return s.weights, f"saved strategy {s.name}"
    if weights == "CUSTOM":
        if custom is None:
            raise ErgoReachError("custom weights need 4 segment or 7 per-angle values")
        try:
            return expand_weights(custom), "typed in"
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ErgoReachError):
                raise
            raise ErgoReachError(
                f"custom weights {shown(custom)}: give 4 segment or 7 per-angle positive numbers"
            ) from None
    if weights in REACH_DEPENDENT:
        raise ErgoReachError(f"weights {weights!r} depend on the reach: give its start and target")
    raise ErgoReachError(f"weights {weights!r}: use PRESET, TRIAL, SAVED, CUSTOM, AUTO or MODEL")


#: Weight choices that depend on where the reach goes.
REACH_DEPENDENT = ("AUTO", "MODEL")


def reach_weights(weights: str, linkage, theta0, path, body=None) -> tuple[np.ndarray, str]:
    """Per-angle weights (7,) for ``AUTO`` (the movement type's preset) or ``MODEL`` (the saved
    strategy model), from the reach's start posture and its path's end (model frame).
    ``linkage`` ends at the grip point that follows ``path``; ``body`` (its wrist's linkage)
    is the one the model's features are read in (``core.strategy_model.strategy_for_reach``)."""
    from ..core.strategy_model import path_target, strategy_for_reach

    _, target = path_target(linkage, theta0, path)
    model = strategy_model() if weights == "MODEL" else None
    s = strategy_for_reach(weights, linkage, theta0, target, model, body)
    shares = ", ".join(f"{v:.0f}" for v in s.segment_percent)
    return s.weights, f"{s.source or s.name} (segment shares {shares} %)"


def _object_world_path(scene, obj, frame_start: int, frame_end: int) -> np.ndarray:
    if frame_end <= frame_start:
        raise ErgoReachError(
            f"frame range {span(frame_start, frame_end)} is empty: the end must follow the start"
        )
    from ..core.cleaning import runs_of_true

    keep = scene.frame_current
    pts, flat = [], []
    try:
        for f in range(frame_start, frame_end + 1):
            scene.frame_set(f)
            pts.append(np.array(obj.matrix_world.translation, dtype=float))
            flat.append(_zero_scaled(obj) is not None)
        if any(flat):  # named at the first such frame
            first, n = runs_of_true(np.array(flat))[0]
            scene.frame_set(frame_start + first)
            a, b = frame_start + first, frame_start + first + n - 1
            when = f"frame{'' if n == 1 else 's'} {span(a, b)}"
            _require_unscaled("animated object", obj, frames=f" in {when}")
    finally:
        scene.frame_set(keep)
    return np.array(pts)


#: What gives a curve a body around its spline, and the values that give it none: a reach
#: follows the spline itself, not the vertices of its tube or ribbon.
_CURVE_BODY = {"bevel_depth": 0.0, "extrude": 0.0, "bevel_object": None}


def _curve_world_points(context, obj) -> np.ndarray:
    """The world points (N, 3) of the curve's one spline, as evaluated (its modifiers too)
    without its bevel or extrusion; a cyclic spline ends where it began."""
    _require_unscaled("curve", obj, own=True)
    data = obj.data
    if obj.mode == "EDIT":  # its splines are as last left Object Mode
        raise ErgoReachError(f"curve {obj.name!r} is in Edit Mode: leave it (Tab) before baking")
    splines = list(data.splines)
    if not splines:
        raise ErgoReachError(f"curve {obj.name!r} has no spline to follow: draw one")
    if len(splines) != 1:
        sizes = [len(sp.bezier_points) if sp.type == "BEZIER" else len(sp.points) for sp in splines]
        raise ErgoReachError(
            f"curve {obj.name!r} has {len(splines)} splines (of {', '.join(map(str, sizes))} "
            "points): a reach follows one; delete the others, or separate them into curves of "
            "their own (Edit Mode > Separate)"
        )
    body = {k: getattr(data, k) for k, v in _CURVE_BODY.items() if getattr(data, k) != v}
    if body and data.library is not None:  # linked data cannot be changed, even for a moment
        raise ErgoReachError(
            f"curve {obj.name!r} is linked from {data.library.filepath} and has a bevel or an "
            "extrusion, which the bake turns off to follow its spline: make it local first "
            "(Object > Relations > Make Local)"
        )
    try:
        for k in body:
            setattr(data, k, _CURVE_BODY[k])
        dg = context.evaluated_depsgraph_get()
        if body:
            dg.update()
        ev = obj.evaluated_get(dg)
        mesh = ev.to_mesh()
        try:
            co = np.empty(3 * len(mesh.vertices), dtype=np.float64)
            mesh.vertices.foreach_get("co", co)
        finally:
            ev.to_mesh_clear()
    finally:
        for k, v in body.items():
            setattr(data, k, v)
        if body:
            context.evaluated_depsgraph_get().update()
    if len(co) < 6:
        raise ErgoReachError(f"curve {obj.name} has fewer than 2 points to follow")
    local = co.reshape(-1, 3)
    bad = np.flatnonzero(~np.all(np.isfinite(local), axis=1))
    if len(bad):  # else the whole path, resampled along its length, turns NaN from frame 0
        raise ErgoReachError(
            f"curve {obj.name!r} has a point that is not a number (point {bad[0] + 1} of the "
            f"{len(local)} it is evaluated to): move that point"
        )
    if splines[0].use_cyclic_u:
        local = np.vstack([local, local[:1]])
    m = np.array(obj.matrix_world)
    return local @ m[:3, :3].T + m[:3, 3]


#: A scale below this (any axis of a world matrix) collapses what it carries.
ZERO_SCALE = 1e-6


def _singular(matrix) -> bool:
    return bool(np.linalg.svd(np.array(matrix)[:3, :3], compute_uv=False).min() < ZERO_SCALE)


def _zero_scaled(obj, own: bool = False):
    """The object up ``obj``'s parent chain whose zero scale collapses ``obj``'s offset from its
    parent, or None: ``obj`` then stands at that parent's origin (on its plane or line where
    only some axes are zero), wherever its own location puts it, and is drawn flat or not at
    all. With ``own`` (a curve, whose points its own scale carries), ``obj``'s own world scale
    counts too. The highest object whose world matrix is singular is the one scaled to zero."""
    if own and _singular(obj.matrix_world):
        flat = obj
    else:
        flat = obj.parent
        if flat is None:
            return None
        offset = np.array(obj.matrix_parent_inverse @ obj.matrix_basis)[:3, 3]
        _, s, vh = np.linalg.svd(np.array(flat.matrix_world)[:3, :3])
        if np.linalg.norm(vh[s < ZERO_SCALE] @ offset) < 1e-4:  # nothing of the offset is lost
            return None
    while flat.parent is not None and _singular(flat.parent.matrix_world):
        flat = flat.parent
    return flat


def _require_unscaled(kind: str, obj, own: bool = False, frames: str = "") -> None:
    """An error when :func:`_zero_scaled` finds the object scaled to zero that carries ``obj``
    (``kind`` names it, ``frames`` says when)."""
    flat = _zero_scaled(obj, own)
    if flat is None:
        return
    what = "points put" if own else "location puts"
    carried = "them" if own else f"{obj.name!r}'s offset from its parent"
    fix = "" if flat is obj else f", or clear {obj.name!r}'s parent"
    raise ErgoReachError(
        f"{kind} {obj.name!r} is not where its {what} it{frames}: {flat.name!r} is scaled to zero "
        f"(scale {tuple(round(float(v), 3) for v in flat.scale)}), which collapses {carried}; "
        f"give {flat.name!r} a scale other than 0{fix}"
    )


def _require_evaluated(context, kind: str, obj) -> None:
    """Refuse an object the view layer does not evaluate: its place (``matrix_world``) is the
    one it had when it last was, not where its location, parent and animation put it now."""
    if obj.evaluated_get(context.evaluated_depsgraph_get()).is_evaluated:
        return
    layer = context.view_layer
    if obj.name not in layer.objects:
        why = (f"its collection is excluded from the view layer {layer.name!r}; include it (the "
               "checkbox beside it in the Outliner)")  # fmt: skip
    elif obj.hide_viewport:
        why = "it is disabled in viewports; enable it (Object Properties > Visibility)"
    else:
        why = ("a collection it is in is disabled in viewports; enable that collection (its "
               "monitor icon in the Outliner)")  # fmt: skip
    raise ErgoReachError(
        f"{kind} {obj.name!r} is not evaluated, so where it stands is out of date: {why}"
    )


def _path_frames(scene, opts) -> tuple[int, int]:
    """The first and last frame of the animated object's path an Object Path bake follows."""
    fs = scene.frame_start if opts.path_frame_start is None else opts.path_frame_start
    fe = scene.frame_end if opts.path_frame_end is None else opts.path_frame_end
    return fs, fe


def _in_step_start(context, obj, opts: BakeOptions, L, rate: float) -> tuple[int, bool]:
    """The frame an Object Path bake starts at when none is given, and whether its path then
    takes the approach whatever the pose there: the path's first frame when the grip point is
    at the object there (no approach); else the approach's length before it, so that the grip
    point is with the object from the path's first frame on (from wherever the hand is at that
    earlier frame: a move of zero length holds it)."""
    fs, _ = _path_frames(context.scene, opts)
    context.scene.frame_set(fs)
    _, path, _ = _reach_path(context, obj, opts, L, rate)
    lead = len(path) - _object_frames(context.scene, opts)
    return (fs, False) if lead == 0 else (fs - lead, True)


def _object_frames(scene, opts) -> int:
    fs, fe = _path_frames(scene, opts)
    return fe - fs + 1


def _out_of_step(scene, opts: BakeOptions, start: int, frames: int) -> list[str]:
    """A line when an Object Path bake's grip point is not with the object in the object's own
    frames (a Start Frame given that leaves no time, or too much, for the approach)."""
    if opts.source != "OBJECT_PATH":
        return []
    fs, fe = _path_frames(scene, opts)
    lag = start + frames - _object_frames(scene, opts) - fs
    if lag == 0:
        return []
    when = f"{abs(lag)} frame{'s' if abs(lag) != 1 else ''} {'after' if lag > 0 else 'before'}"
    return [
        f"the grip point follows {opts.target!r} {when} it (the object's frames {span(fs, fe)} "
        f"are the reach's {span(fs + lag, fe + lag)}): set Start Frame to {start - lag}, or leave it "
        "unset, to keep with it"
    ]


def _with_approach(
    hand: np.ndarray, path: np.ndarray, rate: float, always: bool = False
) -> np.ndarray:
    """Prefix a minimum-jerk move from the hand to the path's start when it is elsewhere (or
    ``always``: a hold where it is there)."""
    from ..core.paths import minimum_jerk_path

    if not always and np.linalg.norm(path[0] - hand) < 0.005:
        return path
    lead = minimum_jerk_path(hand, path[0], APPROACH_S, rate)
    return np.vstack([lead[:-1], path])


@dataclass(frozen=True)
class BakeOptions:
    """What a bake does (see :func:`bake_reach`); every field has the operator's default."""

    source: str = "TARGET"
    target: str = ""
    duration: float = 1.0
    frame_start: int | None = None
    path_frame_start: int | None = None
    path_frame_end: int | None = None
    #: source 'POSE': the frame whose pose every angle moves to (None: the scene's first)
    pose_frame: int | None = None
    weights: str = "PRESET"
    preset: str = "AP"
    trial: str | None = None
    custom: object = None
    strategy: str = ""
    closed_loop: bool = True
    replace: bool = False
    allow_clamp: bool = False
    grip: str = "PALM"
    use_limits: bool = True
    hand: str = "RIGHT"
    gaze: bool = True
    check_scene: bool = True
    #: test the arms against their own body (None: when the scene is checked)
    check_body: bool | None = None
    #: m: a target's path bowed by this much at its middle (0: straight), toward
    #: ``bow_toward`` (a key of :data:`BOW_DIRECTIONS`)
    bow: float = 0.0
    bow_toward: str = "FORWARD_UP"
    #: a straight path to a target that takes the reaching arm through its own body is bowed
    #: around it (:data:`AVOID_BOWS`, :data:`BOW_DIRECTIONS`)
    avoid_body: bool = True
    #: and one that takes only the reaching arm through a scene object on the way, out of it
    #: again before the end, around that (:func:`_around_the_scene`)
    avoid_scene: bool = True

    @classmethod
    def of(cls, options: BakeOptions | None = None, **fields) -> BakeOptions:
        allowed = {f.name for f in dataclass_fields(cls)}
        unknown = sorted(set(fields) - allowed)
        if unknown:
            raise ErgoReachError(
                f"bake option(s) {', '.join(unknown)} unknown; use {', '.join(sorted(allowed))}"
            )
        return dataclass_replace(options or cls(), **fields)


def _hand_path(
    context,
    obj,
    opts: BakeOptions,
    hand: np.ndarray,
    rate: float,
    side: str = "RIGHT",
    approach: bool = False,
) -> np.ndarray:
    """The hand path (T, 3) in the model frame that the bake follows, from its source, for
    the ``side`` hand (which way a target's bowed path goes outward); ``approach``: an
    object's path starts with the approach even where the hand is at its start."""
    from ..core.paths import frame_count, minimum_jerk_path, resample_by_arclength, resample_path

    scene = context.scene
    if opts.source == "TRIAL":
        item = find_trial(scene, opts.trial)
        recorded = convert.load_array(item, "hand")
        if item.rate > 0 and abs(item.rate - rate) > 1e-6 * rate:  # the scene's rate changed
            times = np.arange(len(recorded)) / item.rate
            last = recorded[-1]
            _, recorded = resample_path(times, recorded, rate)
            if np.linalg.norm(recorded[-1] - last) > 1e-9:  # the end between two new frames
                recorded = np.vstack([recorded, last])
        return recorded
    kind = {"TARGET": "target object", "OBJECT_PATH": "animated object", "CURVE": "curve"}
    t = bpy.data.objects.get(opts.target) if opts.target else None
    if t is None:
        raise ErgoReachError(
            f"{kind[opts.source]} {opts.target!r} not found; objects: "
            + ", ".join(o.name for o in bpy.data.objects)
        )
    if t == obj:
        raise ErgoReachError(
            f"{kind[opts.source]} {t.name!r} is the mannequin itself: give the object to reach for"
        )
    if t.name not in scene.objects:
        raise ErgoReachError(
            f"{kind[opts.source]} {t.name!r} is not in the scene {scene.name!r} (its place there "
            "is undefined): link it into the scene or pick one that is"
        )
    _require_evaluated(context, kind[opts.source], t)
    if opts.source == "TARGET":
        _require_unscaled("target object", t)
        where = np.array(t.matrix_world.translation)
        if not np.all(np.isfinite(where)) or np.max(np.abs(where)) > 1e6:
            raise ErgoReachError(
                f"target object {t.name!r} stands at {tuple(round(float(v), 3) for v in where)}: "
                "not a place to reach (move it near the mannequin)"
            )
        goal = convert.world_to_model(obj, where)
        toward = BOW_DIRECTIONS[opts.bow_toward] * (1.0 if side == "RIGHT" else MIRROR_X)
        return minimum_jerk_path(hand, goal, opts.duration, rate, opts.bow * toward)
    if opts.source == "OBJECT_PATH":
        fs, fe = _path_frames(scene, opts)
        world = _object_world_path(scene, t, fs, fe)
        return _with_approach(hand, convert.world_to_model(obj, world), rate, approach)
    if t.type != "CURVE":
        raise ErgoReachError(f"{t.name} is a {t.type.lower()}, not a curve")
    pts = convert.world_to_model(obj, _curve_world_points(context, t))
    return _with_approach(hand, resample_by_arclength(pts, frame_count(opts.duration, rate)), rate)


def bake_reach(context, mannequin: str | None = None, options: BakeOptions | None = None, **fields):
    """Bake a predicted reach onto a mannequin (default: the active one). ``options`` (a
    :class:`BakeOptions`) and/or its fields as keywords say what to bake. Returns
    ``(action, Prediction, description)``. The reach starts at ``frame_start`` (default: the
    current frame; along an animated object's path, the frame that puts the grip point at the
    object in the path's first frame) from the pose the mannequin has there.

    ``hand`` ``'RIGHT'``, ``'LEFT'`` or ``'AUTO'`` (the hand on the target's side; a trial's
    own side) reaches; the left arm is the right-arm model mirrored (x -> -x), with the same
    angles and limits, and the Prediction's angles are in that mirrored model's signs. A trial's
    hand path is taken in the reaching arm's own frame (a left hand performs a right-arm trial
    mirrored). The other arm rests with its fingertips on the thigh while the torso moves.
    ``gaze`` turns the neck and head toward the target (a damped look-at within the cervical
    range of motion; not part of the paper's model, it moves no other joint).

    ``check_scene`` tests the baked body against the scene's other visible meshes
    (:func:`clearance.scene_contacts`): a warning names each object it passes through, with
    the body parts and frames, and the action keeps them (:func:`contacts`: object name ->
    frames). The model does not see the scene, so nothing moves around it. It also tests the
    arms against their own body (``check_body``; :func:`own_contacts`); a straight path to a
    target that takes the reaching arm through its own body is bowed around it
    (``avoid_body``, :func:`_around_the_body`; ``bow`` m toward ``bow_toward`` bows it from
    the start), and one that takes only the reaching arm through a scene object on the way is
    bowed around that (``avoid_scene``, :func:`_around_the_scene`).

    ``source='POSE'`` moves every angle of the reaching arm and the torso, and the head, to the
    pose of frame ``pose_frame`` (default the scene's first) along one minimum-jerk profile
    (:func:`core.predict.posture_move`), into the baked action that holds it (``replace``); the
    other arm rests on the thigh as in every bake.

    ``grip`` (``'WRIST'``, ``'PALM'``, ``'FINGERTIPS'``) is the point of the hand that follows the
    path and arrives at the target. With ``use_limits`` every baked posture stays within the
    mannequin's range of motion (a target the limits keep it from is refused, or stopped short
    of with ``allow_clamp``), and the action keys, per angle, where it sits at a limit
    (custom properties ``ergoreach_limit_theta1..7``). ``use_limits=False`` bakes the paper's
    unlimited motion and turns the mannequin's limits off if the motion leaves them, so that
    the rig shows it as baked (the description says so). ``weights`` ``'AUTO'`` and
    ``'MODEL'`` choose the weights from where the reach goes."""
    opts = BakeOptions.of(options, **fields)
    b = _bake_once(context, mannequin, opts)
    through = {part: c for (part, resting), c in (b.own or {}).items() if not resting}
    if opts.source == "TARGET" and not opts.bow:
        if opts.avoid_body and through:
            return _around_the_body(context, opts, b, through)
        passes = _arm_passes(b, _aim(opts)) if opts.avoid_scene else {}
        if passes:
            return _around_the_scene(context, opts, b, passes)
    return b.action, b.pred, b.described


@dataclass
class _Baked:
    """One bake of :func:`_bake_once`: what :func:`bake_reach` returns, and what the checks
    found in its frames (``found``: scene object -> Contact; ``own``: as
    :func:`clearance.scene_contacts`'s; None when a check failed)."""

    action: object
    pred: object
    described: str
    obj: object
    hand: str
    start: int
    size: float
    found: dict | None
    own: dict | None
    released: str


def _bake_once(context, mannequin: str | None, opts: BakeOptions) -> _Baked:
    """The bake of :func:`bake_reach` along the path its options give (never bowed again); a
    bake refused leaves the scene at the frame it was at."""
    keep = context.scene.frame_current
    try:
        return _bake_along(context, mannequin, opts)
    except Exception:
        context.scene.frame_set(keep)
        raise


def _bake_along(context, mannequin: str | None, opts: BakeOptions) -> _Baked:
    from ..core.linkage import grip_linkage
    from ..core.paths import frame_count
    from ..core.predict import posture_move, predict

    scene = context.scene
    obj = require_mannequin(context, mannequin)
    if opts.bow_toward not in BOW_DIRECTIONS:
        raise ErgoReachError(f"bow_toward {opts.bow_toward!r}: use {', '.join(BOW_DIRECTIONS)}")
    if not (math.isfinite(opts.bow) and opts.bow >= 0.0):
        raise ErgoReachError(f"bow {opts.bow!r} m: use 0 (straight) or more")
    if opts.source not in SOURCES:
        raise ErgoReachError(f"source {opts.source!r} is not one of {', '.join(SOURCES)}")
    if opts.hand not in (*ids.HANDS, "AUTO"):
        raise ErgoReachError(f"hand {opts.hand!r}: use RIGHT, LEFT or AUTO")
    editing = [o.name for o in (obj, *obj.children_recursive) if o.mode == "EDIT"]
    if editing:  # its bones or its skin as edited, not as the bake and its checks see them
        raise ErgoReachError(
            f"{', '.join(repr(n) for n in editing)} of {obj.name} is in Edit Mode: leave it "
            "(Tab) before baking"
        )
    rate = scene_rate(scene)
    body = mannequin_linkage(obj)
    L = grip_linkage(body, opts.grip.lower())
    start = scene.frame_current if opts.frame_start is None else int(opts.frame_start)
    approach = False
    if opts.source == "OBJECT_PATH" and opts.frame_start is None:  # with the object in its frames
        start, approach = _in_step_start(context, obj, opts, L, rate)
    if not opts.replace:
        _require_own_motion_kept(obj)
    scene.frame_set(start)
    if opts.use_limits and convert.mannequin_rom(obj) is None:
        raise ErgoReachError(
            f"{obj.name}'s range of motion is off: turn it on in the sidebar (Mannequin > Range "
            "of Motion) or bake without limits"
        )
    gaze_then = None
    if opts.source == "POSE":
        frames = frame_count(opts.duration, rate)
        hand, theta_then, gaze_then, when = _pose_of(context, obj, opts, start, frames)
        scene.frame_set(start)
        theta0 = convert.get_angles(obj, hand)
        gaze_now = convert.get_gaze(obj)
        limits = convert.mannequin_rom(obj, hand) if opts.use_limits else None
        pred = posture_move(L, theta0, theta_then, frames, limits)
        path = pred.target
        seen = path if hand == "RIGHT" else convert.mirror_points(path)
        w, described = np.ones(7), f"the arm, torso and head to their pose of frame {when}"
    else:
        if opts.weights not in REACH_DEPENDENT:
            w, described = resolve_weights(
                scene, opts.weights, opts.preset, opts.trial, opts.custom, opts.strategy
            )
        elif opts.weights == "MODEL":
            strategy_model()  # refuse before any work when there is none
        hand, path, seen = _reach_path(context, obj, opts, L, rate, approach)
        scene.frame_set(start)
        theta0 = convert.get_angles(obj, hand)
        gaze_now = convert.get_gaze(obj)
        if opts.weights in REACH_DEPENDENT:
            w, described = reach_weights(opts.weights, L, theta0, path, body)
        limits = convert.mannequin_rom(obj, hand) if opts.use_limits else None
        pred = predict(
            L,
            theta0,
            path,
            w,
            closed_loop=opts.closed_loop,
            on_unreachable="clamp" if opts.allow_clamp else "raise",
            limits=limits,
        )
    check_frames(start, len(pred.theta))
    target = bpy.data.objects.get(opts.target) if opts.source == "TARGET" else None
    moving = _moving_lines(scene, obj, start, pred, target) + _out_of_step(
        scene, opts, start, len(path)
    )
    if approach and start < scene.frame_start:
        moving.append(
            f"the reach starts at frame {start}, before the scene's first ({scene.frame_start}), "
            f"so that the hand is at {opts.target!r} in its path's first frame: the approach is "
            "not played or rendered; start the scene earlier, or follow a later part of the path"
        )
    if moving:
        pred = dataclass_replace(pred, warnings=(*pred.warnings, *moving))
    size = obj.ergoreach.stature * convert.body_scale(obj)  # the body's stature in metres
    intrusion = _intrusion_lines(pred, L, size, hand, start)
    old = obj.animation_data.action if (opts.replace and obj.animation_data) else None
    if old is not None and convert.has_mirrored_left(obj):
        _key_hand_of_older_frames(obj, old)
    channels = arm_channels(obj, pred.theta, hand, rate)  # the other arm settles from here
    if gaze_then is not None:  # the head too, to where it looked then (part of the pose)
        from ..core.paths import minimum_jerk_profile

        s = minimum_jerk_profile(len(pred.theta))[:, None]
        channels += convert.gaze_channels(gaze_now + s * (gaze_then - gaze_now))
    elif opts.gaze:
        from ..core.rest_arm import gaze_angles

        real = convert.torso_for("RIGHT", pred.theta, hand)
        posture = np.column_stack([real, np.zeros((len(real), 5))])
        look = gaze_angles(
            body,
            posture,
            _gaze_points(seen, len(pred.theta), opts, rate),
            rig.NECK * size,
            rig.EYE_ABOVE_HEAD_BASE * size,
            rate,
            start=gaze_now,  # from where the head looked (a bake appended to another's end)
        )
        channels += convert.gaze_channels(look)
    released = ""
    if pred.limit_state is not None:
        convert.ensure_limit_properties(obj)
        channels += convert.limit_channels(pred.limit_state)
    else:
        released = convert.release_limits_for(obj, pred.theta, "the unlimited reach", hand)
        if released:
            described += f"; {released}"
    action = convert.write_action(obj, f"{obj.name} reach", start, channels, replace=old)
    action[convert.HAND_KEY] = hand
    action[convert.BAKE_KEY] = {
        "hand": hand,
        "frame_start": start,
        "frames": len(pred.theta),
        "grip": opts.grip.upper(),
        "weights": convert.weights_to_blender(w),
        "closed_loop": bool(opts.closed_loop),
        "path": [float(v) for v in np.asarray(seen, dtype=float).ravel()],
        "source": opts.source,
    }
    found: dict | None = {}
    own: dict | None = {}
    body_too = opts.check_scene if opts.check_body is None else bool(opts.check_body)
    if opts.check_scene or body_too:
        pred, found, own = _with_contact_warnings(
            context, obj, opts, pred, hand, start, size, body_too
        )
    if own is None or ("torso", False) not in own:  # else the skin's check says it
        pred = dataclass_replace(pred, warnings=tuple(pred.warnings) + intrusion)
    _keep_contacts(action, start, len(pred.theta), found)
    _keep_contacts(action, start, len(pred.theta),
                   None if own is None else {clearance.own_label(k): c for k, c in own.items()},
                   OWN_CONTACTS_KEY)  # fmt: skip
    assess_action(context, obj, action)
    if hand == "LEFT":
        described += "; left hand (the right-arm model mirrored)"
    return _Baked(action, pred, described, obj, hand, start, size, found, own, released)


def _pose_of(context, obj, opts: BakeOptions, start: int, frames: int):
    """``(hand, its 7 angles, the head's (pitch, yaw), frame)`` of the pose a 'POSE' bake of
    ``frames`` frames from ``start`` moves to: the mannequin's at ``opts.pose_frame`` (default
    the scene's first), in the baked reach it was given; the hand ``AUTO`` the one its action
    last baked (else the right). Refused where the move would not return to it or would
    overwrite what is not ours to."""
    scene = context.scene
    when = scene.frame_start if opts.pose_frame is None else int(opts.pose_frame)
    ad = obj.animation_data
    action = ad.action if ad is not None else None
    if action is None:
        raise ErgoReachError(
            f"{obj.name} has no action, so no pose at frame {when} to return to: bake a reach first"
        )
    if convert.BAKE_KEY not in action:
        raise ErgoReachError(
            f"{obj.name}'s action {action.name!r} is no baked reach (a trial's measured motion, or "
            "keys of your own): a move back would overwrite its frames; bake a reach into it first"
        )
    if not opts.replace:
        raise ErgoReachError(
            f"a move back to frame {when}'s pose goes into the action that holds it (a new one "
            "would hold the pose it starts from there): bake it with Replace"
        )
    if start <= when < start + frames:
        raise ErgoReachError(
            f"frame {when} is {'where the move starts' if when == start else 'among the frames it writes'}"
            f" ({span(start, start + frames - 1)}): go to a frame after the pose to return from, "
            "or give another Pose Frame"
        )
    hand = opts.hand
    if hand == "AUTO":
        ad = obj.animation_data
        hand = convert.action_hand(ad.action) if ad is not None and ad.action else "RIGHT"
    if hand == "LEFT":
        convert.require_mirrored_left(obj)
    scene.frame_set(when)
    return hand, convert.get_angles(obj, hand), convert.get_gaze(obj), when


def _require_own_motion_kept(obj) -> None:
    """Refuse a bake into a new action when the mannequin's action moves the mannequin itself:
    the new one would not, and it would stand still from then on (its action kept, unshown)."""
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return
    moving = sorted({fc.data_path for fc in convert.read_fcurves(ad.action, obj)
                     if fc.data_path in clearance.TRANSFORMS and len(fc.keyframe_points) > 1
                     and np.ptp([k.co[1] for k in fc.keyframe_points]) > 1e-9})  # fmt: skip
    if moving:
        raise ErgoReachError(
            f"{obj.name}'s action {ad.action.name!r} moves the mannequin itself (its "
            f"{', '.join(moving)}): a bake into a new action would not, and it would stop moving; "
            "bake with Replace Action (the arms are then keyed into that action), or move the "
            "mannequin by a parent"
        )


#: How far (m) and how much (entries of its rotation) the mannequin may move during a reach
#: before the bake says so.
STILL_M, STILL_ROTATION = 1e-4, 1e-4


def _moving_lines(scene, obj, start: int, pred, target=None) -> list[str]:
    """What a bake says when the mannequin moves in the world during the reach (a keyed
    parent, a rolling chair's Child Of, its own keys): the reach is predicted in its frame at
    ``start``, so the hand ends where that frame has carried the end, not where it was to go;
    and when the ``target`` object (a TARGET bake's) moves: it is reached where it stood at
    ``start``. Every third frame and the last are compared with the first."""
    count = len(pred.theta)
    frames = [*range(start, start + count, 3), start + count - 1]
    scene.frame_set(start)
    first = np.array(obj.matrix_world)
    end = np.asarray(pred.hand[-1], dtype=float)
    went = np.asarray(convert.model_to_world(obj, end), dtype=float)
    aim = None if target is None else np.array(target.matrix_world.translation)
    moving, strayed = False, (0.0, start)
    for f in frames[1:]:
        scene.frame_set(f)
        m = np.array(obj.matrix_world)
        moving = moving or (np.linalg.norm(m[:3, 3] - first[:3, 3]) > STILL_M
                            or np.abs(m[:3, :3] - first[:3, :3]).max() > STILL_ROTATION)  # fmt: skip
        if aim is not None:
            d = float(np.linalg.norm(np.array(target.matrix_world.translation) - aim))
            strayed = max(strayed, (d, f))
    ended = np.asarray(convert.model_to_world(obj, end), dtype=float)
    scene.frame_set(start)
    lines = []
    during = f"frames {span(start, start + count - 1)}"
    if moving:
        miss = float(np.linalg.norm(ended - went)) * convert.metres_per_unit(scene)
        lines.append(
            f"the mannequin moves during the reach ({during}{_what_moves(obj)}): the reach is "
            f"predicted where it sits at frame {start}, so the hand ends {miss * 1000:.0f} mm "
            "from where it was to go; bake where the mannequin stands still to reach it"
        )
    moved_m = strayed[0] * convert.metres_per_unit(scene)
    if target is not None and moved_m > STILL_M:
        lines.append(
            f"target {target.name!r} moves during the reach ({during}; {moved_m * 1000:.0f} mm by "
            f"frame {strayed[1]}): it is reached where it stands at frame {start}; to follow it, "
            "bake with Source: Animated Object (source='OBJECT_PATH')"
        )
    return lines


def _what_moves(obj) -> str:
    """``": its parent 'Seat' is animated"`` for the first of the mannequin and its parents
    that may move it (:func:`clearance.what_moves`), or nothing."""
    found = clearance.what_moves(obj)
    if found is None:
        return ""
    ob, how = found
    return f": {'it' if ob == obj else f'its parent {ob.name!r}'} is {how}"


#: How the line about a bow around the body (:func:`_around_the_body`) begins.
BOWED = "the straight path took"
#: Directions (the reaching arm's model frame: x outward, y forward, z up) in which a target's
#: path may be bowed, in the order a straight path through the body tries them: forward and
#: up keeps a reach across the lap in front of the belly, outward and up takes a reach to the
#: floor round the outside of the thigh.
BOW_DIRECTIONS = {
    "FORWARD_UP": np.array([0.0, 2.0, 1.0]) / math.sqrt(5.0),
    "OUTWARD_UP": np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0),
}
BOW_WORDS = {"FORWARD_UP": "forward and up", "OUTWARD_UP": "outward and up"}
#: How the bow's line says it can be left out.
STRAIGHT = "Bow Around the Body off, --straight or avoid_body=False keeps it straight"
#: The same for the bow around the scene's objects.
STRAIGHT_SCENE = "Bow Around the Scene off, --straight or avoid_scene=False keeps it straight"
#: A right-arm direction mirrored for the left arm.
MIRROR_X = np.array([-1.0, 1.0, 1.0])
#: How far (shares of stature) a straight path that takes the arm through its own body is
#: bowed around it, each share in each direction, one after the other until the arm stays out.
AVOID_BOWS = (0.06, 0.12, 0.18)


def _what_it_took(through: dict, start: int) -> str:
    """``"the straight path took the right forearm through the torso (frames 9-15, up to 5.0
    cm inside it)"``, each part of the body the reaching arm passed through in turn."""
    from ..core.assess import frame_runs

    said = [
        f"the {listed_parts(c)} through the {part} (frames {frame_runs(c.frames, start)}, "
        f"up to {(c.depth_m or 0.0) * 100:.1f} cm inside it)"
        for part, c in through.items()
    ]
    return f"{BOWED} " + " and ".join(said)


def _around_the_body(context, opts: BakeOptions, straight: _Baked, through: dict):
    """The bake again along paths bowed by :data:`AVOID_BOWS` x the body's stature, each share
    toward each of :data:`BOW_DIRECTIONS`, into the same frames of the action just baked
    (``straight``), until the reaching arm stays out of its own body (``through``: part -> the
    straight path's contact) with nothing worse: the body passes through no scene object and
    the resting arm through no part of itself that the straight path did not, and the hand
    stops no farther from the target (a clamped reach). A bow whose check failed, or that is
    refused as out of reach or of the range of motion, is passed over. When none keeps the arm
    out, the one that takes it through fewer of those parts, none deeper (to 5 mm) nor in more
    frames, and through no other (out of the torso first, then the fewest parts; of equals
    the smallest bow); else the straight path again. The first line says what was done; what
    the straight bake said of turning the limits off (the bows' bakes find them off already) is
    said again."""
    from ..core.assess import listed

    search = _BowSearch(context, opts, straight)
    was = _what_it_took(through, straight.start)
    objects = set(straight.found or {})
    resting = {part for part, rest in straight.own or {} if rest}

    fewer = None
    for bow, toward, b in search.each():
        still = {part: c for (part, rest), c in b.own.items() if not rest}
        if not ({p for p, rest in b.own if rest} <= resting and set(b.found) <= objects
                and b.pred.final_error <= straight.pred.final_error + 1e-3):  # fmt: skip
            continue
        if not still:
            return search.kept(b, was, bow, toward, " around it instead", STRAIGHT)
        rank = ("torso" in still, len(still))  # out of the torso first, then the fewest
        better = set(still) < set(through) and _no_deeper(still, through)
        if better and (fewer is None or rank < fewer[0]):
            fewer = (rank, bow, toward, set(still), b)
    if fewer is not None:
        _, bow, toward, still, kept_bake = fewer
        if kept_bake is not search.last:  # later bows were baked over it
            kept_bake = search.bake(bow, toward)
        cleared, left = (listed(sorted(x)) for x in (set(through) - still, still))
        return search.kept(kept_bake, was, bow, toward,
                           f", which keeps it out of the {cleared} but not of the {left}",
                           STRAIGHT)  # fmt: skip
    return search.none(f"{was}; {search.up_to} did not keep it out without passing through "
                       "something else or going deeper, or stopping shorter")  # fmt: skip


class _BowSearch:
    """The bakes of a bow search: the straight bake ``straight`` made again along each bowed
    path in turn (:data:`AVOID_BOWS` x the body's stature, each share toward each of
    :data:`BOW_DIRECTIONS`), into the same frames of the same action."""

    def __init__(self, context, opts: BakeOptions, straight: _Baked) -> None:
        self.context, self.straight = context, straight
        self.again = dataclass_replace(opts, replace=True, frame_start=straight.start,
                                       hand=straight.hand, avoid_body=False,
                                       avoid_scene=False)  # fmt: skip
        #: the bake now in the frames
        self.last = straight
        # what the straight bake said of turning the limits off (the bows' find them off)
        self.note = f"; {straight.released}" if straight.released else ""
        self.up_to = (f"bowing the hand's path up to {AVOID_BOWS[-1] * straight.size:.3f} m "
                      f"{' or '.join(BOW_WORDS.values())}")  # fmt: skip

    def bake(self, bow: float, toward: str) -> _Baked:
        self.context.scene.frame_set(self.straight.start)
        opts = dataclass_replace(self.again, bow=bow, bow_toward=toward)
        self.last = _bake_once(self.context, self.straight.obj.name, opts)
        return self.last

    def each(self):
        """``(bow m, toward, bake)`` for each bow in turn whose bake was checked: one refused
        as out of reach or of the range of motion, or whose check failed, is passed over."""
        for share in AVOID_BOWS:
            for toward in BOW_DIRECTIONS:
                bow = share * self.straight.size
                try:
                    b = self.bake(bow, toward)
                except ErgoReachError:  # out of reach or of the range of motion along this bow
                    continue
                if b.own is not None and b.found is not None:  # else nothing is known
                    yield bow, toward, b

    def kept(self, b: _Baked, was: str, bow: float, toward: str, what: str, straight: str):
        """What :func:`bake_reach` returns for the bake ``b`` bowed ``bow`` m ``toward``: its
        first line says what the straight path did (``was``), what the bow does (``what``,
        from its own separator on) and how to keep it straight (``straight``)."""
        bowed = f"{bow:.3f} m {BOW_WORDS[toward]}"
        line = f"{was}; the hand's path bows {bowed}{what} ({straight})"
        pred = dataclass_replace(b.pred, warnings=(line, *b.pred.warnings))
        return b.action, pred, f"{b.described}{self.note}; the path bowed {bowed}"

    def none(self, line: str):
        """What :func:`bake_reach` returns when no bow is kept: the straight bake (made again
        if a bow's is in the frames), ``line`` first."""
        b = self.last
        if b is not self.straight:
            self.context.scene.frame_set(self.straight.start)
            b = _bake_once(self.context, self.straight.obj.name, self.again)
        return (b.action, dataclass_replace(b.pred, warnings=(line, *b.pred.warnings)),
                b.described + self.note)  # fmt: skip


#: The reaching arm's bones, by hand (what a bow around the scene can move out of the way).
REACHING_ARM = {
    "RIGHT": {ids.UPPER_ARM, ids.FOREARM, ids.HAND},
    "LEFT": {ids.UPPER_ARM_L, ids.FOREARM_L, ids.HAND_L},
}


def _arm_passes(b: _Baked, aim=None) -> dict:
    """The scene objects that only the reaching arm passes through in the bake ``b``: on the
    way, where a bowed path may pass them by. Not one it is in at the first frame (a bow
    starts where the straight path does), nor one it is still in where the hand is no longer
    tested near the path's end (:data:`clearance.TOUCH_SHARE`; the posture there is the
    target's), nor ``aim``'s parents (the panel a button is on, which the hand comes close to
    by design), nor one the torso or head passes through too."""
    arm = REACHING_ARM[b.hand]
    near = _near(b.pred, b.size, -1)
    tested = int(np.argmax(near)) if near.any() else len(near)  # the hand's last tested frame + 1
    parents = set()
    while aim is not None and aim.parent is not None:
        aim = aim.parent
        parents.add(aim.name)
    out = {}
    for name, c in (b.found or {}).items():
        on = np.flatnonzero(c.frames)
        # clear again in a frame where the hand is still tested
        if (c.parts and c.parts <= arm and name not in parents and len(on)
                and on[0] > 0 and on[-1] < tested - 1):  # fmt: skip
            out[name] = c
    return out


def _no_deeper(new: dict, old: dict) -> bool:
    """Each contact in ``new`` no deeper (to 5 mm: the skin's 1.5 cm give, a third) and in no
    more frames than the same one in ``old``."""
    return all((c.depth_m or 0.0) <= (old[k].depth_m or 0.0) + 5e-3
               and np.count_nonzero(c.frames) <= np.count_nonzero(old[k].frames)
               for k, c in new.items())  # fmt: skip


def _around_the_scene(context, opts: BakeOptions, straight: _Baked, passes: dict):
    """The bake again along the bowed paths of :func:`_around_the_body` (the same shares and
    directions, in the same order), into the same frames, until the reaching arm passes
    through none of ``passes`` (object -> the straight path's contact, :func:`_arm_passes`)
    with nothing new or worse: no other scene object, no part of the body the straight path
    did not pass through, none of those deeper (to 5 mm) or in more frames, and the hand no
    farther from the target. The bow is kept only if, with the hand tested in every frame
    (also near the target, where the bake's check spares it), it is in none of ``passes``: a
    bow that only moved the arm's pass to where the hand is spared passes nothing by. A bow
    whose check failed, or that is refused as out of reach or of the range of motion, is
    passed over; when none clears them, the straight path again. The first line says what was
    done. The body's bow comes first: with ``avoid_body``, a path that takes the arm through
    its own body is bowed around that (:func:`_around_the_body`) and no bow around the scene
    is sought."""
    from ..core.assess import frame_runs

    search = _BowSearch(context, opts, straight)
    said = [f"the {listed_parts(c)} through the scene's {name!r} (frames "
            f"{frame_runs(c.frames, straight.start)}{_depth_words(c)})"
            for name, c in passes.items()]  # fmt: skip
    was = f"{BOWED} " + " and ".join(said)
    allowed = {k: c for k, c in (straight.found or {}).items() if k not in passes}
    parts = straight.own or {}
    aim = _aim(opts)
    them = "it" if len(passes) == 1 else "them"
    for bow, toward, b in search.each():
        if not (set(b.found) <= set(allowed) and set(b.own) <= set(parts)
                and _no_deeper(b.found, allowed) and _no_deeper(b.own, parts)
                and b.pred.final_error <= straight.pred.final_error + 1e-3):  # fmt: skip
            continue
        n = len(b.pred.theta)
        try:  # the hand tested in every frame, near the target too
            every = clearance.scene_contacts(context, b.obj, straight.start, n, b.hand,
                                             np.zeros(n, dtype=bool), (aim,))  # fmt: skip
        except Exception:  # the check of every frame failed: nothing is known
            continue
        if not set(every) & set(passes):
            return search.kept(b, was, bow, toward, f" around {them} instead", STRAIGHT_SCENE)
    return search.none(f"{was}; {search.up_to} did not pass {them} by without passing through "
                       "something else or deeper, or stopping shorter")  # fmt: skip


def _aim(opts: BakeOptions):
    """The object a bake reaches for (its target, or the object or curve it follows), which
    the scene check does not test; None for a trial's path."""
    return bpy.data.objects.get(opts.target) if opts.source != "TRIAL" and opts.target else None


def _near(pred, size: float, end: int) -> np.ndarray:
    """Per frame, whether the grip point of ``pred`` lies within :data:`clearance.TOUCH_SHARE`
    of the body's stature ``size`` (m) of its path's end (``end`` -1) or start (0): where the
    scene check spares the reaching hand."""
    reach = clearance.TOUCH_SHARE * size
    return np.linalg.norm(pred.hand - pred.target[end], axis=1) <= reach


def _depth_words(contact) -> str:
    return "" if contact.depth_m is None else f", up to {contact.depth_m * 100:.1f} cm into it"


def listed_parts(contact) -> str:
    """A contact's body parts joined (``"right forearm and right hand"``)."""
    from ..core.assess import listed

    return listed(clearance.part_names(contact))


def _intrusion_lines(pred, linkage, stature: float, hand: str, start: int) -> tuple[str, ...]:
    """A warning when the arm of ``pred`` passes through the torso's core in a body of
    ``stature`` (m) (:func:`core.assess.torso_intrusion`), naming the scene frames: the check
    of the model alone, for a bake whose skin is not checked against itself."""
    from ..core.assess import describe_intrusion, torso_intrusion

    depth = torso_intrusion(linkage, pred.theta, stature)
    return tuple(describe_intrusion(depth, start, hand.lower()))


def _with_contact_warnings(context, obj, opts: BakeOptions, pred, hand, start, size, body):
    """``(pred with a warning per object of the scene the baked body passes through and, with
    ``body``, per part of its own body an arm passes through, the scene's contacts, the
    body's)`` (:func:`clearance.scene_contacts`; no scene object tested without
    ``opts.check_scene``; none of the body's without ``body``; and a line per object the
    reaching hand is in near the target, :func:`clearance.describe_held`); ``(pred with a
    warning, None, None)`` when the check failed."""
    import dataclasses

    aim = _aim(opts)
    touching, leaving = _near(pred, size, -1), _near(pred, size, 0)
    held: dict = {}
    try:
        own: dict | None = {} if body else None
        found = clearance.scene_contacts(context, obj, start, len(pred.theta), hand, touching,
                                         (aim,), leaving, own=own, objects=opts.check_scene,
                                         held=held)  # fmt: skip
    except Exception as err:  # the reach is baked: a failed check must not undo it
        line = f"{CHECK_FAILED} ({type(err).__name__}: {err}); the reach is baked unchecked"
        return dataclasses.replace(pred, warnings=tuple(pred.warnings) + (line,)), None, None
    own = own if own is not None else {}  # the body not checked: nothing found (not failed)
    lines = (clearance.describe(found, start) + clearance.describe_own(own, start)
             + clearance.describe_held(held, start, found))  # fmt: skip
    return dataclasses.replace(pred, warnings=tuple(pred.warnings) + tuple(lines)), found, own


def standing_in(context, mannequin) -> list[str]:
    """A line per scene object the mannequin's skin passes through as it stands now (no frame
    is set, so nothing moved and not keyed goes back; the seat under it aside, as in the bake's
    check), naming the parts: e.g. the default scene's Cube around a mannequin added at the
    origin, which every bake would then report. ``[]`` when there is none or the check cannot
    run."""
    here = context.scene.frame_current
    try:
        found = clearance.scene_contacts(
            context, mannequin, here, 1, "RIGHT", np.zeros(1, bool), still=True
        )
    except Exception:  # a hint, not a check: adding the mannequin must not fail for it
        return []
    from ..core.assess import parts_pass

    return [
        f"{mannequin.name} overlaps {name!r} (its {parts_pass(clearance.part_names(c))} through "
        "it): move or hide one of them, or every reach baked here will report it"
        for name, c in found.items()
    ]


def _keep_contacts(
    action, start: int, count: int, found: dict | None, key: str | None = None
) -> None:
    """The action's contacts (``key``, :data:`CONTACTS_KEY` for the scene's objects or
    :data:`OWN_CONTACTS_KEY` for the body's parts: a list of ``{"name", "frames"}``, as object
    names may be longer than a property's key) with the baked frames ``start`` .. ``start +
    count - 1`` replaced by ``found`` (none when the check was off; None when it failed: the
    frames are then kept as not checked, :data:`UNCHECKED_KEY`): those of the action's other
    frames (earlier reaches appended to) are kept."""
    key = key or CONTACTS_KEY
    baked = range(start, start + count)
    kept = contacts(action, key)
    frames = {name: {f for f in fs if f not in baked} for name, fs in kept.items()}
    for name, c in (found or {}).items():
        frames.setdefault(name, set()).update(int(start + f) for f in np.flatnonzero(c.frames))
    action[key] = [{"name": n, "frames": sorted(fs)} for n, fs in frames.items() if fs]
    # the frames of a check that failed (None), which the panel lists as not checked
    unchecked = {int(f) for f in action.get(UNCHECKED_KEY, []) if int(f) not in baked}
    action[UNCHECKED_KEY] = sorted(unchecked | (set(baked) if found is None else set()))


def contacts(action, key: str | None = None) -> dict[str, list[int]]:
    """The action's contacts: object name -> the frames the body passes through it (``key``
    :data:`OWN_CONTACTS_KEY`: those of :func:`own_contacts`)."""
    stored = action.get(key or CONTACTS_KEY, [])
    return {str(item["name"]): [int(f) for f in item["frames"]] for item in stored}


def own_contacts(action) -> dict[str, list[int]]:
    """The parts of the body an arm of the action passes through (``"torso"``, ``"left thigh
    (resting arm)"``: :func:`clearance.own_label`) -> the frames."""
    return contacts(action, OWN_CONTACTS_KEY)


def contact_runs(action, key: str | None = None) -> dict[str, str]:
    """The action's contacts as frame runs (``{"Desk": "17-26"}``; ``key`` as in
    :func:`contacts`)."""
    return {name: _runs(frames) for name, frames in contacts(action, key).items() if frames}


def unchecked_runs(action) -> str:
    """The frames of the action whose scene check failed, as runs (``""`` for none)."""
    return _runs([int(f) for f in action.get(UNCHECKED_KEY, [])])


def _runs(frames) -> str:
    from ..core.assess import frame_runs

    fs = np.array(sorted(frames), dtype=int)
    if not len(fs):
        return ""
    mask = np.zeros(fs.max() - fs.min() + 1, dtype=bool)
    mask[fs - fs.min()] = True
    return frame_runs(mask, int(fs.min()))


def _key_hand_of_older_frames(obj, action) -> None:
    """An action written without the per-frame reaching hand (older versions, hand-keyed or
    imported ones) gets it over its frames first, from the hand it says it moves: a reach of
    the other hand appended to it must not make its earlier frames read as that hand's."""
    curves = convert.read_fcurves(action, obj)
    if not curves or any(fc.data_path == f'["{convert.REACHING_HAND_KEY}"]' for fc in curves):
        return
    start, end = (int(round(v)) for v in action.frame_range)
    convert.ensure_hand_property(obj)
    convert.write_action(
        obj,
        action.name,
        start,
        convert.hand_channel(convert.action_hand(action), end - start + 1),
        replace=action,
    )


#: How far ahead (s) the eyes look along a path the hand follows (they lead the hand).
GAZE_LEAD_S = 0.3


def _reach_path(context, obj, opts: BakeOptions, L, rate: float, approach: bool = False):
    """``(hand, path in that hand's model, path in the mannequin's model frame)``: the
    reaching hand (``AUTO`` resolved) and the grip point's path (T, 3); ``approach`` as
    :func:`_hand_path`'s."""
    from ..core.kinematics import wrist_position

    def start_of(hand):
        at = wrist_position(L, convert.get_angles(obj, hand))
        return at if hand == "RIGHT" else convert.mirror_points(at)

    hand = opts.hand
    if hand == "AUTO" and not convert.has_mirrored_left(obj):
        hand = "RIGHT"  # an older rig's left arm cannot reach
    if hand == "LEFT":
        convert.require_mirrored_left(obj)
    if opts.source == "TRIAL":
        if hand == "AUTO":
            hand = trial_hand(find_trial(context.scene, opts.trial).side)
        own = _hand_path(context, obj, opts, start_of(hand), rate)  # the arm's own frame
        return hand, own, own if hand == "RIGHT" else convert.mirror_points(own)
    first = "RIGHT" if hand == "AUTO" else hand
    seen = _hand_path(context, obj, opts, start_of(first), rate, first, approach)
    if hand == "AUTO":
        hand = "LEFT" if seen[-1, 0] < 0.0 else "RIGHT"
        if hand == "LEFT":
            seen = _hand_path(context, obj, opts, start_of(hand), rate, hand, approach)
    return hand, (seen if hand == "RIGHT" else convert.mirror_points(seen)), seen


def _gaze_points(seen: np.ndarray, frames: int, opts: BakeOptions, rate: float) -> np.ndarray:
    """What the eyes look at in each frame (T, 3), model frame: the target of a reach to it (or
    a trial path's end) from the first frame; along a path, the point the hand reaches
    :data:`GAZE_LEAD_S` later."""
    pts = np.asarray(seen, dtype=float)
    if opts.source in ("TARGET", "TRIAL"):
        return np.broadcast_to(pts[-1], (frames, 3))
    ahead = np.minimum(np.arange(frames) + int(round(GAZE_LEAD_S * rate)), len(pts) - 1)
    return pts[ahead]


#: Frame numbers are kept as 32-bit floats in keyframes: exact integers up to 2**24.
MAX_FRAME = 2**24


def check_frames(start: int, count: int) -> None:
    """Refuse a reach whose frames would not survive as keyframe numbers."""
    if start < -MAX_FRAME or start + count > MAX_FRAME:
        raise ErgoReachError(
            f"frames {span(start, start + count - 1)} are beyond the +-{MAX_FRAME} that keyframes keep "
            "exactly: start the reach at a smaller frame"
        )


def limit_report(pred, rom, start: int) -> list[str]:
    """The report's lines about angles at their limits, in scene frame numbers."""
    from ..core.rom import describe_limit_spans

    if pred.limit_state is None or rom is None:
        return []
    return describe_limit_spans(pred.limit_state, rom, first_frame=start)


# --- saved strategies -------------------------------------------------------------------------------

STRATEGY_FILE = "strategies.json"


def user_dir():
    """The extension's own user folder (kept across Blender versions), never its install folder."""
    from pathlib import Path as _P

    package = __package__.rsplit(".", 1)[0]
    try:
        return _P(bpy.utils.extension_path_user(package, path="", create=True))
    except ValueError:  # imported as a plain package (development, tests): a config folder
        return _P(bpy.utils.user_resource("CONFIG", path="ergoreach", create=True))


def saved_strategies() -> list:
    """The user's saved strategies. A file that cannot be read is set aside (renamed with the
    time) so that saving works again, and the error says where it went."""
    import time

    from ..core.strategies import load_strategies

    path = user_dir() / STRATEGY_FILE
    if not path.exists():
        return []
    try:
        return load_strategies(path)
    except ErgoReachError as exc:
        aside = path.with_name(
            f"{path.stem}.unreadable-{time.strftime('%Y%m%d-%H%M%S')}{path.suffix}"
        )
        path.replace(aside)
        raise ErgoReachError(
            f"your saved strategies file could not be read ({exc}); it was set aside as {aside} "
            "and you start again with none (fix it and Import Strategies to get them back)"
        ) from None


def save_strategy(*strategies) -> None:
    """Add ``strategies`` to the user's saved ones (replacing those of the same names), with one
    read and one write of the file however many there are."""
    from ..core.strategies import save_strategies

    for s in strategies:
        if not s.name.strip():
            raise ErgoReachError(
                f"a strategy needs a name to be saved and chosen by (got {s.name!r})"
            )
    names = {s.name for s in strategies}
    kept = [s for s in saved_strategies() if s.name not in names]
    latest = {s.name: s for s in strategies}  # the last of a repeated name wins
    save_strategies(user_dir() / STRATEGY_FILE, kept + list(latest.values()))


STRATEGY_MODEL_FILE = "strategy_model.json"


def strategy_model():
    """The strategy model saved in the user folder (``weights='MODEL'``)."""
    from ..core.strategy_model import StrategyModel

    path = user_dir() / STRATEGY_MODEL_FILE
    if not path.exists():
        raise ErgoReachError(
            "no strategy model saved: fit one with 'python -m core validate TRIALS... "
            "--model-out model.json' and load it (Bake Reach panel > Load Strategy Model)"
        )
    return StrategyModel.load(path)


def install_strategy_model(path) -> object:
    """Check the strategy model file at ``path`` and save it beside the strategies (replacing
    the one there). Returns the model."""
    from ..core.strategy_model import StrategyModel

    model = StrategyModel.load(path)
    model.save(user_dir() / STRATEGY_MODEL_FILE)
    return model


def saved_strategy(name: str):
    for s in saved_strategies():
        if s.name == name:
            return s
    names = [s.name for s in saved_strategies()]
    raise ErgoReachError(
        f"no saved strategy {name!r}; saved: {', '.join(names) or 'none (save one first)'}"
    )


# --- assessment ------------------------------------------------------------------------------------

ASSESSMENT_KEY = "ergoreach_assessment"
#: Where a bake keeps the scene's objects its body passes through (see :func:`contacts`).
CONTACTS_KEY = "ergoreach_contacts"
#: Where a bake keeps the parts of its own body an arm passes through (see :func:`own_contacts`).
OWN_CONTACTS_KEY = "ergoreach_own_contacts"
#: How a bake's warning starts when its scene check failed.
CHECK_FAILED = "the scene check failed"
#: The frames of an action whose scene check failed.
UNCHECKED_KEY = "ergoreach_unchecked"


def assess_action(context, obj, action=None):
    """RULA and posture zones for every frame of ``action`` (default: the mannequin's active
    one): keys the grand score and action level on it, stores the summary on the action
    (``action["ergoreach_assessment"]``, with the mannequin in ``["ergoreach_mannequin"]``) and
    returns the core :class:`~core.assess.Assessment`."""
    from ..core.assess import ZONE_JOINTS, assess

    if action is None:
        action = obj.animation_data.action if obj.animation_data else None
    if action is None:
        raise ErgoReachError(f"{obj.name} has no action to assess: bake a reach or import a trial")
    if not convert.keys_angles(action):
        raise ErgoReachError(
            f"action {action.name!r} keys none of a mannequin's angles (the spine, clavicle, "
            "upper arm and forearm bones' rotations): it is not a posture to score; give a "
            "baked reach or a trial's measured or predicted action"
        )
    frames, theta = convert.action_angles(action)
    head = convert.action_gaze(action, frames)  # the gaze's keys score the neck
    result = assess(mannequin_linkage(obj), theta, scene_rate(context.scene), head=head)
    convert.ensure_assessment_properties(obj)
    active = obj.animation_data.action if obj.animation_data else None
    convert.write_action(
        obj,
        action.name,
        int(frames[0]),
        convert.assessment_channels(
            result.rula.grand, result.rula.action_level, result.zones.zone, ZONE_JOINTS
        ),
        replace=action,
    )
    if active != action:  # assessing never changes what the mannequin shows
        if active is not None:
            convert.assign_action(obj, active)
        else:
            obj.animation_data.action = None
    summary = result.summary()
    action[ASSESSMENT_KEY] = {
        "frames": summary["frames"],
        "first_frame": int(frames[0]),
        "rula_max": summary["rula_max"],
        "rula_mean": summary["rula_mean"],
        "action_level_max": summary["action_level_max"],
        "action_level_share": summary["action_level_share"],
        "worst_joint": summary["worst_joint"],
        "worst_zone": summary["worst_zone"],
    }
    action["ergoreach_mannequin"] = obj
    return result


def assessed_actions(obj) -> list:
    """The actions assessed for mannequin ``obj`` (the design-review table's rows)."""
    return [
        a
        for a in bpy.data.actions
        if ASSESSMENT_KEY in a.keys() and a.get("ergoreach_mannequin") == obj
    ]


# --- design check ------------------------------------------------------------------------------

#: The bodies a design check bakes by default: 5th-percentile woman, 50th and 95th man (ANSUR II
#: stature; core.linkage).
DESIGN_CHECK_BODIES = (("FEMALE", 5.0), ("MALE", 50.0), ("MALE", 95.0))


def parse_bodies(text: str) -> tuple[tuple[str, float], ...]:
    """``"F5,M50,M95"`` -> ``(("FEMALE", 5.0), ...)``: a sex letter and a percentile (1-99)."""
    out = []
    for part in (p.strip().upper() for p in str(text).split(",") if p.strip()):
        sex = {"F": "FEMALE", "M": "MALE"}.get(part[:1])
        try:
            pct = float(part[1:])
        except ValueError:
            pct = math.nan
        if sex is None or not (1.0 <= pct <= 99.0):
            raise ErgoReachError(
                f"body {part!r}: give a sex letter and a percentile 1-99, e.g. F5,M50,M95"
            )
        out.append((sex, pct))
    if not out:
        raise ErgoReachError("a design check needs at least one body, e.g. F5,M50,M95")
    return tuple(out)


def design_check(context, target: str, bodies=DESIGN_CHECK_BODIES, *, layout: str = "OVERLAID",
                 spacing: float = 1.0, **bake):  # fmt: skip
    """Bake the same reach to ``target`` for each body (sex, percentile): a mannequin per body,
    seated where the active mannequin sits (or at the 3D cursor) as in one chair, each body's
    back where the active one's is (a larger body's L5/S1 a little farther forward), all at the
    same place
    (``'OVERLAID'``, the check itself) or ``spacing`` metres apart along the seat's x axis
    with a copy of the target each (``'SIDE_BY_SIDE'``, to look at). ``bake`` are Bake Reach
    options (a target out of reach is stopped short of, and said). Returns one row per body:
    ``{"body", "mannequin", "stature_m", "reached", "missing_mm", "rula_max",
    "action_level_max", "worst_joint", "through_torso", "through_body", "collides_with"}``
    (``through_torso``: the bake's warning that the reaching arm passes through the torso, or
    ``""``; ``through_body``: the parts of its own body its arms pass through
    (:func:`own_contacts`), comma-separated, or ``""``, None when not checked or the check
    failed; ``collides_with``: the scene's
    objects the body passes through, comma-separated, or ``""``; see :mod:`.clearance`; None
    for a body moved side by side, away from the furniture, which is not checked against it,
    when the scene is not checked (``check_scene=False``) or when the check failed). On any
    failure every mannequin made is removed."""
    from ..core.assess import INTRUSION, RESTING
    from ..core.linkage import stature_at_percentile
    from ..core.predict import REACH_TOLERANCE_M

    if layout not in ("OVERLAID", "SIDE_BY_SIDE"):
        raise ErgoReachError(f"layout {layout!r}: use OVERLAID or SIDE_BY_SIDE")
    goal = bpy.data.objects.get(target) if target else None
    if goal is None:
        raise ErgoReachError(f"target object {target!r} not found")
    ref = active_mannequin(context, bones=False)  # only its place and size are read
    base = (np.array(ref.matrix_world) if ref is not None
            else np.array(context.scene.cursor.matrix))  # fmt: skip
    scale = 1.0 / convert.metres_per_unit(context.scene)
    if ref is not None:  # the active mannequin's forward (a unit vector) and true stature
        ahead = np.subtract(*convert.model_to_world(ref, [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]))
        forward = ahead / np.linalg.norm(ahead)
        ref_stature = ref.ergoreach.stature * convert.body_scale(ref)
    # the active one's seat as it is in the scene (a mannequin scaled 0.9 sits 0.9 as high)
    seat_height = ref.ergoreach.seat_height * convert.body_scale(ref) if ref is not None else 0.45
    # whether the bodies are checked against themselves (as bake_reach decides it)
    body_on = bake.get("check_body")
    body_on = bake.get("check_scene", True) if body_on is None else bool(body_on)
    created: list = []
    rows = []
    try:
        chosen = parse_bodies(bodies) if isinstance(bodies, str) else tuple(bodies)
        for i, (sex, pct) in enumerate(chosen):  # fmt: skip
            stature = stature_at_percentile(sex, pct)
            shift = base[:3, 0] / np.linalg.norm(base[:3, 0]) * spacing * scale * i
            if layout == "OVERLAID":
                shift = shift * 0.0
            # Seated in the same chair: each body's back where the active mannequin's is (the
            # back lies a share of stature behind L5/S1), not its L5/S1 where the other's is.
            seat = 0.0
            if ref is not None:
                seat = forward * rig.RADIUS[ids.SPINE] * (stature - ref_stature) * scale
            label = f"{sex[0]}{pct:g}"
            obj = rig.build_mannequin(context, Linkage.from_stature(stature, sex), stature, sex,
                                      seat_height,
                                      name=_unique(bpy.data.objects, f"Check {label}"),
                                      location=tuple(base[:3, 3] + seat + shift))  # fmt: skip
            created.extend(rig.mannequin_blocks(obj))
            obj.rotation_euler = _matrix_euler(base)
            aim = goal.name
            if np.any(shift):
                copy = bpy.data.objects.new(_unique(bpy.data.objects, f"{goal.name} {label}"), None)
                created.append(copy)
                (context.collection or context.scene.collection).objects.link(copy)
                copy.location = tuple(np.array(goal.matrix_world.translation) + shift)
                aim = copy.name
            context.view_layer.update()
            # a body moved away from the furniture (side by side) is not checked against it,
            # only against itself
            moved = bool(np.any(shift))
            away = {"check_scene": False, "check_body": body_on}
            action, pred, _ = bake_reach(context, obj.name, source="TARGET", target=aim,
                                         **{"allow_clamp": True, **bake,
                                            **(away if moved else {})})  # fmt: skip
            created.append(action)
            failed = any(CHECK_FAILED in w for w in pred.warnings)
            summary = dict(action.get(ASSESSMENT_KEY, {}))
            rows.append({
                "body": label, "mannequin": obj.name, "stature_m": stature,
                "reached": bool(pred.final_error <= REACH_TOLERANCE_M),
                "missing_mm": float(pred.final_error * 1000.0),
                "rula_max": summary.get("rula_max"),
                "action_level_max": summary.get("action_level_max"),
                "worst_joint": summary.get("worst_joint"),
                "through_torso": next((w for w in pred.warnings if INTRUSION in w and
                                       RESTING not in w and not w.startswith(BOWED)), ""),  # fmt: skip
                "through_body": (None if failed or not body_on
                                 else ", ".join(sorted(own_contacts(action)))),
                "collides_with": (None if moved or failed or not bake.get("check_scene", True)
                                  else ", ".join(sorted(contacts(action)))),
            })  # fmt: skip
    except Exception:
        rig.remove_blocks(created)
        raise
    if ref is not None:
        context.view_layer.objects.active = ref
    return rows


def _matrix_euler(m: np.ndarray):
    import mathutils

    _, rotation, _ = mathutils.Matrix(m.tolist()).decompose()
    return rotation.to_euler("XYZ")
