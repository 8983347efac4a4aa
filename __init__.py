"""Video Sprites: turn footage of an animal or person into directed animation.

This module only registers and unregisters; it imports nothing from Blender at
import time so that ``python <repo-dir> ...`` works without bpy.
"""


def register():
    from . import registration

    registration.register()


def unregister():
    from . import registration

    registration.unregister()
