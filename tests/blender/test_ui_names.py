"""The names the UI gives Blender exist in the Blender under test: icons are renamed and dropped
between Blender lines (a panel that names a missing icon stops drawing, which no background
test sees), and every operator the add-on names (its own, and Blender's that it calls) is
registered."""

import re
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

ADDON = Path(__file__).resolve().parents[2] / "addon"


def _named(pattern: str) -> dict[str, str]:
    """Each match of ``pattern`` in the add-on's sources -> the first file naming it."""
    found: dict[str, str] = {}
    for path in sorted(ADDON.glob("*.py")):
        for name in re.findall(pattern, path.read_text(encoding="utf-8")):
            found.setdefault(name, path.name)
    return found


def test_every_icon_the_ui_names_exists_in_this_blender():
    icons = set(bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys())
    used = _named(r'icon="([A-Z0-9_]+)"')
    assert len(used) >= 15 and "NOT_AN_ICON" not in icons
    missing = {name: where for name, where in used.items() if name not in icons}
    assert not missing, f"icons missing from Blender {bpy.app.version_string}: {missing}"


def test_every_operator_id_is_registered(ergoreach):
    from ergoreach.addon import ids

    op_ids = {v for k, v in vars(ids).items() if k.isupper() and isinstance(v, str)
              and v.startswith("ergoreach.")}  # fmt: skip
    # and Blender's own operators the add-on calls (its exporters, file and render operators)
    blenders = set(_named(r"bpy\.ops\.([a-z0-9_]+\.[a-z0-9_]+)\("))
    assert {"export_anim.bvh", "wm.save_as_mainfile", "render.render"} <= blenders
    op_ids |= blenders
    assert len(op_ids) >= 25
    unknown = []
    for op_id in sorted(op_ids):
        module, name = op_id.split(".")
        try:
            getattr(getattr(bpy.ops, module), name).get_rna_type()
        except (AttributeError, KeyError):
            unknown.append(op_id)
    assert not unknown, f"operators not registered in Blender {bpy.app.version_string}: {unknown}"


def test_the_sidebar_hand_keeps_the_numbers_saved_files_hold(ergoreach):
    """A .blend stores the sidebar's Hand as a number; its items were Auto, Right, Left (0, 1,
    2) before the bake operator's list was shared, so those stay the numbers."""
    items = bpy.context.scene.ergoreach.bl_rna.properties["bake_hand"].enum_items
    assert {i.identifier: i.value for i in items} == {"AUTO": 0, "RIGHT": 1, "LEFT": 2}


def test_a_long_note_is_wrapped_to_the_sidebar_between_words(ergoreach):
    """A label does not wrap: the fit's notes are sentences, the sidebar about 40 characters."""
    from ergoreach.addon import panels
    from ergoreach.core.fit import _chaos_note

    text = "\n".join([_chaos_note(0.94, "C1", 93.0, 12.0), "", "short"])
    lines = panels.wrap_lines(text, 40)
    assert len(lines) == 3 and lines[1:] == [[""], ["short"]]
    assert len(lines[0]) >= 5 and all(len(piece) <= 40 for piece in lines[0])
    assert " ".join(lines[0]) == text.splitlines()[0]
    assert all(len(piece) <= 20 for piece in panels.wrap_lines(text, 3)[0])
    labels = panels.sidebar_labels(text, 40, 3)
    assert [first for _, first in labels].count(True) == 3 and len(labels) == len(lines[0]) + 2
    three = "\n".join([text.splitlines()[0]] * 3)
    labels = panels.sidebar_labels(three, 40, 3)
    assert len(labels) == panels.WRAPPED_LABELS and labels[-1][0].endswith(" …")
    assert len(panels.sidebar_labels(three, 40, 1)) == len(lines[0])
