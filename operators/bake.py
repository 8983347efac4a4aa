"""Bake, plate, camera and render: from a solved scene to frames over the footage's background.

Bake is a background job: the worker writes the PNG sequences (core only), the
scene is updated in ``finish`` on the main thread; Esc leaves every folder as
it was. Set Plate, Camera from File and Shadow Catcher change the scene at
once. Render Animation renders frames (and a contact sheet) in the foreground,
as F12 does.
"""

import os

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..core.bake import plate_path
from ..core.camera import Camera
from ..core.contact_sheet import write_contact_sheet
from ..core.errors import VideoSpritesError
from ..scene import actors, bake, camera, libraries, plate, render
from ._job import BackgroundJob, job_idle


class VIDEO_SPRITES_OT_bake(BackgroundJob, bpy.types.Operator):
    """Write every solved actor's sprites as an image sequence and show it on its plane (Esc cancels)"""

    bl_idname = "video_sprites.bake"
    bl_label = "Bake Sprites"
    bl_options = {"REGISTER", "UNDO"}
    job_label = "Bake"

    @classmethod
    def poll(cls, context):
        if not job_idle(cls, context):
            return False
        if not any(o.video_sprites_actor.solved for o in actors.actor_objects(context.scene)):
            cls.poll_message_set("No sprite actor is solved yet: solve first")
            return False
        return True

    def prepare(self, context):
        plans = bake.plan_bake(context.scene, folder=context.scene.video_sprites.bake_folder)
        self._plans = plans
        return lambda progress, cancel, improve: bake.run_bake(plans, progress, cancel)

    def finish(self, context, records):
        bake.apply_bake(context.scene, self._plans, records)
        frames = sum(r.count for r in records)
        self.report({"INFO"}, f"baked {len(records)} actor(s), {frames} images, into "
                              f"{os.path.dirname(records[0].folder)}")
        return {"FINISHED"}


def _library_of_actors(scene):
    """The first actor's opened library (for its plate and camera)."""
    for obj in actors.actor_objects(scene):
        try:
            return libraries.actor_library(obj, scene=scene)[1]
        except VideoSpritesError:
            continue
    settings = scene.video_sprites
    if 0 <= settings.active_library < len(settings.libraries):
        item = settings.libraries[settings.active_library]
        return libraries.open_library(libraries.library_abspath(item))
    raise VideoSpritesError("no sprite library to take the footage's background or camera from")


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

    def execute(self, context):
        scene = context.scene
        try:
            if self.from_library:
                lib = _library_of_actors(scene)
                path = plate_path(lib)
                if path is None:
                    raise VideoSpritesError(f"library {os.path.basename(lib.path)} has no background.png (made by "
                                            "an older version, or footage without a still background); pick "
                                            "an image instead")
            else:
                path = self.filepath
            warnings = plate.set_plate(scene, path)
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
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


class VIDEO_SPRITES_OT_camera_from_file(bpy.types.Operator, ImportHelper):
    """A camera with the footage's calibrated pose and lens (CAMERA.json, or the library's own)"""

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

    def execute(self, context):
        scene = context.scene
        try:
            if self.from_library:
                lib = _library_of_actors(scene)
                if not lib.camera:
                    raise VideoSpritesError(f"library {os.path.basename(lib.path)} records no camera")
                source = Camera.from_json(lib.camera, source=f"library {os.path.basename(lib.path)}")
            else:
                source = self.filepath
            obj = camera.camera_from_file(scene, source)
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"scene camera: {obj.name}, {scene.render.resolution_x}x{scene.render.resolution_y}")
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


class VIDEO_SPRITES_OT_render_animation(bpy.types.Operator):
    """Render the scene's frames over the plate into the output folder, with a contact sheet"""

    bl_idname = "video_sprites.render_animation"
    bl_label = "Render Animation"

    movie: BoolProperty(name="Movie", default=False, description="Also write an MP4 (H.264)")

    @classmethod
    def poll(cls, context):
        return job_idle(cls, context)

    def execute(self, context):
        scene = context.scene
        settings = scene.video_sprites
        try:
            render.configure_render(scene, settings.render_engine, settings.render_samples,
                                    scene.render.resolution_percentage)
            paths = render.render_frames(scene, settings.render_output)
            out = os.path.dirname(paths[0])
            step = max(1, len(paths) // 16)
            write_contact_sheet(os.path.join(out, "contact_sheet.png"), paths[::step][:16])
            if self.movie:
                render.render_movie(scene, os.path.join(out, "animation.mp4"))
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"rendered {len(paths)} frames into {out}")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_bake, VIDEO_SPRITES_OT_set_plate, VIDEO_SPRITES_OT_clear_plate,
           VIDEO_SPRITES_OT_camera_from_file, VIDEO_SPRITES_OT_shadow_catcher, VIDEO_SPRITES_OT_render_animation)
