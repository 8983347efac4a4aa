"""Load Solution: a solution JSON from the command line's ``solve`` onto the scene's actors.

Actors are matched by name (the exported spec names them after their
objects). The result is stored and shown as if the scene had been solved here.
"""

import os

import bpy
from bpy.props import StringProperty
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VideoSpritesError
from ..core.io.solution_file import load_solution
from ..scene import actors, apply_solution, constraint_rows, frame_rate, libraries
from ._report import reports_errors


def check_solution_fits(scene, solution, source):
    """Raise VideoSpritesError unless ``solution`` can go onto this scene's actors."""
    names = {obj.name for obj in actors.actor_objects(scene)}
    missing = [a.name for a in solution.actors if a.name not in names]
    if len(missing) == len(solution.actors):
        raise VideoSpritesError(f"{source}: none of its actors ({', '.join(repr(m) for m in missing[:5])}) "
                                "is a sprite actor of this scene", path=source)
    if not frame_rate.rates_agree(solution.fps, frame_rate.scene_fps(scene)):
        raise VideoSpritesError(f"{source} was solved at {solution.fps:g} fps but the scene runs at "
                                f"{frame_rate.scene_fps(scene):g} fps; set the scene's frame rate to "
                                f"{solution.fps:g}",
                                path=source)
    warnings = []
    for track in solution.actors:
        if track.name in missing:
            continue
        obj = scene.objects[track.name]
        _, lib = libraries.actor_library(obj, scene=scene)
        if len(track.sprites) and int(track.sprites.max()) >= len(lib):
            raise VideoSpritesError(f"{source}: actor {track.name!r} shows sprite {int(track.sprites.max())}, but "
                                    f"its library {lib.path} has {len(lib)} sprites: the solution was made with "
                                    "another library", path=source, actor=track.name)
        if track.library and os.path.normpath(track.library) != os.path.normpath(lib.path):
            warnings.append(f"actor {track.name!r} was solved with library {track.library}, "
                            f"not its own {lib.path}")
    return missing, warnings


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

    @reports_errors
    def execute(self, context):
        scene = context.scene
        path = os.path.abspath(bpy.path.abspath(self.filepath))
        solution = load_solution(path)
        missing, warnings = check_solution_fits(scene, solution, path)
        kept = [a for a in solution.actors if a.name not in missing]
        apply_solution.apply_tracks(scene, kept)
        apply_solution.store_solution(scene, solution, constraint_rows.constraint_sources(scene))
        for warning in warnings:
            self.report({"WARNING"}, warning)
        if missing:
            self.report({"WARNING"}, f"no actor named {', '.join(repr(m) for m in missing)} in this scene; "
                                     "their tracks were left out")
        cost = "" if solution.total_cost is None else f", total cost {solution.total_cost:.6g}"
        self.report({"INFO"}, f"loaded {len(kept)} actor track(s) from {os.path.basename(path)}{cost}")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_load_solution,)
