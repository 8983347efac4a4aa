"""Solve: optimize every actor's sprite sequence, live in the viewport.

The scene becomes a spec (:mod:`scene.spec_from_scene`); a worker thread runs
:func:`core.search.solve.solve_animation` on it. Improvements come back a few
times a second and are keyed onto the actors at once, so they walk their
current best tracks while the solve goes on. Esc stops and keeps the best so
far. The finished solve is one undo step and is stored in the .blend (text,
keys, cost rows, convergence picture), so reopening the file shows it.
"""

import bpy

from ..core.errors import VideoSpritesError
from ..core.search.solve import solution_from_result, solve_animation
from ..core.spec.resolve import resolve_spec
from ..scene import actors, apply_solution, bake, libraries, preview, spec_from_scene
from ..scene.constraint_rows import find_constraint
from ._job import BackgroundJob, job_idle

#: preview images a live update rewrites at once (about 4 ms at 128 x 128); the rest follow on the next
#: timer ticks, so one update of a crowd of 64 stays within the viewport's 20 ms
_IMAGES_PER_TICK = 16


def point_at_error(context, err):
    """Make the actor and constraint row an error is about the active ones, so the panel shows them."""
    scene = context.scene
    obj, index, _ = find_constraint(scene, getattr(err, "constraint_id", None), actor=getattr(err, "actor", None))
    if obj is None and getattr(err, "actor", None):
        obj = scene.objects.get(err.actor)
    if obj is None or context.view_layer is None or obj.name not in context.view_layer.objects:
        return
    context.view_layer.objects.active = obj
    if index >= 0:
        obj.video_sprites_actor.active_constraint = index


class VIDEO_SPRITES_OT_solve(BackgroundJob, bpy.types.Operator):
    """Solve every sprite actor's frame sequence for its constraints (live; Esc stops and keeps the best)"""

    bl_idname = "video_sprites.solve"
    bl_label = "Solve"
    bl_options = {"REGISTER", "UNDO"}
    job_label = "Solve"

    @classmethod
    def poll(cls, context):
        if not job_idle(cls, context):
            return False
        if not actors.actor_objects(context.scene):
            cls.poll_message_set("The scene has no sprite actor; add one first")
            return False
        return True

    def prepare(self, context):
        scene = context.scene
        settings = scene.video_sprites
        chosen = None
        if settings.selected_only:
            chosen = actors.actor_objects(scene, selected_only=True)
            if not chosen:
                raise VideoSpritesError("Selected Only is on but no sprite actor is selected")
        try:
            made = spec_from_scene.spec_from_scene(scene, context.evaluated_depsgraph_get(), objects=chosen,
                                                   seed=settings.seed)
            cache = {}
            for actor in made.data["actors"]:
                path = actor["library"]
                if path not in cache:
                    cache[path] = libraries.open_library(path)
            resolved = resolve_spec(made.data, cache=cache)
        except VideoSpritesError as err:
            point_at_error(context, err)
            raise
        for warning in made.warnings:
            self.report({"WARNING"}, warning)
        self._made = made
        self._live = False
        self._applied = {}  # what the live updates keyed last, so unchanged actors are skipped
        self._left = set()  # actors whose preview image waits for a later tick

        def work(progress, cancel, improve):
            result = solve_animation(resolved.spec, resolved.libraries, progress=progress, cancel=cancel,
                                     on_snapshot=lambda tracks, total: improve((tracks, total)),
                                     keep_best_on_cancel=True)
            return solution_from_result(result, resolved.paths)

        return work

    def improved(self, context, value):
        tracks, total = value
        if not self._live:
            # A baked actor shows its image sequence; the live solve shows the preview instead
            # (the baked files stay; Bake again to render the new solution).
            scene = context.scene
            bake.unbake(scene, [scene.objects[n] for n in self._made.objects if n in scene.objects])
        apply_solution.apply_tracks(context.scene, tracks, previous=self._applied, image_limit=_IMAGES_PER_TICK,
                                    left=self._left)
        self._live = True
        context.window_manager.video_sprites_job.message = f"cost {total:.6g}"

    def tick(self, context):
        if self._left:
            preview.refresh_left(context.scene, self._left, _IMAGES_PER_TICK)

    def failed(self, context, message):
        if not getattr(self, "_live", False):
            return
        # Live keys were written: put back what the scene had before this solve.
        scene = context.scene
        try:
            before = apply_solution.stored_solution(scene)
        except VideoSpritesError:
            before = None
        kept = set()
        if before is not None:
            kept = {obj.name for obj in apply_solution.apply_tracks(scene, before.actors)}
        apply_solution.clear_solution(scene, [scene.objects[n] for n in self._made.objects
                                              if n in scene.objects and n not in kept])

    def finish(self, context, solution):
        scene = context.scene
        bake.unbake(scene, [scene.objects[n] for n in self._made.objects if n in scene.objects])
        apply_solution.apply_tracks(scene, solution.actors)
        self._left.clear()
        preview.refresh(scene)  # the images a live update left for later ticks
        apply_solution.store_solution(scene, solution, self._made.sources)
        stopped = solution.stats.get("stopped")
        for line in solution.unmet:
            self.report({"WARNING"}, f"unmet: {line}")
        head = "stopped early, kept the best so far" if stopped == "cancelled" else "solved"
        self.report({"INFO"}, f"{head}: {len(solution.actors)} actor(s), total cost {solution.total_cost:.6g}"
                              + (f", {len(solution.unmet)} constraint(s) unmet" if solution.unmet else ""))
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_solve,)
