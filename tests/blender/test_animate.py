"""``animate SCENE.blend``: the command line's solve, bake, save and render, called in-process.

Scenes are built with the add-on's operators on the synthetic motion library
of the core tests (4 x 4 sprites with real motion and transitions), saved, and
handed to ``cli.main(["animate", ...])`` as a farm would run it. What is
checked is what lands on disk: the saved .blend (reopened), the baked
sequences, the rendered frames, the movie and the contact sheet, and that bad
input and Ctrl-C leave the .blend byte for byte as it was.
"""

import io
import math
import os
import signal

import cv2
import numpy as np
import pytest

import bpy

from motion_library import WALK_SPEED
from tests.blender.conftest import _digest, _mod

pytestmark = pytest.mark.slow

FRAMES = (1, 60)


def _camera(scene):
    from mathutils import Vector

    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.3, -2.5, 1.5)
    cam.rotation_euler = (Vector((0.3, 0.2, 0.0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
    return cam


def make_scene(addon, library, blend, camera=True, patience=150, actors=True):
    """A saved scene: 'walker' on a line, 'other' crossing it while keeping away from it."""
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    scene.frame_start, scene.frame_end = FRAMES
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    _mod(addon, "scene.libraries").add_library(scene, library)
    scene.video_sprites.patience = patience
    scene.video_sprites.seed = 1
    if camera:
        _camera(scene)
    if actors:
        rows = _mod(addon, "scene.constraint_rows")
        for name, at, goal in (("walker", (0.0, 0.0), None), ("other", (0.6, 0.3), (-0.3, 0.3))):
            scene.cursor.location = (at[0], at[1], 0.0)
            assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
            obj = bpy.context.active_object
            obj.name = name
            obj.video_sprites_actor.frame_start, obj.video_sprites_actor.frame_end = FRAMES
            if goal is None:
                assert bpy.ops.video_sprites.add_path(shape="LINE", size=0.8 * 2.0 * WALK_SPEED) == {"FINISHED"}
            else:
                row = rows.add_constraint(obj, "LOCATION")
                row.target_mode, row.point, row.at_frame, row.strength = "POINT", goal, FRAMES[1], 20.0
                row = rows.add_constraint(obj, "AVOID")
                row.other, row.d_min, row.strength = bpy.data.objects["walker"], 0.2, 200.0
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    return str(blend)


def run_animate(addon, capsys, *args):
    rc = _mod(addon, "cli").main(["animate", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def _track(obj, frames):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        t = obj.matrix_world.translation
        out.append((t.x, t.y))
    return np.array(out)


def _leftovers(folder):
    return [n for n in os.listdir(folder) if n.startswith(".")]


def test_animate_solves_bakes_and_saves_the_scene(addon, motion_library, tmp_path, capsys):
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    rc, out, err = run_animate(addon, capsys, blend, "--seed", 2, "--quiet")
    assert rc == 0, err
    # one line per stage as it starts and one as it ends, with its time
    for stage in ("open", "solve", "bake", "save"):
        ends = [line for line in out.splitlines() if line.startswith(f"[{stage}]") and line.endswith(" s)")]
        assert len(ends) == 1, out
    assert "[render]" not in out
    assert _leftovers(tmp_path) == []  # the save's temporary copy is gone

    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    solution = _mod(addon, "scene.apply_solution").stored_solution(scene)
    assert solution is not None and solution.seed == 2
    assert {a.name for a in solution.actors} == {"walker", "other"}
    assert _mod(addon, "scene.bake").bake_state(scene) is None
    for track in solution.actors:
        obj = bpy.data.objects[track.name]
        assert obj.video_sprites_actor.solved and obj.video_sprites_actor.baked
        assert os.path.isfile(tmp_path / "sprites" / track.name / "0001.png")
        # the saved keys are the stored solution
        np.testing.assert_allclose(_track(obj, track.frames), track.positions, atol=1e-4)
    walker = solution.actor("walker")
    assert walker.positions[-1, 0] - walker.positions[0, 0] > 0.3  # it walked its line (+X)


def test_animate_renders_frames_a_movie_and_a_contact_sheet(addon, motion_library, tmp_path, capsys):
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    out_dir = tmp_path / "render"
    rc, out, err = run_animate(addon, capsys, blend, "--render", out_dir, "--frames", "3-6", "--samples", 1,
                               "--engine", "cycles", "--quiet")
    assert rc == 0, err
    for stage in ("render", "movie", "contact sheet"):
        assert any(line.startswith(f"[{stage}]") and line.endswith(" s)") for line in out.splitlines()), out
    frames = sorted(os.listdir(out_dir / "frames"))
    assert frames == ["0003.png", "0004.png", "0005.png", "0006.png"]
    img = cv2.imread(str(out_dir / "frames" / "0004.png"), cv2.IMREAD_UNCHANGED)
    assert img.shape[:2] == (48, 64)
    movie = cv2.VideoCapture(str(out_dir / "animation.mp4"))
    assert movie.isOpened()
    assert int(movie.get(cv2.CAP_PROP_FRAME_COUNT)) == 4
    ok, first = movie.read()
    assert ok and first.shape[:2] == (48, 64)
    movie.release()
    sheet = cv2.imread(str(out_dir / "contact_sheet.png"), cv2.IMREAD_UNCHANGED)
    assert sheet is not None and sheet.shape[1] == 960
    assert f"{out_dir / 'animation.mp4'}" in out


def test_moving_the_path_and_animating_again_follows_it(addon, motion_library, tmp_path, capsys):
    """The demo's promise: move the path (and the actor on it), save, one command re-solves and re-bakes."""
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    assert run_animate(addon, capsys, blend, "--quiet")[0] == 0
    bpy.ops.wm.open_mainfile(filepath=blend)
    before = _mod(addon, "scene.apply_solution").stored_solution(bpy.context.scene).actor("walker")
    walker = bpy.data.objects["walker"]
    curve = walker.video_sprites_actor.constraints[0].curve
    for obj in (walker, curve):
        obj.location.y += 0.5
    bpy.ops.wm.save_mainfile()

    rc, _, err = run_animate(addon, capsys, blend, "--quiet")
    assert rc == 0, err
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    after = _mod(addon, "scene.apply_solution").stored_solution(scene).actor("walker")
    assert after.positions[0] == pytest.approx([0.0, 0.5], abs=1e-5)  # starts where the actor now stands
    assert np.mean(after.positions[:, 1]) - np.mean(before.positions[:, 1]) == pytest.approx(0.5, abs=0.1)
    # what renders is the new track: the keys and the re-baked images agree with it
    assert _mod(addon, "scene.bake").bake_state(scene) is None
    np.testing.assert_allclose(_track(bpy.data.objects["walker"], after.frames), after.positions, atol=1e-4)


def _one_line(err):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_bad_input_is_one_line_and_changes_nothing(addon, motion_library, tmp_path, capsys):
    missing = tmp_path / "nowhere.blend"
    rc, _, err = run_animate(addon, capsys, missing)
    assert rc == 1 and "nowhere.blend" in _one_line(err) and "no such file" in err

    text = tmp_path / "notes.blend"
    text.write_text("not a blend file")
    rc, _, err = run_animate(addon, capsys, text)
    assert rc == 1 and "not a .blend" in _one_line(err)

    rc, _, err = run_animate(addon, capsys, missing, "--frames", "9-3")
    assert rc == 2 and "frames" in _one_line(err)

    empty = make_scene(addon, motion_library, tmp_path / "empty.blend", actors=False)
    digest = _digest(empty)
    rc, out, err = run_animate(addon, capsys, empty, "--quiet")
    assert rc == 1 and "no sprite actor" in _one_line(err)
    assert _digest(empty) == digest and "[solve]" not in out

    bpy.ops.wm.read_homefile(use_empty=True)
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    digest = _digest(blend)
    blocker = tmp_path / "a file"
    blocker.write_text("")
    rc, out, err = run_animate(addon, capsys, blend, "--render", blocker / "out", "--quiet")
    assert rc == 1 and "cannot render" in _one_line(err)
    assert "[solve]" not in out  # found before spending the solve

    rc, out, err = run_animate(addon, capsys, blend, "--samples", 0)
    assert rc == 1 and "--samples" in _one_line(err)
    assert _digest(blend) == digest and _leftovers(tmp_path) == []

    bpy.ops.wm.read_homefile(use_empty=True)
    nocam = make_scene(addon, motion_library, tmp_path / "nocam.blend", camera=False)
    digest = _digest(nocam)
    rc, out, err = run_animate(addon, capsys, nocam, "--render", tmp_path / "out", "--quiet")
    assert rc == 1 and "no camera" in _one_line(err)
    assert _digest(nocam) == digest and not (tmp_path / "out").exists()


def test_a_camera_looking_away_stops_the_render_after_saving_the_solve(addon, motion_library, tmp_path, capsys):
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    cam = bpy.data.objects["Camera"]
    cam.rotation_euler = (math.radians(90.0), 0.0, math.radians(180.0))  # facing away, towards -Y
    bpy.ops.wm.save_mainfile()
    rc, out, err = run_animate(addon, capsys, blend, "--render", tmp_path / "render", "--samples", 1, "--quiet")
    assert rc == 1 and "looks away" in _one_line(err)
    assert not (tmp_path / "render" / "frames").exists()
    # the solve and bake were saved before the render was tried: nothing is lost
    bpy.ops.wm.open_mainfile(filepath=blend)
    assert _mod(addon, "scene.bake").bake_state(bpy.context.scene) is None


def test_ctrl_c_during_the_solve_leaves_the_blend_as_it_was(addon, motion_library, tmp_path, capsys, monkeypatch):
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend", patience=100000)
    digest = _digest(blend)
    solve_layer = _mod(addon, "scene.solve")
    real = solve_layer.solve_animation
    fired = []

    def solve_then_ctrl_c(*args, progress=None, **kwargs):
        # Ctrl-C comes once the solve has reported progress: in the solve stage, whatever the
        # machine's speed (the solve would run for a minute).
        def progress_then_interrupt(fraction, message=""):
            if progress is not None:
                progress(fraction, message)
            if not fired and fraction > 0:
                fired.append(message)
                os.kill(os.getpid(), signal.SIGINT)
        return real(*args, progress=progress_then_interrupt, **kwargs)

    monkeypatch.setattr(solve_layer, "solve_animation", solve_then_ctrl_c)
    previous = signal.getsignal(signal.SIGINT)
    rc, out, err = run_animate(addon, capsys, blend, "--time-limit", 60, "--quiet")
    assert fired
    assert rc == 130, err
    assert "interrupted in the solve stage" in _one_line(err) and "as it was" in err
    assert "[bake]" not in out
    assert _digest(blend) == digest
    assert _leftovers(tmp_path) == [] and not (tmp_path / "sprites").exists()
    assert signal.getsignal(signal.SIGINT) is previous  # the command put Python's handler back


def test_animate_help_lists_its_options(addon, capsys):
    rc, out, _ = run_animate(addon, capsys, "--help")
    assert rc == 0
    for option in ("--render", "--frames", "--seed", "--time-limit", "--samples", "--engine", "--solve",
                   "--no-solve"):
        assert option in out
    assert "Start to End" in out and "Render panel" in out  # the frame range and settings rule
    rc, _, err = run_animate(addon, capsys, "x.blend", "--solve", "--no-solve")
    assert rc == 2 and "not allowed with" in err


def _animate(addon, blend, **kwargs):
    """``animate()`` itself, for its report (what it solved and rendered with)."""
    kwargs.setdefault("stream", io.StringIO())  # its stage lines, apart from those of run_animate
    return _mod(addon, "cli.commands.animate").animate(str(blend), quiet=True, **kwargs)


def _stage_line(out, stage):
    ends = [line for line in out.splitlines() if line.startswith(f"[{stage}]") and line.endswith(" s)")]
    assert len(ends) == 1, out
    return ends[0]


def test_an_unchanged_scene_is_not_solved_again_and_renders_with_the_panels_settings(addon, motion_library,
                                                                                     tmp_path, capsys):
    """The demo's re-render: the saved, solved scene with nothing changed renders as the sidebar shows."""
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    first = _animate(addon, blend)
    assert first.solved and first.saved
    capsys.readouterr()
    # What the sidebar shows: the panel's Cycles at 2 samples, while Blender's own engine says EEVEE (a new
    # file's); the scene's Start-End trimmed to a few frames (the render range, not the actors' frames).
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    settings = scene.video_sprites
    assert settings.render_engine == "CYCLES"  # a new scene's default
    scene.render.engine = _mod(addon, "scene.render").engine_id("EEVEE")
    settings.render_samples = 2
    scene.frame_start, scene.frame_end = 5, 7
    bpy.ops.wm.save_mainfile()
    digest = _digest(blend)

    out_dir = tmp_path / "render"
    rc, out, err = run_animate(addon, capsys, blend, "--render", out_dir, "--quiet")
    assert rc == 0, err
    assert "skipped: the stored solution is current" in _stage_line(out, "solve")
    assert "skipped" in _stage_line(out, "bake") and "skipped" in _stage_line(out, "save")
    assert _digest(blend) == digest  # nothing solved, baked or saved: the .blend is as it was
    line = next(x for x in out.splitlines() if x.startswith("[render] 3 frame(s)"))
    assert "5-7 (scene Start-End)" in line and "Cycles (Render panel) 2 samples (Render panel)" in line
    assert sorted(os.listdir(out_dir / "frames")) == ["0005.png", "0006.png", "0007.png"]

    # The same through the function: its report says it did not solve and what it rendered with.
    bpy.ops.wm.read_homefile(use_empty=True)
    report = _animate(addon, blend, render=str(tmp_path / "again"))
    assert not report.solved and report.why_solved == "the stored solution is current"
    assert report.solution.seed == first.solution.seed
    assert report.render_settings["engine"] == "CYCLES" and report.render_settings["samples"] == 2
    assert report.render_settings["frames"] == (5, 7)
    assert bpy.context.scene.render.engine == "CYCLES"  # what rendered
    # the options still win
    report = _animate(addon, blend, render=str(tmp_path / "eevee"), engine="eevee", samples=1, frames=(6, 6))
    assert not report.solved
    assert report.render_settings == {"engine": "EEVEE", "samples": 1, "frames": (6, 6),
                                      "from": {"engine": "--engine", "samples": "--samples", "frames": "--frames"}}
    # --solve solves the current scene all the same
    report = _animate(addon, blend, solve=True)
    assert report.solved and report.why_solved == "--solve" and report.saved


def test_a_scene_solved_in_the_sidebar_and_saved_is_not_solved_again(addon, motion_library, tmp_path, capsys):
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}  # the Solve button (run here and now)
    assert bpy.ops.video_sprites.bake() == {"FINISHED"}
    bpy.ops.wm.save_mainfile()
    digest = _digest(blend)
    rc, out, err = run_animate(addon, capsys, blend, "--no-solve", "--quiet")
    assert rc == 0, err
    assert "skipped: the stored solution is current" in _stage_line(out, "solve")
    assert _digest(blend) == digest

    # A solution loaded from a file carries no spec: it is not current for the scene.
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    store = _mod(addon, "scene.apply_solution")
    store.store_solution(scene, store.stored_solution(scene))
    assert store.stored_spec_parts(scene) is None
    bpy.ops.wm.save_mainfile()
    rc, _, err = run_animate(addon, capsys, blend, "--no-solve", "--quiet")
    assert rc == 1 and "no stored solution made from this scene" in _one_line(err)


def test_moving_the_path_curve_solves_again_and_no_solve_refuses_it(addon, motion_library, tmp_path, capsys):
    blend = make_scene(addon, motion_library, tmp_path / "scene.blend")
    rc, _, err = run_animate(addon, capsys, blend, "--no-solve", "--quiet")  # never solved
    assert rc == 1 and "--no-solve" in _one_line(err) and "no stored solution" in err
    assert _animate(addon, blend).solved

    bpy.ops.wm.open_mainfile(filepath=blend)
    walker = bpy.data.objects["walker"]
    row = walker.video_sprites_actor.constraints[0]
    row.curve.location.y += 0.3  # only the curve: the actor stays where it was
    name = row.name  # the row itself is gone once animate opens the file
    bpy.ops.wm.save_mainfile()
    digest = _digest(blend)
    rc, out, err = run_animate(addon, capsys, blend, "--no-solve", "--quiet")
    line = _one_line(err)
    assert rc == 1 and "not current" in line and f"constraint {name!r} of actor 'walker' changed" in line
    assert "actor 'other'" not in line  # only what changed is named
    assert _digest(blend) == digest and _leftovers(tmp_path) == [] and "[bake]" not in out

    # the seed counts as part of the spec, and the messages say both changes
    rc, _, err = run_animate(addon, capsys, blend, "--no-solve", "--seed", 5, "--quiet")
    assert rc == 1 and "the Seed (1 -> 5)" in _one_line(err) and "walker" in err
    assert _digest(blend) == digest

    report = _animate(addon, blend)
    assert report.solved and f"constraint {name!r} of actor 'walker' changed" in report.why_solved
    assert report.saved
    # solved for the moved curve: current now
    assert not _animate(addon, blend, solve=False).solved
