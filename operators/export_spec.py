"""Export Spec: the scene's actors and constraints as the JSON that ``solve`` reads.

For solving on the command line or a farm: ``video_sprites solve --spec
SCENE.json -o solution.json``, then Load Solution brings the result back.
Library folders are written relative to the JSON file, so a project folder
that moves as a whole keeps working.
"""

import os

import bpy
from bpy.props import StringProperty
from bpy_extras.io_utils import ExportHelper

from ..core.errors import VideoSpritesError
from ..core.io.atomic import atomic_write_json
from ..scene import actors, spec_from_scene
from ._report import report_error, reports_errors
from .solve import point_at_error


def _relative(path, folder):
    try:
        return os.path.relpath(path, folder)
    except ValueError:  # another drive on Windows
        return path


class VIDEO_SPRITES_OT_export_spec(bpy.types.Operator, ExportHelper):
    """Write the scene's animation spec as JSON, for the command line's solve"""

    bl_idname = "video_sprites.export_spec"
    bl_label = "Export Spec"
    bl_options = {"REGISTER"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        if not actors.actor_objects(context.scene):
            cls.poll_message_set("The scene has no sprite actor; add one first")
            return False
        return True

    @reports_errors(before=point_at_error)
    def execute(self, context):
        scene = context.scene
        settings = scene.video_sprites
        path = bpy.path.abspath(self.filepath)
        folder = os.path.dirname(os.path.abspath(path))
        try:
            if not os.path.isdir(folder):
                raise VideoSpritesError(f"cannot write {path}: folder {folder} does not exist")
            made = spec_from_scene.spec_from_scene(scene, context.evaluated_depsgraph_get(), seed=settings.seed)
            data = dict(made.data)
            data["actors"] = [dict(a, library=_relative(a["library"], folder)) for a in data["actors"]]
            atomic_write_json(path, data)
        except OSError as err:
            return report_error(self, f"cannot write {path}: {err.strerror or err}")
        self.report({"INFO"}, f"wrote {path} ({len(data['actors'])} actor(s), "
                              f"{len(data.get('constraints', []))} constraint(s))")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_export_spec,)
