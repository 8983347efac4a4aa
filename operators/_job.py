"""A modal operator base for long work: a worker thread, a timer, Esc to cancel.

The worker runs a plain function that touches only numpy/core (never bpy). It
reports ``(fraction, message)`` through a queue; the operator's timer drains the
queue, updates the WindowManager progress and the status bar, and, when the
worker is done, calls ``finish(result)`` on the main thread, where bpy may be
touched. Esc or right-click sets the cancel flag; core raises ``Cancelled`` at
its next check and nothing is written.

Subclasses implement ``prepare(context) -> callable(progress, cancel)`` (gather
bpy data into plain data here; return the work) and ``finish(context, result)``.
"""

import queue
import threading
import traceback


from ..core.errors import Cancelled, VideoSpritesError


class BackgroundJob:
    """Mixin for ``bpy.types.Operator`` subclasses; see the module docstring."""

    job_label = "Working"
    _timer = None

    def prepare(self, context):  # pragma: no cover - abstract
        raise NotImplementedError

    def finish(self, context, result):  # pragma: no cover - abstract
        raise NotImplementedError

    # -- running ----------------------------------------------------------
    def execute(self, context):
        """Run synchronously (scripts, ``blender -b``, tests)."""
        try:
            work = self.prepare(context)
            result = work(None, None)
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return self.finish(context, result) or {"FINISHED"}

    def invoke(self, context, event):
        try:
            work = self.prepare(context)
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self._queue = queue.Queue()
        self._cancel = threading.Event()
        self._outcome = None

        def progress(fraction, message=""):
            self._queue.put(("progress", fraction, message))

        def run():
            try:
                self._outcome = ("ok", work(progress, self._cancel.is_set))
            except Cancelled:
                self._outcome = ("cancelled", None)
            except VideoSpritesError as err:
                self._outcome = ("error", str(err))
            except Exception:  # a bug: keep Blender alive and show it
                self._outcome = ("error", "internal error:\n" + traceback.format_exc())
            self._queue.put(("done", 1.0, ""))

        job = context.window_manager.video_sprites_job
        job.running, job.label, job.progress = True, self.job_label, 0.0
        self._thread = threading.Thread(target=run, name=f"video_sprites:{self.bl_idname}", daemon=True)
        self._thread.start()
        self._timer = context.window_manager.event_timer_add(0.1, window=context.window)
        context.window_manager.modal_handler_add(self)
        context.window_manager.progress_begin(0, 1000)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" or (event.type == "RIGHTMOUSE" and event.value == "PRESS"):
            self._cancel.set()
            self._set_status(context, f"{self.job_label}: cancelling ...")
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        done = False
        job = context.window_manager.video_sprites_job
        while True:
            try:
                kind, fraction, message = self._queue.get_nowait()
            except queue.Empty:
                break
            if kind == "done":
                done = True
            else:
                job.progress = fraction
                context.window_manager.progress_update(int(fraction * 1000))
                self._set_status(context, f"{self.job_label}: {fraction * 100:.0f}% {message}  (Esc to cancel)")
        for area in context.screen.areas if context.screen else ():
            if area.type in {"VIEW_3D", "PROPERTIES"}:
                area.tag_redraw()
        if not done:
            return {"RUNNING_MODAL"}
        self._cleanup(context)
        status, value = self._outcome
        if status == "cancelled":
            self.report({"WARNING"}, f"{self.job_label}: cancelled; nothing was written")
            return {"CANCELLED"}
        if status == "error":
            self.report({"ERROR"}, value)
            return {"CANCELLED"}
        return self.finish(context, value) or {"FINISHED"}

    def cancel(self, context):
        """Blender calls this when the operator is torn down (file load, quit)."""
        self._cancel.set()
        self._thread.join(timeout=30)
        self._cleanup(context)

    def _cleanup(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
            wm.progress_end()
        wm.video_sprites_job.running = False
        self._set_status(context, None)

    @staticmethod
    def _set_status(context, text):
        ws = getattr(context, "workspace", None)
        if ws is not None:
            ws.status_text_set(text)
