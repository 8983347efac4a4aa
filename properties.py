"""Scene and WindowManager properties of the add-on.

Persistent data (libraries listed on the scene, actor settings) lives on the
Scene so it is saved in the .blend and takes part in undo; transient state
(a running job's progress) lives on the WindowManager.
"""

import bpy


class VSPRITES_PG_library(bpy.types.PropertyGroup):
    """A sprite library on disk, listed on the scene."""

    name: bpy.props.StringProperty(name="Name")
    path: bpy.props.StringProperty(name="Path", subtype="DIR_PATH")
    count: bpy.props.IntProperty(name="Sprites", min=0)


class VSPRITES_PG_scene(bpy.types.PropertyGroup):
    libraries: bpy.props.CollectionProperty(type=VSPRITES_PG_library)
    active_library: bpy.props.IntProperty(name="Active Library", default=0, min=0)


class VSPRITES_PG_job(bpy.types.PropertyGroup):
    """Transient progress of the running job, shown in the sidebar."""

    running: bpy.props.BoolProperty(default=False)
    label: bpy.props.StringProperty(default="")
    progress: bpy.props.FloatProperty(default=0.0, min=0.0, max=1.0, subtype="FACTOR")


_classes = (VSPRITES_PG_library, VSPRITES_PG_scene, VSPRITES_PG_job)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.video_sprites = bpy.props.PointerProperty(type=VSPRITES_PG_scene)
    bpy.types.WindowManager.video_sprites_job = bpy.props.PointerProperty(type=VSPRITES_PG_job)


def unregister():
    del bpy.types.WindowManager.video_sprites_job
    del bpy.types.Scene.video_sprites
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
