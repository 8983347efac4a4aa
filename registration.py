"""Class registration for the add-on.

Every module in ``operators/`` and ``panels/`` lists its Blender classes in a
module-level ``classes`` tuple and may define ``register_extra()`` /
``unregister_extra()`` for properties, keymaps or handlers. Modules are found
by name, so adding an operator means adding one file.
"""

import importlib
import pkgutil

import bpy

from . import cli, properties

_PACKAGES = ("operators", "panels")
_registered = []
_cli_handle = None


def _modules():
    mods = []
    for pkg_name in _PACKAGES:
        pkg = importlib.import_module(f".{pkg_name}", __package__)
        for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
            if not info.name.startswith("_"):
                mods.append(importlib.import_module(f".{pkg_name}.{info.name}", __package__))
    return mods


def _cli_handler(argv):
    return cli.main(argv)


def register():
    global _cli_handle
    properties.register()
    for mod in _modules():
        for cls in getattr(mod, "classes", ()):
            bpy.utils.register_class(cls)
            _registered.append(cls)
        if hasattr(mod, "register_extra"):
            mod.register_extra()
    _cli_handle = bpy.utils.register_cli_command("video_sprites", _cli_handler)


def unregister():
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    for mod in reversed(_modules()):
        if hasattr(mod, "unregister_extra"):
            mod.unregister_extra()
    while _registered:
        bpy.utils.unregister_class(_registered.pop())
    properties.unregister()
