"""The one solve path (``scene.solve``: plan, run, apply) and the one bake-folder rule.

The Solve button and ``animate`` both plan from the scene, run core's
optimizer and apply the result through :mod:`scene.solve`, and both bake into
the scene's Bake Folder. Scenes are built with the add-on's operators on the
synthetic motion library of the core tests.
"""

import os
import threading

import numpy as np
import pytest

import bpy

from motion_library import WALK_SPEED
from tests.blender.conftest import _digest, _mod

pytestmark = pytest.mark.slow

FRAMES = (1, 40)


def _scene(addon, library, blend=None, patience=60):
    """One actor, 'walker', on a line; saved to ``blend`` when given."""
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    scene.frame_start, scene.frame_end = FRAMES
    if blend is not None:
        bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    _mod(addon, "scene.libraries").add_library(scene, library)
    scene.video_sprites.patience = patience
    scene.video_sprites.seed = 1
    scene.cursor.location = (0.0, 0.0, 0.0)
    assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
    obj = bpy.context.active_object
    obj.name = "walker"
    obj.video_sprites_actor.frame_start, obj.video_sprites_actor.frame_end = FRAMES
    assert bpy.ops.video_sprites.add_path(shape="LINE", size=0.8 * 1.3 * WALK_SPEED) == {"FINISHED"}
    if blend is not None:
        bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    return scene, obj


def _untouched(addon, scene, *objs):
    assert len(scene.video_sprites.costs) == 0 and not scene.video_sprites.solution_text
    for obj in objs:
        assert not obj.video_sprites_actor.solved
        assert not list(_mod(addon, "scene.keyframes").fcurves(obj) or ())


def test_plan_names_the_follow_loop_and_changes_nothing(addon, motion_library):
    solve = _mod(addon, "scene.solve")
    errors = _mod(addon, "core.errors")
    rows = _mod(addon, "scene.constraint_rows")
    scene, walker = _scene(addon, motion_library)
    scene.cursor.location = (0.0, 0.4, 0.0)
    assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
    wing = bpy.context.active_object
    wing.name = "wing"
    wing.video_sprites_actor.frame_start, wing.video_sprites_actor.frame_end = FRAMES
    ahead = rows.add_constraint(wing, "FOLLOW", name="Ahead")
    ahead.leader, ahead.offset = walker, (0.0, 0.4)
    back = rows.add_constraint(walker, "FOLLOW", name="Back")
    back.leader, back.offset = wing, (0.0, -0.4)
    frame = scene.frame_current

    with pytest.raises(errors.VideoSpritesError) as err:
        solve.plan_solve(scene)
    assert "a loop ('walker' follows 'wing' follows 'walker')" in str(err.value)
    assert (err.value.actor, err.value.constraint_id) == ("wing", ahead.uid)
    assert scene.frame_current == frame
    _untouched(addon, scene, walker, wing)

    # the button says the same, makes the row at fault the active one, and keys nothing
    bpy.context.view_layer.objects.active = walker
    with pytest.raises(RuntimeError, match=r"'walker' follows 'wing' follows 'walker'"):
        bpy.ops.video_sprites.solve()
    assert bpy.context.view_layer.objects.active == wing
    assert wing.video_sprites_actor.constraints[wing.video_sprites_actor.active_constraint] == ahead
    _untouched(addon, scene, walker, wing)

    back.enabled = False
    plan = solve.plan_solve(scene)
    assert plan.objects == ("walker", "wing") and ahead.uid in plan.sources
    assert [a.name for a in plan.spec.actors] == ["walker", "wing"]


def test_plan_refuses_selected_only_without_a_selection(addon, motion_library):
    solve = _mod(addon, "scene.solve")
    scene, walker = _scene(addon, motion_library)
    walker.select_set(False)
    with pytest.raises(_mod(addon, "core.errors").VideoSpritesError, match="no sprite actor is selected"):
        solve.plan_solve(scene, selected_only=True)
    walker.select_set(True)
    assert solve.plan_solve(scene, selected_only=True).objects == ("walker",)


