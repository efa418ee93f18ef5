"""The sidebar (N panel, tab "ErgoReach")."""

from __future__ import annotations

import math

import bpy

from . import ids


class ERGOREACH_PT_mannequin(bpy.types.Panel):
    """The active mannequin's anthropometry and seven angles"""

    bl_label = "Mannequin"
    bl_idname = "ERGOREACH_PT_mannequin"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = ids.PANEL_CATEGORY

    def draw(self, context):
        layout = self.layout
        obj = context.object
        if obj is None or not obj.ergoreach.is_mannequin:
            layout.label(text="No mannequin is active")
            layout.operator(ids.ADD_MANNEQUIN)
            return
        p = obj.ergoreach
        col = layout.column(align=True)
        col.label(text=f"{obj.name}: {p.stature:.2f} m, {p.sex.lower()}")
        col.label(text=f"l1 {p.l1:.3f}  l2 {p.l2:.3f}  l3 {p.l3:.3f}  l4 {p.l4:.3f} m")
        col.label(text=f"α {math.degrees(p.alpha):.1f}°")
        box = layout.box()
        box.label(text="Angles (right-hand rule, not clinical signs)")
        for i in range(1, 8):
            box.prop(p, f"theta{i}")


classes = (ERGOREACH_PT_mannequin,)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
