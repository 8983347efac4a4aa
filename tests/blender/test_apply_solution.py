"""Solved tracks as keyframes (apply_tracks), and the stored solution in the .blend."""

import importlib
import json
from types import SimpleNamespace

import numpy as np
import pytest

import bpy

from motion_library import write_tiny_library

SPRITE = "video_sprites_actor.sprite"


def mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


@pytest.fixture
def library(addon, tmp_path):
    path = write_tiny_library(str(tmp_path / "tiny.sprites"), n=30)
    item = bpy.context.scene.video_sprites.libraries.add()
    item.name, item.path = "tiny.sprites", path
    return mod(addon, "scene.libraries").open_library(path)


def make_actor(addon, name, location):
    item = bpy.context.scene.video_sprites.libraries[0]
    return mod(addon, "scene.actors").create_actor(bpy.context, item, name=name, location=location)


def track(name, first=1, n=30, phase=0.0, sprite0=0):
    """A duck-typed solved track: a walk on a circle of radius 1 m, sprites stepping by 1."""
    t = np.arange(n)
    a = phase + 0.1 * t
    return SimpleNamespace(name=name, frames=first + t.astype(np.int64),
                           sprites=((sprite0 + t) % 60).astype(np.int64),
                           positions=np.column_stack([np.cos(a), np.sin(a)]))


def curve(addon, obj, path, index=0):
    return mod(addon, "scene.keyframes").find_fcurve(obj, path, index)


def assert_follows(addon, obj, tr, library, frames):
    scene = bpy.context.scene
    image_to_rgba = mod(addon, "scene.images").image_to_rgba
    preview_image = mod(addon, "scene.actors").preview_image
    for f in frames:
        scene.frame_set(f)
        k = int(np.clip(f - tr.frames[0], 0, len(tr.frames) - 1))  # before/after the track: held
        np.testing.assert_allclose(obj.matrix_world.translation[:2], tr.positions[k], atol=1e-5)
        assert obj.video_sprites_actor.sprite == tr.sprites[k]
        np.testing.assert_array_equal(image_to_rgba(preview_image(obj)), library.rgba[tr.sprites[k]])


def test_apply_tracks_keys_positions_and_sprites(addon, library):
    apply = mod(addon, "scene.apply_solution")
    a = make_actor(addon, "A", (0.5, -0.2, 0.0))
    b = make_actor(addon, "B", (0.0, 0.0, 0.0))
    ta, tb = track("A", first=3), track("B", phase=2.0, sprite0=31, n=12)
    assert apply.apply_tracks(bpy.context.scene, [ta, tb, track("not an actor")]) == [a, b]
    assert a.video_sprites_actor.solved and b.video_sprites_actor.solved
    # the anchor stays where the artist put it; only the deltas are animated
    assert tuple(a.location) == pytest.approx((0.5, -0.2, 0.0))
    for obj, tr in ((a, ta), (b, tb)):
        for path, index in (("delta_location", 0), ("delta_location", 1), (SPRITE, 0)):
            fc = curve(addon, obj, path, index)
            points = fc.keyframe_points
            assert len(points) == len(tr.frames)
            assert {p.interpolation for p in points} == {"CONSTANT"}
            co = np.array([p.co[:] for p in points])
            np.testing.assert_array_equal(co[:, 0], tr.frames)
        assert curve(addon, obj, "delta_location", 2) is None
    assert_follows(addon, a, ta, library, (3, 4, 17, 32, 40, 1))
    assert_follows(addon, b, tb, library, (1, 5, 12, 13))
    # constant: between keys (a subframe) the earlier key holds
    bpy.context.scene.frame_set(10, subframe=0.7)
    np.testing.assert_allclose(a.matrix_world.translation[:2], ta.positions[7], atol=1e-5)


