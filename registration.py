"""Class registration for the add-on, from one explicit list.

The modules are imported by name, in workflow order, so the import graph
shows what depends on what: properties first (every PropertyGroup), then one
module per user action, then the panels. ``register_classes_factory``
registers them in that order and unregisters in reverse. Besides classes, the
scene layer's viewport preview installs its frame-change handlers, the library list a
save handler (folders relative to the .blend), and the
command line is registered with Blender.
"""

import bpy

from . import cli, properties
from .operators import (add_actor, constraints, export_spec, find_transitions, import_footage, label_transitions,
                        libraries, load_solution, solve, tag_sprites)
from .operators import bake as bake_ops
from .operators import calibrate, calibration_markers
from .operators import camera as camera_ops
from .operators import plate as plate_ops
from .operators import render as render_ops
from .panels import actor_panel, main_panel, render_panel, solve_panel, transitions_panel
from .scene import libraries as scene_libraries
from .scene import preview

#: every module that contributes classes, in registration order
MODULES = (import_footage, libraries, find_transitions, label_transitions, tag_sprites, add_actor, constraints,
           solve, export_spec, load_solution, bake_ops, plate_ops, camera_ops, calibration_markers, calibrate,
           render_ops,
           main_panel, transitions_panel, actor_panel, solve_panel, render_panel)

CLASSES = tuple(properties.classes) + tuple(cls for mod in MODULES for cls in mod.classes)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)
_cli_handle = None


def _cli_handler(argv):
    return cli.main(argv)


def register():
    global _cli_handle
    _register_classes()
    properties.register_pointers()
    preview.register()
    scene_libraries.register()
    _cli_handle = bpy.utils.register_cli_command("video_sprites", _cli_handler)


def unregister():
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    scene_libraries.unregister()
    preview.unregister()
    label_transitions.forget_sessions()
    properties.unregister_pointers()
    _unregister_classes()
