"""Solve: optimize every actor's sprite sequence, live in the viewport.

The scene layer's solve path (:mod:`scene.solve`, also ``animate``'s) plans
the solve from the scene, a worker thread runs core's optimizer on it.
Improvements come back a few times a second and are keyed onto the actors at
once, so they walk their current best tracks while the solve goes on. Esc
stops and keeps the best so far. The finished solve is one undo step and is
stored in the .blend (text, keys, cost rows, convergence picture), so
reopening the file shows it; with it go the pieces of the spec it solved
(:func:`scene.solve.spec_parts`), so ``animate`` on the saved file does not
solve it again while the scene is unchanged. A solve refused before any result (an
impossible length, a library without transitions, ...) leaves the last
solve's keys and rows, marked as that solve's (:func:`scene.solve.mark_refused`).
"""

import bpy

from ..core.errors import VideoSpritesError
from ..scene import actors, solve
from ..scene.constraint_rows import find_constraint
from ._job import BackgroundJob, job_idle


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
        try:
            plan = solve.plan_solve(scene, context.evaluated_depsgraph_get(), selected_only=settings.selected_only)
        except VideoSpritesError as err:
            point_at_error(context, err)
            solve.mark_refused(scene, err)
            raise
        for warning in plan.warnings:
            self.report({"WARNING"}, warning)
        self._live = solve.LiveView(plan)

        def work(progress, cancel, improve):
            return solve.run_solve(plan, progress, cancel, on_snapshot=lambda tracks, total: improve((tracks, total)),
                                   keep_best_on_cancel=True)

        return work

    def improved(self, context, value):
        tracks, total = value
        self._live.show(context.scene, tracks)
        context.window_manager.video_sprites_job.message = f"cost {total:.6g}"

    def tick(self, context):
        self._live.tick(context.scene)

    def failed(self, context, message):
        live = getattr(self, "_live", None)
        if live is not None:
            live.undo(context.scene)
        if message != "cancelled":  # a cancel keeps the last solve as it was; an error refused this one
            solve.mark_refused(context.scene, message)

    def finish(self, context, solution):
        self._live.finish(context.scene, solution)
        stopped = solution.stats.get("stopped")
        for line in solution.unmet:
            self.report({"WARNING"}, f"unmet: {line}")
        head = "stopped early, kept the best so far" if stopped == "cancelled" else "solved"
        self.report({"INFO"}, f"{head}: {len(solution.actors)} actor(s), total cost {solution.total_cost:.6g}"
                              + (f", {len(solution.unmet)} constraint(s) unmet" if solution.unmet else ""))
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_solve,)
