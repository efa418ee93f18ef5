"""The Blender layer: operators, properties and panels that convert Blender data and call core.

Registration is explicit: each module lists its classes, modules register in order and
unregister in reverse.
"""

from __future__ import annotations

from . import (
    assess_ops,
    bake_ops,
    command,
    operators,
    panels,
    prefs,
    properties,
    retarget,
    trial_ops,
)

_MODULES = (
    properties,
    prefs,
    operators,
    trial_ops,
    bake_ops,
    panels,
    assess_ops,
    retarget,
    command,
)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
