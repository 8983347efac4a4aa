"""Find Transitions: which frame of the active library may follow which.

The work (:func:`core.transitions.find.find_transitions`) runs in a worker thread
(see ``_job``); afterwards the picture of the transition structure is loaded
as an image and shown in an open Image Editor. The job writes to the library
that was active when it started, whatever row is active when it ends. The counts, and the state of a
labelling session (``label_transitions``), live on
``WindowManager.video_sprites_transitions`` (transient, not saved).
"""

import os

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty

from ..core.io.library import transitions_dir
from ..core.transitions.find import STRUCTURE_PNG, find_transitions, labels_path
from ..scene.images import load_structure_image, show_image
from ..scene.libraries import active_library
from ._job import BackgroundJob, library_job_poll
from ._report import report_error, reports_errors


class VIDEO_SPRITES_OT_find_transitions(BackgroundJob, bpy.types.Operator):
    """Find which frames of the active sprite library may follow which (two-stage classifier)"""

    bl_idname = "video_sprites.find_transitions"
    bl_label = "Find Transitions"
    bl_options = {"REGISTER"}
    job_label = "Find Transitions"

    strictness: FloatProperty(name="Strictness", default=1.0, min=0.01, soft_min=0.25, soft_max=8.0,
                              description="Higher keeps fewer, smoother transitions; 1 is the learned boundary")
    use_labels: BoolProperty(name="Use Labels", default=True,
                             description="Train on the library's labels.csv when it exists")
    seed: IntProperty(name="Seed", default=0, min=0)

    @classmethod
    def poll(cls, context):
        return library_job_poll(cls, context)

    def prepare(self, context):
        _, path = active_library(context)
        # The result belongs to this library even if another row is active when the job ends.
        self._library_path = path
        labels = labels_path(path) if self.use_labels and os.path.isfile(labels_path(path)) else None
        strictness, seed = float(self.strictness), int(self.seed)

        def work(progress, cancel, improve):
            return find_transitions(path, labels=labels, strictness=strictness, seed=seed,
                                    labels_optional=True, progress=progress, cancel=cancel)

        return work

    def finish(self, context, result):
        path = self._library_path
        state = context.window_manager.video_sprites_transitions
        s = result.stats
        state.library_path = path
        state.transitions = s["transitions"]
        state.natural = s["natural"]
        state.mean_per_frame = s["mean_per_frame"]
        state.frames_with_none = s["frames_with_none"]
        state.stage1_rejection = s["stage1_rejection_ratio"]
        image = load_structure_image(path)
        state.image_name = image.name
        show_image(context, image)
        if result.info["params"]["labels_ignored"]:
            self.report({"WARNING"}, result.info["params"]["labels_ignored"])
        self.report({"INFO"}, f"{s['transitions']} transitions ({s['mean_per_frame']:.1f} per frame, "
                              f"{s['frames_with_none']} frames with none); picture: image {image.name!r}")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_show_transitions(bpy.types.Operator):
    """Show the picture of the active library's transitions in an Image Editor"""

    bl_idname = "video_sprites.show_transitions"
    bl_label = "Show Transitions"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        settings = context.scene.video_sprites
        if not 0 <= settings.active_library < len(settings.libraries):
            cls.poll_message_set("No sprite library is active")
            return False
        return True

    @reports_errors
    def execute(self, context):
        _, path = active_library(context)
        if not os.path.isfile(os.path.join(transitions_dir(path), STRUCTURE_PNG)):
            return report_error(self, f"{path} has no transitions yet; run Find Transitions first")
        image = load_structure_image(path)
        context.window_manager.video_sprites_transitions.image_name = image.name
        if not show_image(context, image):
            self.report({"INFO"}, f"open an Image Editor and pick the image {image.name!r}")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_find_transitions, VIDEO_SPRITES_OT_show_transitions)

