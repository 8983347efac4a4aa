"""Find Transitions and Label Transitions through their operators, on a tiny library."""

import importlib
import json
import os
import threading
import types

import numpy as np
import pytest

import bpy

from motion_library import write_tiny_library


def core(addon, name):
    return importlib.import_module(f"{addon.__name__}.core.{name}")


def write_library(addon, dest, n=30):
    # The library format is the add-on's own; the repo's core writes the same files.
    return str(write_tiny_library(str(dest), n=n))


@pytest.fixture
def library(addon, tmp_path):
    path = write_library(addon, tmp_path / "tiny.sprites")
    libs = bpy.context.scene.video_sprites.libraries
    item = libs.add()
    item.name, item.path, item.count = "tiny.sprites", path, 60
    bpy.context.scene.video_sprites.active_library = 0
    return path


def test_find_transitions_writes_them_and_loads_the_picture(addon, library):
    assert bpy.ops.video_sprites.find_transitions(strictness=1.0) == {"FINISHED"}
    lib = core(addon, "io.library").load_library(library)
    costs, info = core(addon, "io.transition_store").load_transitions(lib)
    state = bpy.context.window_manager.video_sprites_transitions
    assert state.library_path == os.path.normpath(library)
    assert state.transitions == info["stats"]["transitions"] > 0
    assert state.natural == info["stats"]["natural"] == 58
    image = bpy.data.images[state.image_name]
    png = os.path.join(library, "transitions", "structure.png")
    assert os.path.normpath(bpy.path.abspath(image.filepath)) == os.path.normpath(png)
    assert image.size[0] == 512 and image.has_data
    # running again reloads the same image instead of adding another
    assert bpy.ops.video_sprites.find_transitions(strictness=2.0) == {"FINISHED"}
    assert len([im for im in bpy.data.images if im.name.startswith("VS Transitions")]) == 1
    assert bpy.ops.video_sprites.show_transitions() == {"FINISHED"}


def test_find_transitions_without_any_reports_and_keeps_the_old_ones(addon, library):
    assert bpy.ops.video_sprites.find_transitions() == {"FINISHED"}
    jpath = os.path.join(library, "transitions", "transitions.json")
    before = open(jpath, "rb").read()
    with pytest.raises(RuntimeError, match="no transitions: lower strictness or add footage"):
        bpy.ops.video_sprites.find_transitions(strictness=1e6)
    assert open(jpath, "rb").read() == before


def test_find_transitions_on_a_missing_library(addon, library, tmp_path):
    bpy.context.scene.video_sprites.libraries[0].path = str(tmp_path / "gone")
    with pytest.raises(RuntimeError, match="no such folder"):
        bpy.ops.video_sprites.find_transitions()


def test_find_transitions_needs_an_active_library(addon):
    assert not bpy.ops.video_sprites.find_transitions.poll()
    assert not bpy.ops.video_sprites.label_transitions.poll()


def test_label_transitions_accept_reject_retrain(addon, library):
    assert bpy.ops.video_sprites.label_transitions() == {"FINISHED"}
    state = bpy.context.window_manager.video_sprites_transitions
    a, b = state.label_a, state.label_b
    assert 0 <= a < 60 and 0 <= b < 60 and a != b
    image = bpy.data.images["VS Transition Pair"]
    assert tuple(image.size) == (4 * 32 + 6, 32)
    # the strip holds the sprites a, a+1 | b, b+1, drawn bottom row first
    strip = core(addon, "transitions.labelling").cut_strip(core(addon, "io.library").load_library(library), a, b)
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    got = pixels.reshape(32, 4 * 32 + 6, 4)[::-1]
    np.testing.assert_allclose(got, strip / 255.0, atol=1 / 255)

    labels_csv = os.path.join(library, "labels.csv")
    verdicts = []
    for k in range(6):
        verdicts.append((state.label_a, state.label_b, k % 2 == 0))
        assert bpy.ops.video_sprites.label_pair(action="ACCEPT" if k % 2 == 0 else "REJECT") == {"FINISHED"}
    rows = open(labels_csv).read().split()
    assert rows[0] == "i,j,acceptable" and len(rows) == 7
    saved = {tuple(int(v) for v in r.split(",")) for r in rows[1:]}
    assert saved == {(i, j, int(ok)) for i, j, ok in verdicts}
    assert (state.label_accepted, state.label_rejected) == (3, 3)
    before = (state.label_a, state.label_b)
    assert bpy.ops.video_sprites.label_pair(action="SKIP") == {"FINISHED"}
    assert (state.label_a, state.label_b) != before
    assert len(open(labels_csv).read().split()) == 7

    assert bpy.ops.video_sprites.retrain_transitions() == {"FINISHED"}
    assert 0 <= state.label_cv <= 1
    # Find Transitions now trains on the saved labels
    assert bpy.ops.video_sprites.find_transitions() == {"FINISHED"}
    info = json.load(open(os.path.join(library, "transitions", "transitions.json")))
    assert info["classifier"]["training"]["source"] == "labels"
    assert info["params"]["labels"] == labels_csv
    assert bpy.ops.video_sprites.end_labelling() == {"FINISHED"}
    with pytest.raises(RuntimeError, match="no labelling session"):
        bpy.ops.video_sprites.label_pair(action="ACCEPT")


