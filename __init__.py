"""ErgoReach: Blender extension entry point.

Importing this package never imports ``bpy``: :func:`register` imports the add-on layer when
Blender calls it, so ``core`` and its tests run without Blender.
"""


def register() -> None:
    from . import addon

    addon.register()


def unregister() -> None:
    from . import addon

    addon.unregister()