def test_apply_tracks_shows_the_current_frame_at_once(addon, library):
    apply = mod(addon, "scene.apply_solution")
    a = make_actor(addon, "A", (0.0, 0.0, 0.0))
    scene = bpy.context.scene
    scene.frame_set(8)
    tr = track("A", first=1, sprite0=20)
    apply.apply_tracks(scene, [tr])
    # before any frame change: the preview and the object's delta already show frame 8
    np.testing.assert_array_equal(mod(addon, "scene.images").image_to_rgba(
        mod(addon, "scene.actors").preview_image(a)), library.rgba[27])
    np.testing.assert_allclose(a.delta_location[:2], tr.positions[7], atol=1e-6)


def test_applying_again_replaces_the_keys(addon, library):
    apply = mod(addon, "scene.apply_solution")
    a = make_actor(addon, "A", (0.0, 0.0, 0.0))
    scene = bpy.context.scene
    apply.apply_tracks(scene, [track("A", first=1, n=30)])
    scene.frame_set(5)
    second = track("A", first=10, n=20, phase=1.0, sprite0=40)
    apply.apply_tracks(scene, [second])
    for path, index in (("delta_location", 0), ("delta_location", 1), (SPRITE, 0)):
        frames = [p.co[0] for p in curve(addon, a, path, index).keyframe_points]
        assert frames == list(range(10, 30))
    assert len(mod(addon, "scene.keyframes").fcurves(a)) == 3
    # a third apply with the same length reuses the points and still replaces the values
    third = track("A", first=10, n=20, phase=3.0, sprite0=5)
    apply.apply_tracks(scene, [third])
    assert_follows(addon, a, third, library, (5, 10, 21, 29, 35))


def test_a_moved_anchor_keeps_the_objects_own_location(addon, library):
    apply = mod(addon, "scene.apply_solution")
    a = make_actor(addon, "A", (0.0, 0.0, 0.0))
    scene = bpy.context.scene
    tr = track("A", first=1, n=30)
    apply.apply_tracks(scene, [tr])
    scene.frame_set(4)
    a.location = (2.0, 3.0, 0.25)  # the artist drags the actor between solves
    moved = track("A", first=1, n=30, phase=0.5)
    moved.positions = moved.positions + (2.0, 3.0)
    apply.apply_tracks(scene, [moved])
    assert tuple(a.location) == pytest.approx((2.0, 3.0, 0.25))
    np.testing.assert_allclose([p.co[1] for p in curve(addon, a, "delta_location", 0).keyframe_points],
                               moved.positions[:, 0] - 2.0, atol=1e-5)
    assert_follows(addon, a, moved, library, (1, 12, 30))
    scene.frame_set(12)
    assert a.matrix_world.translation[2] == pytest.approx(0.25)


def test_keys_live_in_the_objects_channel_bag(addon, library):
    """Blender 5.0's layered actions: the F-curves belong to the slot the object animates through."""
    apply = mod(addon, "scene.apply_solution")
    a = make_actor(addon, "A", (0.0, 0.0, 0.0))
    # the artist's own key on another channel first: it must survive the solve
    a.scale = (2.0, 2.0, 2.0)
    a.keyframe_insert("scale", frame=1)
    apply.apply_tracks(bpy.context.scene, [track("A")])
    act = a.animation_data.action
    if hasattr(act, "fcurves"):  # Blender 4.2: the legacy list
        curves = act.fcurves
    else:
        from bpy_extras import anim_utils

        assert a.animation_data.action_slot is not None
        curves = anim_utils.action_get_channelbag_for_slot(act, a.animation_data.action_slot).fcurves
    paths = sorted((fc.data_path, fc.array_index) for fc in curves)
    assert paths == [("delta_location", 0), ("delta_location", 1), ("scale", 0), ("scale", 1), ("scale", 2),
                     (SPRITE, 0)]
    assert len(curves.find("delta_location", index=0).keyframe_points) == 30
    bpy.context.scene.frame_set(7)
    assert tuple(a.matrix_world.to_scale()) == pytest.approx((2.0, 2.0, 2.0))


