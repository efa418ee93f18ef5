"""ErgoReach from Blender's Python console or a script.

    from bl_ext.user_default.ergoreach.addon import api
    api.import_trial("/data/reach.c3d")          # the mannequin, the measured action
    api.fit()                                    # fit the most recent trial, store, predict
    api.bake(target="Target", duration=1.0)      # bake a reach to an object

Every function takes explicit arguments, needs no UI context and raises
:class:`ErgoReachError` (a ``ValueError``) with a message that says what to change.
"""

from __future__ import annotations

import warnings

import bpy
import numpy as np

from ..core.errors import ErgoReachError, real_number, shown
from ..core.linkage import Linkage
from . import convert, rig, workflow

__all__ = [
    "ErgoReachError",
    "add_mannequin",
    "apply_to_character",
    "bake",
    "fit",
    "import_trial",
    "get_limits",
    "save_bone_map",
    "save_strategy",
    "set_limits",
    "trials",
]


def add_mannequin(
    stature: float = 1.75,
    sex: str = "MALE",
    seat_height: float = 0.45,
    name: str = "Mannequin",
    location=(0.0, 0.0, 0.0),
    linkage: Linkage | None = None,
):
    """Add a seated mannequin (its link lengths from ``linkage`` or the stature); returns it.
    ``seat_height`` is in metres, 0.2-1.0 as in the operator; ``location`` is (x, y, z)."""
    lo, hi = rig.SEAT_HEIGHTS
    if not (real_number(seat_height) and lo <= seat_height <= hi):
        raise ErgoReachError(
            f"seat_height={shown(seat_height)} m: give the seat's height above the floor, "
            f"{lo}-{hi} m"
        )
    try:
        where = np.asarray(location, dtype=float)
    except (TypeError, ValueError):
        where = np.full(0, np.nan)
    if isinstance(location, str) or where.shape != (3,) or not np.all(np.isfinite(where)):
        raise ErgoReachError(f"location={shown(location)}: give three numbers (x, y, z)")
    L = linkage or Linkage.from_stature(stature, sex)
    return rig.build_mannequin(
        bpy.context, L, stature, sex.upper(), seat_height, name, location=location
    )


def import_trial(filepath: str, **options):
    """Import a marker trial (see ``workflow.import_trial`` for the options); returns its name."""
    item, _ = workflow.import_trial(bpy.context, filepath, **options)
    return item.name


def fit(trial: str | None = None, **options) -> dict:
    """Fit a stored trial (default: the most recent). Options: ``scenario`` ('4', '7'),
    ``criterion`` ('ALL', 'C1', 'C2', 'C3'), ``method`` ('fast', 'anneal'), ``seed``,
    ``starts``. Returns the result as a dict (weights, segment_percent, criteria, ...)."""
    item, result = workflow.fit_trial(bpy.context, trial, **options)
    out = result.as_dict()
    out["trial"] = item.name
    out["predicted_action"] = item.predicted_action.name if item.predicted_action else None
    return out


def bake(
    target: str = "",
    duration: float = 1.0,
    source: str = "TARGET",
    mannequin: str | None = None,
    **options,
):
    """Bake a reach (see ``workflow.bake_reach``); returns the action."""
    action, _, _ = workflow.bake_reach(
        bpy.context, mannequin=mannequin, source=source, target=target, duration=duration, **options
    )
    return action


def export(filepath: str, fmt: str = "BVH", mannequin: str | None = None, **frames):
    """Write the mannequin's motion as BVH, FBX or glTF with Blender's exporters (see
    ``export.export_reach``); returns the path written."""
    from .export import export_reach

    return export_reach(bpy.context, filepath, fmt, mannequin, **frames)


def save_strategy(name: str, trial: str | None = None, weights=None) -> None:
    """Save a fitted trial's weights (or 4/7 typed-in ``weights``) as a named strategy; a
    UserWarning when the trial's fit found its criterion chaotic (its weights predict no
    other reach)."""
    from ..core.strategies import Strategy

    mode = "CUSTOM" if weights is not None else "TRIAL"
    w, described = workflow.resolve_weights(bpy.context.scene, mode, trial=trial, custom=weights)
    workflow.save_strategy(Strategy(name, w, described))
    if mode == "TRIAL" and (caveat := workflow.chaos_caveat(bpy.context.scene, trial)):
        warnings.warn(f"{name!r}: {caveat}", stacklevel=2)


def trials() -> list[str]:
    return [t.name for t in bpy.context.scene.ergoreach.trials]


def get_limits(mannequin: str | None = None) -> dict | None:
    """The mannequin's range of motion as ``{"limits_deg", "names", "sources"}`` (degrees, the
    model's signs), or None when its limits are off."""
    obj = workflow.require_mannequin(bpy.context, mannequin, bones=False)
    rom = convert.mannequin_rom(obj)
    return None if rom is None else rom.as_dict()


def set_limits(limits, mannequin: str | None = None) -> None:
    """Set the mannequin's range of motion: ``'default'``, ``'off'``, a JSON file's path, a
    core ``RangeOfMotion`` or a dict with ``"limits_deg": [[lower, upper] x 7]`` (degrees)."""
    from ..core.rom import resolve_limits, rom_from_dict

    obj = workflow.require_mannequin(bpy.context, mannequin, bones=False)
    rom = rom_from_dict(limits) if isinstance(limits, dict) else resolve_limits(limits)
    if rom is None:
        obj.ergoreach.use_limits = False
        return
    convert.set_mannequin_rom(obj, rom)
    obj.ergoreach.use_limits = True


def apply_to_character(
    character: str, bone_map: str = "AUTO", mannequin: str | None = None
) -> dict:
    """Apply the active (or named) mannequin's baked reach to armature ``character`` with a
    bone map (``'RIGIFY_METARIG'``, ``'RIGIFY'``, ``'MPFB'``, ``'MIXAMO'``, a saved one, or
    ``'AUTO'``); see ``retarget.apply_to_character`` for what it returns."""
    from . import retarget

    return retarget.apply_to_character(bpy.context, character, bone_map, mannequin)


def save_bone_map(name: str, bones: dict, switches=(), description: str = "") -> None:
    """Save a bone map for your characters (``bone_maps.json`` in the user folder): ``bones``
    maps the roles ``spine``, ``shoulder.R``, ``upper_arm.R``, ``forearm.R``, ``hand.R`` (and
    ``.L``) to your armature's bone names; ``switches`` are ``{"bone", "property", "value",
    "side"}`` custom properties the rig needs set (e.g. an IK/FK switch)."""
    from . import retarget

    retarget.save_bone_map(
        {"name": name, "bones": bones, "switches": list(switches), "description": description}
    )
