"""Render Animation: the baked scene's frames over the plate, a contact sheet, optionally an MP4.

Interactively it renders one frame per timer tick, so the status bar shows
progress and Esc stops between frames (the output folder is then left as it
was); run from a script it renders them all at once.
"""

import os

import bpy
from bpy.props import BoolProperty

from ..core.errors import VideoSpritesError
from ..core.pictures.contact_sheet import write_contact_sheet
from ..scene import render
from ._job import job_idle
from ._report import reports_errors


class VIDEO_SPRITES_OT_render_animation(bpy.types.Operator):
    """Render the scene's frames over the plate into the output folder, with a contact sheet (Esc stops)"""

    bl_idname = "video_sprites.render_animation"
    bl_label = "Render Animation"

    movie: BoolProperty(name="Movie", default=False, description="Also write an MP4 (H.264)")

    _timer = None
    _steps = None

    @classmethod
    def poll(cls, context):
        return job_idle(cls, context)

    def _start(self, context):
        scene = context.scene
        settings = scene.video_sprites
        render.configure_render(scene, settings.render_engine, settings.render_samples,
                                scene.render.resolution_percentage)
        self._steps = render.iter_render(scene, settings.render_output)

    def _finish(self, context, paths):
        scene = context.scene
        out = os.path.dirname(paths[0])
        step = max(1, len(paths) // 16)
        write_contact_sheet(os.path.join(out, "contact_sheet.png"), paths[::step][:16])
        if self.movie:
            render.render_movie(scene, os.path.join(out, "animation.mp4"), pngs=paths)
        self.report({"INFO"}, f"rendered {len(paths)} frames into {out}")
        return {"FINISHED"}

    @reports_errors
    def execute(self, context):
        self._start(context)
        try:
            while True:
                next(self._steps)
        except StopIteration as end:
            return self._finish(context, end.value)

    @reports_errors
    def invoke(self, context, event):
        self._start(context)
        wm = context.window_manager
        job = wm.video_sprites_job
        job.running, job.label, job.progress, job.message, job.error = True, "Render", 0.0, "", ""
        self._timer = wm.event_timer_add(0.05, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 1000)
        return {"RUNNING_MODAL"}

    @reports_errors
    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self.cancel(context)
            self.report({"WARNING"}, "Render: stopped; the output folder is as it was")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            done, total, frame = next(self._steps)
        except StopIteration as end:
            self._end(context)
            return self._finish(context, end.value)
        except VideoSpritesError:
            self._end(context)  # the render stopped: no more timer ticks
            raise
        wm = context.window_manager
        wm.video_sprites_job.progress = done / total
        wm.video_sprites_job.message = f"frame {frame} ({done} of {total})"
        wm.progress_update(int(1000 * done / total))
        ws = getattr(context, "workspace", None)
        if ws is not None:
            ws.status_text_set(f"Render: frame {frame}, {done} of {total}  (Esc to stop)")
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
            wm.progress_end()
        wm.video_sprites_job.running = False
        ws = getattr(context, "workspace", None)
        if ws is not None:
            ws.status_text_set(None)

    def cancel(self, context):
        if self._steps is not None:
            self._steps.close()  # removes the frames rendered so far
            self._steps = None
        self._end(context)


classes = (VIDEO_SPRITES_OT_render_animation,)