def test_a_malformed_track_names_the_actor_and_keys_nothing(addon, library):
    apply = mod(addon, "scene.apply_solution")
    errors = mod(addon, "core.errors")
    a = make_actor(addon, "A", (0.0, 0.0, 0.0))
    b = make_actor(addon, "B", (0.0, 0.0, 0.0))
    bad = track("B")
    bad.positions = bad.positions[:-1]
    with pytest.raises(errors.VideoSpritesError, match="actor 'B'") as err:
        apply.apply_tracks(bpy.context.scene, [track("A"), bad])
    assert err.value.actor == "B"
    assert a.animation_data is None and b.animation_data is None
    backwards = track("A")
    backwards.frames = backwards.frames[::-1].copy()
    with pytest.raises(errors.VideoSpritesError, match="do not increase"):
        apply.apply_tracks(bpy.context.scene, [backwards])


def test_apply_tracks_takes_actor_solutions(addon, library):
    apply = mod(addon, "scene.apply_solution")
    solution = mod(addon, "core.io.solution_file")
    a = make_actor(addon, "A", (0.1, 0.1, 0.0))
    tr = track("A", n=10)
    sol = solution.ActorSolution("A", library.path, 0, tr.frames, tr.sprites, tr.positions,
                                 np.zeros((10, 2)), np.zeros(10, bool))
    apply.apply_tracks(bpy.context.scene, [sol])
    assert_follows(addon, a, tr, library, (1, 6, 10))


def solution_dict(library, tracks):
    actors = []
    for tr in tracks:
        frames = [{"frame": int(f), "sprite": int(s), "position": p.tolist(), "velocity": [0.0, 0.0],
                   "mirrored": bool(s >= 30)} for f, s, p in zip(tr.frames, tr.sprites, tr.positions)]
        actors.append({"name": tr.name, "library": library.path, "library_index": 0,
                       "first_frame": int(tr.frames[0]), "length": len(frames), "frames": frames})
    return {"format": "video-sprites-solution", "version": 1, "fps": 30.0, "seed": 3, "method": "replace",
            "total_cost": 31.5, "actors": actors,
            "costs": [{"constraint": None, "id": None, "type": "smoothness", "actors": ["A"], "cost": 1.5,
                       "terms": {"smoothness": 1.5}, "measures": {}, "unmet": False, "reason": ""},
                      {"constraint": 0, "id": "c7", "type": "path", "actors": ["A"], "cost": 30.0,
                       "terms": {}, "measures": {}, "unmet": True, "reason": "ends 0.4 m from the path's end"}],
            "unmet": ["constraint 0 (path) of 'A': ends 0.4 m from the path's end"],
            "history": [[0.0, 0, 900.0], [0.5, 10, 120.0], [1.25, 40, 31.5]],
            "stats": {"iterations": 40, "stopped": "patience"}}


