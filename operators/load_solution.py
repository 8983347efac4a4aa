"""Load Solution: a solution JSON from the command line's ``solve`` onto the scene's actors.

Actors are matched by name (the exported spec names them after their
objects). The result is stored and shown as if the scene had been solved here.
"""

import os

import bpy
from bpy.props import StringProperty
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VideoSpritesError
from ..core.solution import load_solution
from ..scene import actors, apply_solution, constraint_rows


def scene_fps(scene):
    return scene.render.fps / scene.render.fps_base


def check_solution_fits(scene, solution, source):
    """Raise VideoSpritesError unless ``solution`` can go onto this scene's actors."""
    names = {obj.name for obj in actors.actor_objects(scene)}
    missing = [a.name for a in solution.actors if a.name not in names]
    if len(missing) == len(solution.actors):
        raise VideoSpritesError(f"{source}: none of its actors ({', '.join(repr(m) for m in missing[:5])}) "
                                "is a sprite actor of this scene", path=source)
    if abs(solution.fps - scene_fps(scene)) > 1e-3 * solution.fps:
        raise VideoSpritesError(f"{source} was solved at {solution.fps:g} fps but the scene runs at "
                                f"{scene_fps(scene):g} fps; set the scene's frame rate to {solution.fps:g}",
                                path=source)
    return missing


class VIDEO_SPRITES_OT_load_solution(bpy.types.Operator, ImportHelper):
    """Load a solution JSON (from the command line's solve) onto the scene's sprite actors"""

    bl_idname = "video_sprites.load_solution"
    bl_label = "Load Solution"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        if not actors.actor_objects(context.scene):
            cls.poll_message_set("The scene has no sprite actor to load a solution onto")
            return False
        return True

    def execute(self, context):
        scene = context.scene
        path = os.path.abspath(bpy.path.abspath(self.filepath))
        try:
            solution = load_solution(path)
            missing = check_solution_fits(scene, solution, path)
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        kept = [a for a in solution.actors if a.name not in missing]
        apply_solution.apply_tracks(scene, kept)
        apply_solution.store_solution(scene, solution, constraint_rows.constraint_sources(scene))
        if missing:
            self.report({"WARNING"}, f"no actor named {', '.join(repr(m) for m in missing)} in this scene; "
                                     "their tracks were left out")
        self.report({"INFO"}, f"loaded {len(kept)} actor track(s) from {os.path.basename(path)}, "
                              f"total cost {solution.total_cost:.6g}")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_load_solution,)
