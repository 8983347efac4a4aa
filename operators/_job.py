"""A modal operator shell around :class:`core.jobs.Job`: a timer, Esc to cancel.

The work runs in a worker thread and touches only numpy/core, never bpy. The
operator's timer polls the job: the latest progress goes to
``WindowManager.video_sprites_job`` and the status bar, improvements to
``improved()``, and the end to ``finish()`` (or ``failed()``), all on the main
thread where bpy may be touched. Esc asks the work to stop; core raises
``Cancelled`` at its next check and nothing is written. Other keys and clicks
pass through, so the artist keeps working in the viewport meanwhile.

Subclasses implement

- ``prepare(context) -> work``: gather bpy data into plain data and return
  ``work(progress, cancel, improve) -> value``; raise ``VideoSpritesError`` to
  refuse with a message;
- ``finish(context, value)``: write the result into the scene;
- optionally ``improved(context, value)`` for each improvement the work hands
  out, and ``failed(context, message)`` to undo what ``improved`` did when the
  work failed or was cancelled (the error is reported for them).

``execute()`` runs the same work synchronously (scripts, ``blender -b``,
tests), with ``improved()`` called for each improvement as it comes.
"""

from ..core.errors import Cancelled, VideoSpritesError
from ..core.jobs import Cancelled as CancelledMessage
from ..core.jobs import Done, Failed, Improved, Job, Progress
from ._report import report_error

__all__ = ["BackgroundJob", "job_idle", "library_job_poll"]

_TIMER_STEP = 0.1  # seconds between polls


def job_idle(cls, context):
    """Poll helper: False (with the reason) while another Video Sprites job runs."""
    if context.window_manager.video_sprites_job.running:
        cls.poll_message_set("Another Video Sprites job is running")
        return False
    return True


def library_job_poll(cls, context):
    """Poll helper: no job running and a sprite library active."""
    if not job_idle(cls, context):
        return False
    settings = context.scene.video_sprites
    if not 0 <= settings.active_library < len(settings.libraries):
        cls.poll_message_set("No sprite library is active; import footage or add a library folder first")
        return False
    return True


def _no_progress(fraction, message=""):
    pass


def _never():
    return False


class BackgroundJob:
    """Mixin for ``bpy.types.Operator`` subclasses; see the module docstring."""

    job_label = "Working"
    _timer = None
    _job = None
    _active = False  # this operator's job holds WindowManager.video_sprites_job

    def prepare(self, context):  # pragma: no cover - abstract
        raise NotImplementedError

    def finish(self, context, value):  # pragma: no cover - abstract
        raise NotImplementedError

    def improved(self, context, value):
        """Called on the main thread for each improvement the work hands out (default: nothing)."""

    def failed(self, context, message):
        """Called on the main thread when the work failed or was cancelled (default: nothing)."""

    def tick(self, context):
        """Called on the main thread at every timer tick while the work runs (default: nothing)."""

    def _refuse(self, context, message):
        """Report an error in the status bar and keep it for the panels until the next run."""
        state = context.window_manager.video_sprites_job
        state.error, state.error_label = message, self.job_label
        return report_error(self, message)

    # -- synchronous ------------------------------------------------------------
    def execute(self, context):
        """Run the work here and now (scripts, ``blender -b``, tests)."""
        context.window_manager.video_sprites_job.error = ""
        try:
            work = self.prepare(context)
        except VideoSpritesError as err:
            return self._refuse(context, str(err))
        try:
            value = work(_no_progress, _never, lambda v: self.improved(context, v))
        except Cancelled:
            return self._end_cancelled(context)
        except VideoSpritesError as err:
            return self._end_failed(context, str(err))
        except BaseException as err:
            # A bug: undo the improvements, then let the caller see the real traceback.
            self.failed(context, f"internal error: {type(err).__name__}: {err}")
            raise
        return self._end_done(context, value)

    # -- modal --------------------------------------------------------------------
    def invoke(self, context, event):
        context.window_manager.video_sprites_job.error = ""
        try:
            work = self.prepare(context)
        except VideoSpritesError as err:
            return self._refuse(context, str(err))
        self.start_job(context, work)
        wm = context.window_manager
        self._timer = wm.event_timer_add(_TIMER_STEP, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 1000)
        return {"RUNNING_MODAL"}

    def start_job(self, context, work):
        """Start ``work`` in its thread and show the job as running (``invoke`` adds the timer)."""
        job = context.window_manager.video_sprites_job
        job.running, job.label, job.progress, job.message = True, self.job_label, 0.0, ""
        self._job = Job(work, name=f"video_sprites:{self.job_label}")
        self._active = True
        self._job.start()
        self._set_status(context, f"{self.job_label} ...  (Esc to cancel)")

    def modal(self, context, event):
        if event.type == "ESC":
            if event.value == "PRESS":
                self._job.cancel()
                context.window_manager.video_sprites_job.message = "cancelling ..."
                self._set_status(context, f"{self.job_label}: cancelling ...")
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        return self.poll_job(context)

    def poll_job(self, context):
        """Take in what the job did since the last poll; the modal's return value."""
        wm = context.window_manager
        state = wm.video_sprites_job
        outcome = {"RUNNING_MODAL"}
        self.tick(context)
        for msg in self._job.poll():
            if isinstance(msg, Progress):
                state.progress = msg.fraction
                if not self._job.cancelled:
                    state.message = msg.message
                    self._set_status(context, f"{self.job_label}: {msg.fraction * 100:.0f}% {msg.message}"
                                              "  (Esc to cancel)")
                if self._timer is not None:
                    wm.progress_update(int(msg.fraction * 1000))
            elif isinstance(msg, Improved):
                try:
                    self.improved(context, msg.value)
                except VideoSpritesError as err:
                    self.report({"WARNING"}, str(err))
            else:
                self._cleanup(context)
                if isinstance(msg, Done):
                    outcome = self._end_done(context, msg.value)
                elif isinstance(msg, Failed):
                    outcome = self._end_failed(context, msg.message)
                else:
                    assert isinstance(msg, CancelledMessage)
                    outcome = self._end_cancelled(context)
        for area in context.screen.areas if context.screen else ():
            if area.type in {"VIEW_3D", "PROPERTIES", "IMAGE_EDITOR"}:
                area.tag_redraw()
        return outcome

    def cancel(self, context):
        """Blender calls this when the operator is torn down (file load, quit)."""
        if self._job is not None:
            self._job.cancel()
            self._job.join(timeout=30)
        if self._active:  # an operator past its job (labelling hotkeys) leaves another job's state alone
            self._cleanup(context)

    # -- endings ------------------------------------------------------------------
    def _end_done(self, context, value):
        try:
            return self.finish(context, value) or {"FINISHED"}
        except VideoSpritesError as err:
            return self._end_failed(context, str(err))

    def _end_failed(self, context, message):
        self.failed(context, message)
        return self._refuse(context, message)

    def _end_cancelled(self, context):
        self.failed(context, "cancelled")
        self.report({"WARNING"}, f"{self.job_label}: cancelled; nothing was written")
        return {"CANCELLED"}

    def _cleanup(self, context):
        self._active = False
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
            wm.progress_end()
        state = wm.video_sprites_job
        state.running = False
        state.message = ""
        self._set_status(context, None)

    @staticmethod
    def _set_status(context, text):
        ws = getattr(context, "workspace", None)
        if ws is not None:
            ws.status_text_set(text)
