"""Label Transitions: judge pairs of sprites, the classifier's least certain first.

A :class:`core.labelling.LabelSession` per library (features, classifier,
labels) lives in this module while Blender runs. The pair on show is drawn as
the image ``VS Transition Pair``: the four frames ``a, a+1 | b, b+1``, i.e. the
pair across the cut ``a -> b+1`` it enables. Accept / Reject (buttons, or A / R
while the modal Label Transitions runs; S skips, T retrains, Esc or Enter ends
the hotkeys) save each label at once to ``LIBRARY/labels.csv``.
"""

import numpy as np

import bpy
from bpy.props import EnumProperty, FloatProperty

from ..core.errors import VideoSpritesError
from ..core.labelling import LabelSession
from .find_transitions import _poll, active_library, show_image

PAIR_IMAGE = "VS Transition Pair"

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
    strip = session.strip()
    h, w = strip.shape[:2]
    image = bpy.data.images.get(PAIR_IMAGE)
    if image is None:
        image = bpy.data.images.new(PAIR_IMAGE, width=w, height=h, alpha=True)
    elif tuple(image.size) != (w, h):
        image.scale(w, h)
    # Blender stores rows bottom first, as floats
    image.pixels.foreach_set((strip[::-1].astype(np.float32) / 255.0).ravel())
    image.update()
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


class VIDEO_SPRITES_OT_label_transitions(bpy.types.Operator):
    """Show pairs of sprites to accept or reject, the classifier's least certain first (A / R / S / T, Esc ends)"""

    bl_idname = "video_sprites.label_transitions"
    bl_label = "Label Transitions"
    bl_options = {"REGISTER"}

    strictness: FloatProperty(name="Strictness", default=1.0, min=0.01, soft_max=8.0,
                              description="Strictness of the classifier that chooses the pairs")

    @classmethod
    def poll(cls, context):
        return _poll(cls, context)

    def execute(self, context):
        try:
            _, path = active_library(context)
            session = _sessions.get(path)
            if session is None or session.strictness != self.strictness:
                session = LabelSession(path, strictness=self.strictness)
                _sessions[path] = session
            if session.current is None:
                session.next_pair()
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        _show_pair(context, session)
        return {"FINISHED"}

    def invoke(self, context, event):
        if self.execute(context) != {"FINISHED"}:
            return {"CANCELLED"}
        self._path = active_library(context)[1]
        context.window_manager.modal_handler_add(self)
        self._status(context)
        return {"RUNNING_MODAL"}

    @staticmethod
    def _status(context):
        ws = getattr(context, "workspace", None)
        if ws is not None:
            ws.status_text_set("Label Transitions: A accept, R reject, S skip, T retrain, Esc done")

    def modal(self, context, event):
        if event.value != "PRESS" or event.type not in {"A", "R", "S", "T", "ESC", "RET"}:
            return {"PASS_THROUGH"}
        session = _sessions.get(self._path)
        if event.type in {"ESC", "RET"} or session is None:
            ws = getattr(context, "workspace", None)
            if ws is not None:
                ws.status_text_set(None)
            return {"FINISHED"}
        try:
            if event.type == "A":
                session.label(True)
            elif event.type == "R":
                session.label(False)
            elif event.type == "S":
                session.skip()
            else:
                session.retrain(cv=True)
                session.next_pair()
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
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

    def execute(self, context):
        try:
            session = _session_or_error(context)
            if self.action == "SKIP":
                session.skip()
            else:
                session.label(self.action == "ACCEPT")
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        _show_pair(context, session)
        return {"FINISHED"}


class VIDEO_SPRITES_OT_retrain_transitions(bpy.types.Operator):
    """Fit the transition classifier to the labels so far and show its least certain pair"""

    bl_idname = "video_sprites.retrain_transitions"
    bl_label = "Retrain"
    bl_options = {"REGISTER"}

    def execute(self, context):
        try:
            session = _session_or_error(context)
            clf = session.retrain(cv=True)
            session.next_pair()
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        _show_pair(context, session)
        cv = clf.info.get("cv_accuracy")
        acc, rej = session.counts
        if not session.trained_on_labels:
            self.report({"WARNING"}, f"{acc} accepted and {rej} rejected: need 2 of each; "
                                     "still the classifier learned from the footage")
        else:
            self.report({"INFO"}, f"trained on {acc + rej} labels"
                                  + (f"; cross-validated accuracy {cv * 100:.0f}%" if cv is not None else ""))
        return {"FINISHED"}


class VIDEO_SPRITES_OT_end_labelling(bpy.types.Operator):
    """Close the labelling session of the active library (its labels are already saved)"""

    bl_idname = "video_sprites.end_labelling"
    bl_label = "End Labelling"
    bl_options = {"REGISTER"}

    def execute(self, context):
        try:
            _, path = active_library(context)
        except VideoSpritesError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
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
