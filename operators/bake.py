"""Bake: every solved actor's sprites as an image sequence on its plane.

A background job: the worker writes the PNG sequences (core only), the scene
is updated in ``finish`` on the main thread; Esc leaves every folder as it was.
"""

import os

import bpy

from ..scene import actors, bake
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
        plans = bake.plan_bake(context.scene)
        self._plans = plans
        return lambda progress, cancel, improve: bake.run_bake(plans, progress, cancel)

    def finish(self, context, records):
        bake.apply_bake(context.scene, self._plans, records)
        frames = sum(r.count for r in records)
        self.report({"INFO"}, f"baked {len(records)} actor(s), {frames} images, into "
                              f"{os.path.dirname(records[0].folder)}")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_bake,)