class _Layout:
    """Records what a panel draws (there is no UI region in background mode)."""

    def __init__(self, log):
        self.log = log

    def label(self, text="", icon="NONE"):
        self.log.append(("label", text))

    def operator(self, idname, text="", icon="NONE"):
        self.log.append(("operator", idname))
        return type("Props", (), {})()

    def column(self, align=False):
        return self

    def row(self, align=False):
        return self

    def box(self):
        return self


def test_transitions_panel_shows_counts_and_the_pair(addon, library):
    panel_mod = importlib.import_module(addon.__name__ + ".panels.transitions_panel")
    assert bpy.ops.video_sprites.find_transitions() == {"FINISHED"}
    assert bpy.ops.video_sprites.label_transitions() == {"FINISHED"}
    log = []
    fake = type("Panel", (), {"layout": _Layout(log)})()
    panel_mod.VSPRITES_PT_transitions.draw(fake, bpy.context)
    state = bpy.context.window_manager.video_sprites_transitions
    texts = [t for kind, t in log if kind == "label"]
    assert f"Transitions kept: {state.transitions}" in texts
    assert any(t.startswith(f"Pair {state.label_a} / {state.label_b}") for t in texts)
    ops = [t for kind, t in log if kind == "operator"]
    assert ops.count("video_sprites.label_pair") == 3 and "video_sprites.retrain_transitions" in ops


def operators_mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.operators.{name}")


def shell(addon, module, class_name, **props):
    """The operator's prepare/finish on BackgroundJob's modal shell, without Blender's event loop.

    Background mode has no window for a timer or a modal handler, so the test
    plays Blender's part: it starts the job and sends the events.
    """
    job_mod = operators_mod(addon, "_job")
    op = getattr(operators_mod(addon, module), class_name)
    reports = []

    class Shell(job_mod.BackgroundJob):
        job_label = op.job_label
        prepare = op.prepare
        finish = op.finish
        improved = op.improved
        failed = op.failed

        def report(self, kind, message):
            reports.append((set(kind), message))

    made = Shell()
    for key, value in props.items():
        setattr(made, key, value)
    return made, reports


def event(kind, value="PRESS"):
    return types.SimpleNamespace(type=kind, value=value)


def second_library(addon, tmp_path):
    path = write_library(addon, tmp_path / "other.sprites", n=20)
    libs = bpy.context.scene.video_sprites.libraries
    item = libs.add()
    item.name, item.path, item.count = "other.sprites", path, 40
    return path


