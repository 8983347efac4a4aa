"""Label Transitions: judge pairs of sprites, the classifier's least certain first.

A :class:`core.transitions.labelling.LabelSession` per library (features, classifier,
labels) lives in this module while Blender runs. Starting a session (the
features of every sprite) and Retrain (fitting the classifier) take seconds on
a large library, so both run as background jobs (``_job``) with progress; Esc
cancels them. The pair on show is drawn as the image ``VS Transition Pair``:
the four frames ``a, a+1 | b, b+1``, i.e. the pair across the cut ``a -> b+1``
it enables. Accept / Reject (buttons, or A / R while the modal Label
Transitions runs; S skips, T retrains in the background, Esc or Enter ends the
hotkeys) save each label at once to ``LIBRARY/labels.csv``. While a job runs
the session belongs to its worker thread: labelling waits for it.
"""

import bpy
from bpy.props import EnumProperty, FloatProperty

from ..core.errors import VideoSpritesError
from ..core.progress import check_cancel, report
from ..core.transitions.labelling import LabelSession
from ..scene.images import rgba_to_image, show_image
from ..scene.libraries import active_library
from ._job import BackgroundJob, job_idle, library_job_poll
from ._report import report_error, reports_errors

PAIR_IMAGE = "VS Transition Pair"
HOTKEYS = "Label Transitions: A accept, R reject, S skip, T retrain, Esc done"

_sessions = {}


def session_for(path):
    """The running session of library ``path``, or None."""
    return _sessions.get(path)


def _show_pair(context, session):
    state = context.window_manager.video_sprites_transitions
    acc, rej = session.counts
    state.label_library = session.library.path
    state.label_accepted, state.label_rejected = acc, rej
    cv = session.classifier.info.get("cv_accuracy")
    state.label_cv = -1.0 if cv is None else cv
    if session.current is None:
        state.label_a = state.label_b = -1
        state.label_message = "no more candidate pairs"
        return None
    state.label_a, state.label_b = session.current
    state.label_margin = session.margin
    image = rgba_to_image(PAIR_IMAGE, session.strip())
    show_image(context, image)
    a, b = session.current
    state.label_message = (f"may {b} stand in for {a}? (cut {a} -> {b}+1; "
                           f"{'accepted' if session.margin <= 0 else 'rejected'} now)")
    return image


def _session_or_error(context):
    _, path = active_library(context)
    session = _sessions.get(path)
    if session is None:
        raise VideoSpritesError("no labelling session on this library; press Label Transitions first")
    return session


def _retrain_work(session):
    """The work of a retrain: fit, then choose the next pair; a cancel puts the old state back."""

    def work(progress, cancel, improve):
        before = (session.classifier, session.current, session.margin, session._round)
        try:
            report(progress, 0.0, "retraining the classifier")
            check_cancel(cancel)
            clf = session.retrain(cv=True)
            check_cancel(cancel)
            report(progress, 0.9, "choosing the next pair")
            session.next_pair()
            check_cancel(cancel)
        except BaseException:
            session.classifier, session.current, session.margin, session._round = before
            raise
        return clf

    return work


def _report_retrain(op, session, clf):
    cv = clf.info.get("cv_accuracy")
    acc, rej = session.counts
    if not session.trained_on_labels:
        op.report({"WARNING"}, f"{acc} accepted and {rej} rejected: need 2 of each; "
                               "still the classifier learned from the footage")
    else:
        op.report({"INFO"}, f"trained on {acc + rej} labels"
                            + (f"; cross-validated accuracy {cv * 100:.0f}%" if cv is not None else ""))


