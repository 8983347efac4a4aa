"""The plate behind the sprites: the footage's background or any image or movie, and the
Cycles shadow catcher on the ground (:mod:`scene.plate`)."""

import os

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VideoSpritesError
from ..core.playback.bake import plate_path
from ..scene import libraries, plate
from ._report import reports_errors


class VIDEO_SPRITES_OT_set_plate(bpy.types.Operator, ImportHelper):
    """Show an image or movie behind the sprites in the render (the footage's background by default)"""

    bl_idname = "video_sprites.set_plate"
    bl_label = "Set Plate"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.png;*.jpg;*.jpeg;*.exr;*.tif;*.tiff;*.mp4;*.mov;*.avi;*.mkv",
                                options={"HIDDEN"})
    from_library: BoolProperty(name="Footage Background", default=False,
                               description="Use the background the footage's library saved (background.png)")

    def invoke(self, context, event):
        if self.from_library:
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)

    @reports_errors
    def execute(self, context):
        scene = context.scene
        if self.from_library:
            lib = libraries.footage_library(scene)
            path = plate_path(lib)
            if path is None:
                raise VideoSpritesError(f"library {os.path.basename(lib.path)} has no background.png (made by "
                                        "an older version, or footage without a still background); pick "
                                        "an image instead")
        else:
            path = self.filepath
        warnings = plate.set_plate(scene, path)
        for w in warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"plate: {os.path.basename(path)}")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_clear_plate(bpy.types.Operator):
    """Render the sprites without a plate"""

    bl_idname = "video_sprites.clear_plate"
    bl_label = "Clear Plate"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        plate.clear_plate(context.scene)
        return {"FINISHED"}


class VIDEO_SPRITES_OT_shadow_catcher(bpy.types.Operator):
    """Make the ground a Cycles shadow catcher for the scene's own 3D objects (or take it away)"""

    bl_idname = "video_sprites.shadow_catcher"
    bl_label = "Shadow Catcher"
    bl_options = {"REGISTER", "UNDO"}

    enabled: BoolProperty(name="Enabled", default=True)

    def execute(self, context):
        plate.set_shadow_catcher(context.scene, self.enabled)
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_set_plate, VIDEO_SPRITES_OT_clear_plate, VIDEO_SPRITES_OT_shadow_catcher)