def test_store_and_reload_the_solution(addon, library, tmp_path):
    apply = mod(addon, "scene.apply_solution")
    Solution = mod(addon, "core.io.solution_file").Solution
    image_to_rgba = mod(addon, "scene.images").image_to_rgba
    scene = bpy.context.scene
    make_actor(addon, "A", (0.0, 0.0, 0.0))
    sol = Solution.from_dict(solution_dict(library, [track("A", n=10)]))
    assert apply.stored_solution(scene) is None
    text = apply.store_solution(scene, sol, {"c7": ("A", "Walk the loop", "PATH")})
    settings = scene.video_sprites
    assert settings.solution_text == text.name
    assert json.loads(text.as_string()) == sol.to_dict()
    rows = [(c.name, c.kind, c.uid, c.actors, c.cost, c.unmet, c.reason) for c in settings.costs]
    assert rows == [("smoothness of A", "smoothness", "", "A", 1.5, False, ""),
                    ("Walk the loop (A)", "path", "c7", "A", 30.0, True, "ends 0.4 m from the path's end")]
    assert settings.total_cost == pytest.approx(31.5) and settings.solve_stopped == "patience"
    image = bpy.data.images[settings.convergence_image]
    assert image.packed_file is not None
    plot = image_to_rgba(image)
    assert plot.shape[2] == 4 and plot.std() > 0
    back = apply.stored_solution(scene)
    assert back.to_dict() == sol.to_dict() and back.actor("A") == sol.actor("A")
    # storing again replaces the rows and reuses the text and the image
    sol.stats["stopped"] = "cancelled"
    sol.costs = sol.costs[:1]
    sol.history = sol.history[:2]
    apply.store_solution(scene, sol, {})
    first, plot = plot, image_to_rgba(bpy.data.images[settings.convergence_image])
    assert plot.shape == first.shape and not np.array_equal(plot, first)
    assert len(settings.costs) == 1 and settings.solve_stopped == "cancelled"
    assert len(bpy.data.texts) == 1 and len([im for im in bpy.data.images if im.name.startswith("VS Conv")]) == 1
    # everything survives saving and reopening, the plot's pixels too
    path = str(tmp_path / "solved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    assert apply.stored_solution(scene).to_dict() == sol.to_dict()
    np.testing.assert_array_equal(image_to_rgba(bpy.data.images[scene.video_sprites.convergence_image]), plot)
    assert [c.name for c in scene.video_sprites.costs] == ["smoothness of A"]


def test_stored_solution_edited_into_nonsense_is_an_error(addon, library):
    apply = mod(addon, "scene.apply_solution")
    errors = mod(addon, "core.errors")
    scene = bpy.context.scene
    text = bpy.data.texts.new("VS Solution")
    scene.video_sprites.solution_text = text.name
    text.from_string("{not json")
    with pytest.raises(errors.VideoSpritesError, match="not valid JSON"):
        apply.stored_solution(scene)
    text.from_string(json.dumps({"format": "something else"}))
    with pytest.raises(errors.VideoSpritesError, match="not a solution file"):
        apply.stored_solution(scene)


def test_live_updates_skip_actors_whose_track_did_not_change(addon, library):
    apply = mod(addon, "scene.apply_solution")
    a = make_actor(addon, "A", (0.0, 0.0, 0.0))
    b = make_actor(addon, "B", (0.0, 0.0, 0.0))
    scene = bpy.context.scene
    previous = {}
    assert apply.apply_tracks(scene, [track("A"), track("B")], previous=previous) == [a, b]
    # B changed, A did not: only B is keyed again
    moved = track("B", phase=2.0)
    assert apply.apply_tracks(scene, [track("A"), moved], previous=previous) == [b]
    assert_follows(addon, b, moved, library, (1, 15, 30))
    assert_follows(addon, a, track("A"), library, (1, 15, 30))
    # without the dict every track is keyed
    assert apply.apply_tracks(scene, [track("A"), moved]) == [a, b]


def test_a_parented_actor_follows_its_track_in_the_world(addon, library):
    apply = mod(addon, "scene.apply_solution")
    a = make_actor(addon, "A", (0.5, 0.0, 0.0))
    parent = bpy.data.objects.new("rig", None)
    bpy.context.scene.collection.objects.link(parent)
    parent.location, parent.rotation_euler = (3.0, 2.0, 0.0), (0.0, 0.0, 1.0)
    a.parent = parent
    bpy.context.view_layer.update()
    tr = track("A", n=20)
    apply.apply_tracks(bpy.context.scene, [tr])
    assert_follows(addon, a, tr, library, (1, 10, 20))


def test_a_live_update_spreads_preview_images_over_ticks(addon, library):
    apply = mod(addon, "scene.apply_solution")
    preview = mod(addon, "scene.preview")
    objs = [make_actor(addon, n, (0.0, 0.0, 0.0)) for n in ("A", "B", "C")]
    scene = bpy.context.scene
    left = set()
    tracks = [track(o.name, sprite0=10 * i + 5) for i, o in enumerate(objs)]
    apply.apply_tracks(scene, tracks, image_limit=1, left=left)
    assert left == {"B", "C"}  # keyed, their images wait
    assert preview.refresh_left(scene, left, 1) == 1 and left == {"C"}
    assert preview.refresh_left(scene, left, 5) == 1 and left == set()
    for obj, tr in zip(objs, tracks):
        assert_follows(addon, obj, tr, library, (1, 7))