class VIDEO_SPRITES_OT_label_transitions(BackgroundJob, bpy.types.Operator):
    """Show pairs of sprites to accept or reject, the classifier's least certain first (A / R / S / T, Esc ends)"""

    bl_idname = "video_sprites.label_transitions"
    bl_label = "Label Transitions"
    bl_options = {"REGISTER"}
    job_label = "Label Transitions"

    strictness: FloatProperty(name="Strictness", default=1.0, min=0.01, soft_max=8.0,
                              description="Strictness of the classifier that chooses the pairs")

    @classmethod
    def poll(cls, context):
        return library_job_poll(cls, context)

    # -- BackgroundJob: start (or resume) the session -----------------------------
    def prepare(self, context):
        _, path = active_library(context)
        self._path = path
        session = _sessions.get(path)
        strictness = float(self.strictness)
        if session is not None and session.strictness == strictness and session.current is not None:
            return lambda progress, cancel, improve: session

        def work(progress, cancel, improve):
            made = session
            if made is None or made.strictness != strictness:
                made = LabelSession(path, strictness=strictness, progress=progress, cancel=cancel)
            if made.current is None:
                report(progress, 0.95, "choosing a pair")
                made.next_pair()
            return made

        return work

    def finish(self, context, session):
        _sessions[self._path] = session
        _show_pair(context, session)
        if not getattr(self, "_modal", False):
            return {"FINISHED"}
        # Invoked: the same operator stays on for the A / R / S / T hotkeys.
        self._hotkeys = True
        self._set_status(context, HOTKEYS)
        return {"RUNNING_MODAL"}

    def invoke(self, context, event):
        self._modal, self._hotkeys = True, False
        return BackgroundJob.invoke(self, context, event)

    def modal(self, context, event):
        if not getattr(self, "_hotkeys", False):
            return BackgroundJob.modal(self, context, event)
        if event.value != "PRESS" or event.type not in {"A", "R", "S", "T", "ESC", "RET"}:
            return {"PASS_THROUGH"}
        session = _sessions.get(self._path)
        if event.type in {"ESC", "RET"} or session is None:
            self._set_status(context, None)
            return {"FINISHED"}
        if context.window_manager.video_sprites_job.running:
            # A retrain owns the session until it ends.
            self.report({"INFO"}, "retraining: wait for it to finish (Esc cancels it)")
            return {"RUNNING_MODAL"}
        try:
            if event.type == "A":
                session.label(True)
            elif event.type == "R":
                session.label(False)
            elif event.type == "S":
                session.skip()
            else:
                bpy.ops.video_sprites.retrain_transitions("INVOKE_DEFAULT")
                return {"RUNNING_MODAL"}
        except VideoSpritesError as err:
            report_error(self, err)  # the session goes on: the next key may work
        _show_pair(context, session)
        return {"RUNNING_MODAL"}


class VIDEO_SPRITES_OT_label_pair(bpy.types.Operator):
    """Label the pair on show and show the next one (labels are saved to LIBRARY/labels.csv)"""

    bl_idname = "video_sprites.label_pair"
    bl_label = "Label Pair"
    bl_options = {"REGISTER"}

    action: EnumProperty(name="Action", items=(
        ("ACCEPT", "Accept", "The second sprite may stand in for the first at a cut"),
        ("REJECT", "Reject", "The cut would show"),
        ("SKIP", "Skip", "Show another pair without labelling this one"),
    ))

    @classmethod
    def poll(cls, context):
        return job_idle(cls, context)

    @reports_errors
    def execute(self, context):
        session = _session_or_error(context)
        if self.action == "SKIP":
            session.skip()
        else:
            session.label(self.action == "ACCEPT")
        _show_pair(context, session)
        return {"FINISHED"}


class VIDEO_SPRITES_OT_retrain_transitions(BackgroundJob, bpy.types.Operator):
    """Fit the transition classifier to the labels so far and show its least certain pair"""

    bl_idname = "video_sprites.retrain_transitions"
    bl_label = "Retrain"
    bl_options = {"REGISTER"}
    job_label = "Retrain"

    @classmethod
    def poll(cls, context):
        return job_idle(cls, context)

    def prepare(self, context):
        self._session = _session_or_error(context)
        return _retrain_work(self._session)

    def finish(self, context, clf):
        _show_pair(context, self._session)
        _report_retrain(self, self._session, clf)
        return {"FINISHED"}


class VIDEO_SPRITES_OT_end_labelling(bpy.types.Operator):
    """Close the labelling session of the active library (its labels are already saved)"""

    bl_idname = "video_sprites.end_labelling"
    bl_label = "End Labelling"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return job_idle(cls, context)

    @reports_errors
    def execute(self, context):
        _, path = active_library(context)
        _sessions.pop(path, None)
        state = context.window_manager.video_sprites_transitions
        state.label_library = ""
        state.label_a = state.label_b = -1
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_label_transitions, VIDEO_SPRITES_OT_label_pair, VIDEO_SPRITES_OT_retrain_transitions,
           VIDEO_SPRITES_OT_end_labelling)


def forget_sessions():
    """Drop every labelling session (on unregister)."""
    _sessions.clear()
