"""Render Animation: the baked scene's frames over the plate, a contact sheet, optionally an MP4."""

import os

import bpy
from bpy.props import BoolProperty

from ..core.contact_sheet import write_contact_sheet
from ..core.errors import VideoSpritesError
from ..scene import render
from ._job import job_idle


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


classes = (VIDEO_SPRITES_OT_render_animation,)