def test_run_needs_no_blender_and_apply_keys_stores_and_unbakes(addon, motion_library, tmp_path):
    solve = _mod(addon, "scene.solve")
    scene, walker = _scene(addon, motion_library, blend=tmp_path / "scene.blend", patience=30)
    plan = solve.plan_solve(scene, seed=4)
    # the plan is plain data: the run goes in a worker thread as the Solve button runs it
    out = {}
    worker = threading.Thread(target=lambda: out.setdefault("solution", solve.run_solve(plan)))
    worker.start()
    worker.join(300)
    solution = out["solution"]
    assert solution.seed == 4 and [a.name for a in solution.actors] == ["walker"]
    _untouched(addon, scene, walker)  # nothing in the scene until apply

    bake = _mod(addon, "scene.bake")
    assert solve.apply_solve(scene, plan, solution) == [walker]
    assert walker.video_sprites_actor.solved
    stored = _mod(addon, "scene.apply_solution").stored_solution(scene)
    assert stored.actor("walker") == solution.actor("walker")
    bake.bake_scene(scene)
    assert walker.video_sprites_actor.baked
    solve.apply_solve(scene, plan, solution)  # a new solve shows the preview again; the files stay
    assert not walker.video_sprites_actor.baked
    assert os.path.isfile(tmp_path / "sprites" / "walker" / "0001.png")


def test_animate_and_the_bake_button_bake_into_the_scenes_bake_folder(addon, motion_library, tmp_path, capsys):
    blend = tmp_path / "scene.blend"
    scene, walker = _scene(addon, motion_library, blend=blend, patience=30)
    scene.video_sprites.bake_folder = "//baked"
    bpy.ops.wm.save_mainfile()
    assert _mod(addon, "cli").main(["animate", str(blend), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "[bake] image sequences into //baked" in out
    assert os.path.isfile(tmp_path / "baked" / "walker" / "0001.png")
    assert not (tmp_path / "sprites").exists()

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    bake = _mod(addon, "scene.bake")
    walker = bpy.data.objects["walker"]
    assert bake.baked_folder(walker) == str(tmp_path / "baked" / "walker")
    before = sorted(os.listdir(tmp_path / "baked" / "walker"))
    # the Bake button writes the same folder, the same files
    assert bpy.ops.video_sprites.bake() == {"FINISHED"}
    assert bake.baked_folder(walker) == str(tmp_path / "baked" / "walker")
    assert sorted(os.listdir(tmp_path / "baked" / "walker")) == before
    assert not (tmp_path / "sprites").exists()
    assert bake.bake_state(bpy.context.scene) is None


def test_animate_refuses_a_bake_folder_it_cannot_write_before_solving(addon, motion_library, tmp_path, capsys):
    blend = tmp_path / "scene.blend"
    scene, _ = _scene(addon, motion_library, blend=blend)
    scene.video_sprites.bake_folder = str(tmp_path / "missing" / "sprites")
    bpy.ops.wm.save_mainfile()
    digest = _digest(blend)
    assert _mod(addon, "cli").main(["animate", str(blend), "--quiet"]) == 1
    captured = capsys.readouterr()
    assert "cannot bake into" in captured.err and "does not exist" in captured.err
    assert "[solve]" not in captured.out  # found before spending the solve
    assert _digest(blend) == digest


def test_the_button_and_animate_solve_alike(addon, motion_library, tmp_path, capsys):
    """One path: the same scene and seed give the same tracks from the Solve button and from animate."""
    blend = tmp_path / "scene.blend"
    scene, walker = _scene(addon, motion_library, blend=blend, patience=30)
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    apply_solution = _mod(addon, "scene.apply_solution")
    button = apply_solution.stored_solution(scene).actor("walker")

    assert _mod(addon, "cli").main(["animate", str(blend), "--quiet"]) == 0
    capsys.readouterr()
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    animated = apply_solution.stored_solution(bpy.context.scene).actor("walker")
    np.testing.assert_array_equal(animated.sprites, button.sprites)
    np.testing.assert_allclose(animated.positions, button.positions)
