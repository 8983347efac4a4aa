"""Solve from the sidebar: scenes built through the data API, solved by the operator.

The library is the synthetic motion library of the core tests (blank 4 x 4
sprites with real motion and transitions): what is checked is where the
actors go, frame by frame, after the operator keyed them.
"""

import importlib
import json
import math
import os
import time
import types

import numpy as np
import pytest

import bpy

from motion_library import WALK_SPEED, make_tiny_library

pytestmark = pytest.mark.slow


def _mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


def _setup(addon, library, patience=150):
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    _mod(addon, "scene.libraries").add_library(scene, library)
    scene.video_sprites.patience = patience
    scene.video_sprites.seed = 1
    return scene


def _actor(addon, name, location, frames=(1, 150)):
    bpy.context.scene.cursor.location = (location[0], location[1], 0.0)
    assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
    obj = bpy.context.active_object
    obj.name = name
    obj.video_sprites_actor.frame_start, obj.video_sprites_actor.frame_end = frames
    return obj


def _track(obj, frames):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        t = obj.matrix_world.translation
        out.append((t.x, t.y))
    return np.array(out)


def test_an_actor_walks_a_bezier_circle_drawn_for_it(addon, motion_library, tmp_path):
    scene = _setup(addon, motion_library)
    obj = _actor(addon, "walker", (0.2, -0.1))
    radius = 0.8 * 5.0 * WALK_SPEED / (2 * math.pi)
    assert bpy.ops.video_sprites.add_path(shape="CIRCLE", size=radius) == {"FINISHED"}
    path_row = obj.video_sprites_actor.constraints[0]
    assert path_row.kind == "PATH" and path_row.curve is not None
    path_row.tolerance = 0.05

    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    s = obj.video_sprites_actor
    assert s.solved
    frames = range(s.frame_start, s.frame_end + 1)
    track = _track(obj, frames)
    centre = np.array([0.2, -0.1 + radius])
    dist = np.abs(np.linalg.norm(track - centre, axis=1) - radius)
    assert track[0] == pytest.approx([0.2, -0.1], abs=1e-6)  # starts where the object stands
    assert dist.mean() < 0.25 * radius, dist.mean()
    # it went round: the angle about the centre sweeps most of the circle
    ang = np.unwrap(np.arctan2(track[:, 1] - centre[1], track[:, 0] - centre[0]))
    assert ang.max() - ang.min() > 1.5 * math.pi
    # the object's own location stays the artist's start; the track is in delta_location
    assert tuple(obj.location[:2]) == pytest.approx((0.2, -0.1))

    # what the panel shows: one row per term, the path row pointing back at its constraint
    costs = scene.video_sprites.costs
    rows = {c.kind: c for c in costs}
    assert "path" in rows and rows["path"].uid == path_row.uid
    assert scene.video_sprites.total_cost == pytest.approx(sum(c.cost for c in costs), rel=1e-6)
    assert bpy.data.images.get(scene.video_sprites.convergence_image) is not None

    # the sprite shown follows the stored solution frame by frame
    sol = json.loads(bpy.data.texts[scene.video_sprites.solution_text].as_string())
    want = [f["sprite"] for f in sol["actors"][0]["frames"]]
    got = []
    for f in frames:
        scene.frame_set(f)
        got.append(obj.video_sprites_actor.sprite)
    assert got[:len(want)] == want

    # saved and reopened: the solution is there without solving again
    blend = str(tmp_path / "walk.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    bpy.ops.wm.open_mainfile(filepath=blend)
    obj = bpy.data.objects["walker"]
    np.testing.assert_allclose(_track(obj, frames), track, atol=1e-6)
    assert len(bpy.context.scene.video_sprites.costs) == len(rows)


def test_two_actors_cross_and_keep_their_distance(addon, motion_library):
    _setup(addon, motion_library, patience=200)
    left = _actor(addon, "left", (-0.6, 0.0))
    right = _actor(addon, "right", (0.6, 0.0))
    constraint_rows = _mod(addon, "scene.constraint_rows")
    for me, other, goal in ((left, right, (0.6, 0.0)), (right, left, (-0.6, 0.0))):
        row = constraint_rows.add_constraint(me, "LOCATION")
        row.target_mode, row.point, row.at_frame, row.strength, row.tolerance = "POINT", goal, 150, 20.0, 0.2
        row = constraint_rows.add_constraint(me, "AVOID")
        row.other, row.d_min, row.strength = other, 0.3, 200.0
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    frames = range(1, 151)
    a, b = _track(left, frames), _track(right, frames)
    gap = np.linalg.norm(a - b, axis=1)
    assert gap.min() >= 0.3 * 0.9, gap.min()
    # they crossed: each ended nearer the other's start than its own
    assert a[-1, 0] > 0.0 and b[-1, 0] < 0.0


def test_a_follower_keeps_its_offset_in_formation(addon, motion_library):
    _setup(addon, motion_library, patience=200)
    leader = _actor(addon, "leader", (0.0, 0.0))
    assert bpy.ops.video_sprites.add_path(shape="LINE", size=1.2) == {"FINISHED"}
    follower = _actor(addon, "follower", (0.0, 0.4))
    row = _mod(addon, "scene.constraint_rows").add_constraint(follower, "FOLLOW")
    row.leader, row.offset, row.strength, row.tolerance = leader, (0.0, 0.4), 2000.0, 0.04
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    frames = range(1, 151)
    lt, ft = _track(leader, frames), _track(follower, frames)
    err = np.linalg.norm(ft - lt - np.array([0.0, 0.4]), axis=1)
    assert err.mean() < 0.1, err.mean()
    assert lt[-1, 0] > 0.5  # the leader walked its line


def test_solve_refuses_bad_input_and_changes_nothing(addon, motion_library):
    scene = _setup(addon, motion_library)
    obj = _actor(addon, "walker", (0.0, 0.0))
    assert bpy.ops.video_sprites.add_path(shape="LINE", size=1.0) == {"FINISHED"}
    curve = obj.video_sprites_actor.constraints[0].curve
    bpy.data.objects.remove(curve)
    with pytest.raises(RuntimeError, match="walker"):
        bpy.ops.video_sprites.solve()
    assert not obj.video_sprites_actor.solved and len(scene.video_sprites.costs) == 0
    assert obj.animation_data is None or not any(True for _ in _mod(addon, "scene.keyframes").fcurves(obj) or ())

    obj.video_sprites_actor.constraints.remove(0)
    scene.render.fps = 24
    with pytest.raises(RuntimeError, match="24 fps"):
        bpy.ops.video_sprites.solve()
    scene.render.fps = 30
    obj.video_sprites_actor.library = ""
    with pytest.raises(RuntimeError, match="no sprite library"):
        bpy.ops.video_sprites.solve()


def test_exported_spec_solves_on_the_command_line_and_loads_back(addon, motion_library, tmp_path):
    scene = _setup(addon, motion_library)
    obj = _actor(addon, "walker", (0.0, 0.0))
    assert bpy.ops.video_sprites.add_path(shape="LINE", size=1.0) == {"FINISHED"}
    spec_path = tmp_path / "scene.json"
    assert bpy.ops.video_sprites.export_spec(filepath=str(spec_path)) == {"FINISHED"}
    data = json.loads(spec_path.read_text())
    assert data["actors"][0]["name"] == "walker"
    assert not os.path.isabs(data["actors"][0]["library"])  # relative to the JSON
    assert data["constraints"][0]["id"] == obj.video_sprites_actor.constraints[0].uid

    cli = _mod(addon, "cli")
    out = tmp_path / "solution.json"
    assert cli.main(["solve", "--spec", str(spec_path), "-o", str(out), "--quiet"]) == 0
    assert bpy.ops.video_sprites.load_solution(filepath=str(out)) == {"FINISHED"}
    sol = json.loads(out.read_text())
    want = np.array([f["position"] for f in sol["actors"][0]["frames"]])
    frames = [f["frame"] for f in sol["actors"][0]["frames"]]
    np.testing.assert_allclose(_track(obj, frames), want, atol=1e-5)
    assert [c.uid for c in scene.video_sprites.costs if c.kind == "path"] == [data["constraints"][0]["id"]]


def _shell(addon, reports):
    """The Solve operator on BackgroundJob's modal shell, without Blender's event loop (no window
    in background mode): the test starts the job and sends the timer and key events."""
    job_mod = _mod(addon, "operators._job")
    op = _mod(addon, "operators.solve").VIDEO_SPRITES_OT_solve

    class Shell(job_mod.BackgroundJob):
        job_label = op.job_label
        prepare, finish, improved, failed, tick = op.prepare, op.finish, op.improved, op.failed, op.tick

        def report(self, kind, message):
            reports.append((set(kind), message))

    return Shell()


def _event(kind):
    return types.SimpleNamespace(type=kind, value="PRESS")


def test_live_solve_moves_the_actor_and_esc_keeps_the_best_so_far(addon, motion_library):
    scene = _setup(addon, motion_library, patience=100000)  # would run for minutes unless stopped
    obj = _actor(addon, "walker", (0.0, 0.0))
    assert bpy.ops.video_sprites.add_path(shape="CIRCLE", size=0.2) == {"FINISHED"}
    context = bpy.context
    reports = []
    op = _shell(addon, reports)
    op.start_job(context, op.prepare(context))
    assert context.window_manager.video_sprites_job.running
    # timer ticks until an improvement has been keyed onto the actor while the solve goes on (the
    # solve runs for minutes at this patience, so it is still running when the first one comes)
    while not obj.video_sprites_actor.solved:
        assert op._job.running, "the solve ended without a live improvement"
        assert op.modal(context, _event("TIMER")) == {"RUNNING_MODAL"}
        time.sleep(0.05)
    assert op._job.running and scene.video_sprites.total_cost < 0  # live keys, nothing stored yet
    # a click in the viewport passes through; Esc stops
    assert op.modal(context, _event("LEFTMOUSE")) == {"PASS_THROUGH"}
    assert op.modal(context, _event("ESC")) == {"RUNNING_MODAL"}
    assert op._job.join(60)
    assert op.modal(context, _event("TIMER")) == {"FINISHED"}
    assert not context.window_manager.video_sprites_job.running
    assert scene.video_sprites.solve_stopped == "cancelled"
    assert any("kept the best so far" in m for _, m in reports)
    # what is keyed is what is stored: the best so far, not the state at the moment of Esc
    sol = json.loads(bpy.data.texts[scene.video_sprites.solution_text].as_string())
    frames = [f["frame"] for f in sol["actors"][0]["frames"]]
    want = np.array([f["position"] for f in sol["actors"][0]["frames"]])
    np.testing.assert_allclose(_track(obj, frames), want, atol=1e-6)
    assert sol["stats"]["stopped"] == "cancelled"
    # the best of the whole history, not merely no worse than the start
    assert sol["total_cost"] == pytest.approx(min(h[2] for h in sol["history"]), rel=1e-9)
    assert sol["total_cost"] < sol["history"][0][2]


def test_a_refused_solve_leaves_the_last_costs_marked_as_before_it(addon, motion_library, tmp_path):
    scene = _setup(addon, motion_library, patience=60)
    settings = scene.video_sprites
    panel, solve = _mod(addon, "panels.solve_panel"), _mod(addon, "scene.solve")
    motion = settings.libraries[settings.active_library].name
    obj = _actor(addon, "walker", (0.0, 0.0), frames=(1, 60))
    # 2.5 m round in 60 frames, faster than the footage walks: solved, the path unmet
    assert bpy.ops.video_sprites.add_path(shape="CIRCLE", size=0.4) == {"FINISHED"}
    # New Path gave the actor the frames the footage's usual walk takes over the circle; kept to 60 here
    assert obj.video_sprites_actor.max_length > 60
    obj.video_sprites_actor.max_length = 0
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    path = {c.kind: c for c in settings.costs}["path"]
    # the row says what would help, in the panels' words
    assert path.unmet and "the actor's Max Length of about" in path.reason, path.reason
    assert "a slower path" in path.reason and "max_length" not in path.reason, path.reason
    assert panel.costs_heading(settings)[0][0].startswith("Total cost")
    rows = [(c.name, c.cost) for c in settings.costs]

    # The same actor on a library whose walks end within 10 frames: refused before any result.
    tiny = make_tiny_library(str(tmp_path / "tiny"), [])
    obj.video_sprites_actor.library = _mod(addon, "scene.libraries").add_library(scene, tiny.path).name
    with pytest.raises(RuntimeError, match="beam search found no sequence of 60 frames or more"):
        bpy.ops.video_sprites.solve()
    error = bpy.context.window_manager.video_sprites_job.error
    # what to shorten or relax, named as the Sprite Actor and Find Transitions panels name it
    assert "shorten the actor's frame range (Start to End) to " in error, error
    assert "Find Transitions again with a lower Strictness" in error and "--strictness" not in error, error
    # the last solve's rows stay, headed as that solve's and greyed, not as the scene's costs now
    assert [(c.name, c.cost) for c in settings.costs] == rows
    assert settings.solve_stopped.startswith(solve.REFUSED)
    head = [text for text, _ in panel.costs_heading(settings)]
    assert head[0].startswith("From the last solve (total "), head
    said = " ".join(head)
    assert "before this Solve was refused: " in said and "beam search found no sequence" in said, head
    assert not any(t.startswith("Total cost") for t in head)
    # a solve that goes through makes its rows the current ones again
    obj.video_sprites_actor.library = motion
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    assert not settings.solve_stopped.startswith(solve.REFUSED)
    assert panel.costs_heading(settings)[0][0].startswith("Total cost")

