"""The Blender layer: operators, properties and panels that convert Blender data and call core.

Registration is explicit: each module lists its classes, modules register in order and
unregister in reverse.
"""

from __future__ import annotations

import importlib

# Modules in registration order; later issues add operators, panels and properties here.
_MODULE_NAMES: tuple[str, ...] = ()


def _modules():
    return [importlib.import_module(f".{name}", __name__) for name in _MODULE_NAMES]


def register() -> None:
    for module in _modules():
        module.register()


def unregister() -> None:
    for module in reversed(_modules()):
        module.unregister()
