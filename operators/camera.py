"""Camera from File: a Blender camera that sees the ground as the footage did (:mod:`scene.camera`).

A calibrated camera gives a perspective camera with its pose and lens; a
top-down one an orthographic camera straight down, a side-view one an
orthographic level camera; the report names which, how wide, and the size.
"""

import os

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VideoSpritesError
from ..core.extraction.camera import Camera
from ..scene import camera, libraries
from ._report import reports_errors


class VIDEO_SPRITES_OT_camera_from_file(bpy.types.Operator, ImportHelper):
    """A camera that sees the ground as the footage did (CAMERA.json, or the library's own): calibrated, top-down, side or oblique view"""

    bl_idname = "video_sprites.camera_from_file"
    bl_label = "Camera from File"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    from_library: BoolProperty(name="Footage Camera", default=False,
                               description="Use the camera recorded in the footage's library")

    def invoke(self, context, event):
        if self.from_library:
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)

    @reports_errors
    def execute(self, context):
        scene = context.scene
        if self.from_library:
            lib = libraries.footage_library(scene)
            if not lib.camera:
                raise VideoSpritesError(f"library {os.path.basename(lib.path)} records no camera")
            source = Camera.from_json(lib.camera, source=f"library {os.path.basename(lib.path)}")
        else:
            source = self.filepath
        obj = camera.camera_from_file(scene, source)
        self.report({"INFO"}, f"scene camera: {obj.name}, {camera.camera_summary(obj)}, "
                              f"{scene.render.resolution_x}x{scene.render.resolution_y}")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_camera_from_file,)
