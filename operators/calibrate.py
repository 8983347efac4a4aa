"""Calibrate From Markers and Calibrate From Camera: a ground-calibrated camera for the active library.

Both fit a core camera on the main thread (:mod:`scene.calibration`; bad
markers or a camera that does not see the floor are refused there, before
anything is written), then extract the library again with it as a
background job with progress and Esc to cancel (``_job``): the old library
stays until the new one is complete. The report and the sidebar say how well
the camera reprojects the markers.
"""

import bpy
from bpy.props import StringProperty

from ..core.errors import VideoSpritesError
from ..scene import calibration, libraries
from ._job import BackgroundJob, library_job_poll

#: the remedy core's CLI words give for a moving camera, in Blender's words
_MOVING = ("extract without --camera (top-down or side view), which registers the",
           "import it without a Camera (top-down or side view), which registers the")


def _blender_words(text):
    return text.replace(*_MOVING)


class _Recalibrate(BackgroundJob):
    """The job both operators share: extract the active library again with the camera ``fit()`` gives."""

    job_label = "Calibrate"
    route = ""

    def fit(self, context, size):  # pragma: no cover - abstract
        raise NotImplementedError

    def prepare(self, context):
        scene = context.scene
        _, path = libraries.active_library(context)
        size = calibration.footage_size(libraries.open_library(path))
        camera, errors, summary = self.fit(context, size)
        plan = calibration.plan_recalibration(scene, camera, summary, self.route)
        # the new library replaces the folder: let go of the old one's memory maps (Windows cannot
        # rename a folder with files mapped in it)
        libraries.forget_cache()
        self._plan = plan
        self._errors = errors

        def work(progress, cancel, improve):
            return calibration.run_recalibration(plan, progress, cancel)

        return work

    def finish(self, context, result):
        message = calibration.finish_recalibration(context.scene, self._plan, result)
        worst = float(max(self._errors, default=0.0))
        self.report({"WARNING"} if worst > 2.0 else {"INFO"}, message)
        return {"FINISHED"}

    def _refuse(self, context, message):
        return BackgroundJob._refuse(self, context, _blender_words(message))


class VIDEO_SPRITES_OT_calibrate_from_markers(_Recalibrate, bpy.types.Operator):
    """Fit the footage's camera to four or more calibration markers on the plate and extract the active library again with it"""

    bl_idname = "video_sprites.calibrate_from_markers"
    bl_label = "Calibrate From Markers"
    bl_options = {"REGISTER"}
    job_label = "Calibrate From Markers"
    route = "from markers"

    @classmethod
    def poll(cls, context):
        if not library_job_poll(cls, context):
            return False
        if context.scene.camera is None:
            cls.poll_message_set("The scene has no camera to see the markers through; Add Marker makes one "
                                 "(Calibration View)")
            return False
        return True

    def fit(self, context, size):
        return calibration.calibrate_from_markers(context.scene, size)


class VIDEO_SPRITES_OT_calibrate_from_camera(_Recalibrate, bpy.types.Operator):
    """Take the footage's camera from a Blender camera matched to the plate by eye (the active camera, else the scene camera) and extract the active library again with it"""

    bl_idname = "video_sprites.calibrate_from_camera"
    bl_label = "Calibrate From Camera"
    bl_options = {"REGISTER"}
    job_label = "Calibrate From Camera"
    route = "from camera"

    camera: StringProperty(name="Camera", description="The matched camera object (empty: the active camera, "
                                                      "else the scene camera)")

    @staticmethod
    def _camera(context):
        obj = context.active_object
        return obj if obj is not None and obj.type == "CAMERA" else context.scene.camera

    @classmethod
    def poll(cls, context):
        if not library_job_poll(cls, context):
            return False
        if cls._camera(context) is None:
            cls.poll_message_set("Select the camera you matched to the footage (or make it the scene camera)")
            return False
        return True

    def fit(self, context, size):
        if self.camera:
            obj = bpy.data.objects.get(self.camera)
            if obj is None:
                raise VideoSpritesError(f"there is no camera object {self.camera!r}")
        else:
            obj = self._camera(context)
        self.route = f"from camera {obj.name}"
        return calibration.calibrate_from_camera(context.scene, obj, size)


classes = (VIDEO_SPRITES_OT_calibrate_from_markers, VIDEO_SPRITES_OT_calibrate_from_camera)