def test_find_transitions_result_goes_to_the_library_it_started_on(addon, library, tmp_path):
    other = second_library(addon, tmp_path)
    context = bpy.context
    op, reports = shell(addon, "find_transitions", "VIDEO_SPRITES_OT_find_transitions",
                        strictness=1.0, use_labels=True, seed=0)
    op.start_job(context, op.prepare(context))
    assert context.window_manager.video_sprites_job.running
    # a right-click (a context menu in the viewport) passes through and does not cancel
    assert op.modal(context, event("RIGHTMOUSE")) == {"PASS_THROUGH"}
    assert not op._job.cancelled
    # the artist picks another library while the job runs
    context.scene.video_sprites.active_library = 1
    assert op._job.join(60)
    assert op.modal(context, event("TIMER")) == {"FINISHED"}
    state = context.window_manager.video_sprites_transitions
    assert state.library_path == os.path.normpath(library)
    assert os.path.isfile(os.path.join(library, "transitions", "transitions.json"))
    assert not os.path.exists(os.path.join(other, "transitions"))
    image = bpy.data.images[state.image_name]
    assert os.path.normpath(bpy.path.abspath(image.filepath)) == os.path.join(library, "transitions",
                                                                              "structure.png")
    assert not context.window_manager.video_sprites_job.running
    assert any("transitions" in msg for kind, msg in reports if kind == {"INFO"})


def test_esc_cancels_a_job_and_nothing_is_written(addon, library):
    context = bpy.context
    op, reports = shell(addon, "find_transitions", "VIDEO_SPRITES_OT_find_transitions",
                        strictness=1.0, use_labels=True, seed=0)
    work = op.prepare(context)
    started, release = threading.Event(), threading.Event()

    def gated(progress, cancel, improve):
        progress(0.05, "waiting")
        started.set()
        assert release.wait(30)
        return work(progress, cancel, improve)  # core sees the cancel at its first check

    op.start_job(context, gated)
    assert started.wait(30)
    assert op.modal(context, event("TIMER")) == {"RUNNING_MODAL"}
    job = context.window_manager.video_sprites_job
    assert (job.progress, job.message) == (pytest.approx(0.05), "waiting")
    assert op.modal(context, event("ESC")) == {"RUNNING_MODAL"}
    assert op._job.cancelled
    release.set()
    assert op._job.join(60)
    assert op.modal(context, event("TIMER")) == {"CANCELLED"}
    assert reports[-1] == ({"WARNING"}, "Find Transitions: cancelled; nothing was written")
    assert not os.path.exists(os.path.join(library, "transitions"))
    assert not job.running and job.message == ""


def test_label_session_and_retrain_run_as_jobs(addon, library):
    context = bpy.context
    op, _ = shell(addon, "label_transitions", "VIDEO_SPRITES_OT_label_transitions", strictness=1.0)
    op.start_job(context, op.prepare(context))
    # labelling waits while the session is being made in the worker
    assert not bpy.ops.video_sprites.label_pair.poll()
    assert not bpy.ops.video_sprites.retrain_transitions.poll()
    assert op._job.join(60)
    assert op.modal(context, event("TIMER")) == {"FINISHED"}
    state = context.window_manager.video_sprites_transitions
    assert state.label_library == os.path.normpath(library) and state.label_a >= 0
    for k in range(4):
        assert bpy.ops.video_sprites.label_pair(action="ACCEPT" if k % 2 else "REJECT") == {"FINISHED"}

    session = operators_mod(addon, "label_transitions").session_for(os.path.normpath(library))
    old = session.classifier
    retrain, reports = shell(addon, "label_transitions", "VIDEO_SPRITES_OT_retrain_transitions")
    retrain.start_job(context, retrain.prepare(context))
    assert retrain._job.join(60)
    assert retrain.modal(context, event("TIMER")) == {"FINISHED"}
    assert session.classifier is not old and session.trained_on_labels
    assert 0 <= state.label_cv <= 1
    assert reports[-1][0] == {"INFO"} and reports[-1][1].startswith("trained on 4 labels")


def test_a_cancelled_retrain_keeps_the_session_as_it_was(addon, library):
    assert bpy.ops.video_sprites.label_transitions() == {"FINISHED"}
    label_mod = operators_mod(addon, "label_transitions")
    session = label_mod.session_for(os.path.normpath(library))
    before = (session.classifier, session.current, session.margin)
    calls = []

    def cancel():  # Esc arrives while the classifier is being fitted
        calls.append(None)
        return len(calls) > 1

    work = label_mod._retrain_work(session)
    with pytest.raises(core(addon, "errors").Cancelled):
        work(lambda f, m="": None, cancel, lambda v: None)
    assert len(calls) == 2  # it got past the first check: retrain ran, then was undone
    assert (session.classifier, session.current, session.margin) == before
