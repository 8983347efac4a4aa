"""The Libraries list through its operators: add a folder, remove, relink, match the frame rate."""

import importlib
import os
import types

import numpy as np
import pytest

import bpy

from motion_library import write_tiny_library


def scene_mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.scene.{name}")


def rows():
    settings = bpy.context.scene.video_sprites
    return [(item.name, item.path, item.count) for item in settings.libraries], settings.active_library


def write_library_at(addon, dest, fps, n=4):
    """A few blank sprites at frame rate ``fps`` (the add-on's own writer)."""
    writer = importlib.import_module(addon.__name__ + ".core.io.library_writer").LibraryWriter
    raster = {"width": 8, "height": 8, "metres_per_pixel": 0.01, "ground_row": 6}
    with writer(str(dest), raster, fps, {"path": "blank"}, {}) as w:
        for t in range(n):
            w.add(np.zeros((8, 8, 4), np.uint8), np.zeros((8, 8), np.uint8), (0.01 * t, 0.0), (0.1, 0.1), t)
        w.finish(mirror=False)
    return str(dest)


@pytest.fixture
def two_libraries(addon, tmp_path):
    return (str(write_tiny_library(str(tmp_path / "cat.sprites"), n=30)),
            str(write_tiny_library(str(tmp_path / "dog.sprites"), n=20)))


def test_add_library_lists_it_and_readding_selects_its_row(addon, two_libraries):
    cat, dog = two_libraries
    assert bpy.ops.video_sprites.add_library(directory=cat + os.sep) == {"FINISHED"}
    assert bpy.ops.video_sprites.add_library(directory=dog) == {"FINISHED"}
    assert rows() == ([("cat.sprites", cat, 60), ("dog.sprites", dog, 40)], 1)
    # adding a listed folder again makes no second row; its row becomes the active one
    assert bpy.ops.video_sprites.add_library(directory=cat) == {"FINISHED"}
    assert rows() == ([("cat.sprites", cat, 60), ("dog.sprites", dog, 40)], 0)


@pytest.mark.parametrize("make, needle", [
    (lambda p: p.mkdir(), "manifest"),                      # an empty folder
    (lambda p: None, "no such folder|does not exist|not found"),  # nothing there
    (lambda p: (p.mkdir(), (p / "manifest.json").write_text("{broken")), "manifest"),
])
def test_a_folder_that_is_no_library_is_refused_and_the_list_stays(addon, two_libraries, tmp_path, make, needle):
    cat, _ = two_libraries
    assert bpy.ops.video_sprites.add_library(directory=cat) == {"FINISHED"}
    before = rows()
    wrong = tmp_path / "not_a_library"
    make(wrong)
    with pytest.raises(RuntimeError, match=needle) as e:
        bpy.ops.video_sprites.add_library(directory=str(wrong))
    assert "not_a_library" in str(e.value)
    assert rows() == before
    # relinking to it is refused the same way
    with pytest.raises(RuntimeError, match=needle):
        bpy.ops.video_sprites.relink_library(directory=str(wrong))
    assert rows() == before


def test_paths_are_stored_relative_once_the_blend_is_saved(addon, two_libraries, tmp_path):
    cat, dog = two_libraries
    assert bpy.ops.video_sprites.add_library(directory=cat) == {"FINISHED"}
    assert bpy.context.scene.video_sprites.libraries[0].path == cat  # unsaved file: absolute
    assert bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "project.blend")) == {"FINISHED"}
    # the row added before the first save is made relative by the save itself
    assert bpy.context.scene.video_sprites.libraries[0].path == "//cat.sprites"
    assert bpy.ops.video_sprites.add_library(directory=dog) == {"FINISHED"}
    item = bpy.context.scene.video_sprites.libraries[1]
    assert item.path == "//dog.sprites"
    assert scene_mod(addon, "libraries").library_abspath(item) == dog
    moved = tmp_path / "elsewhere" / "cat.sprites"
    moved.parent.mkdir()
    os.rename(cat, moved)
    assert bpy.ops.video_sprites.relink_library(index=0, directory=str(moved)) == {"FINISHED"}
    assert bpy.context.scene.video_sprites.libraries[0].path == "//elsewhere/cat.sprites"


def test_remove_takes_the_row_off_and_keeps_the_files(addon, two_libraries):
    cat, dog = two_libraries
    for path in (cat, dog):
        assert bpy.ops.video_sprites.add_library(directory=path) == {"FINISHED"}
    bpy.context.scene.video_sprites.active_library = 0
    assert bpy.ops.video_sprites.remove_library() == {"FINISHED"}
    assert rows() == ([("dog.sprites", dog, 40)], 0)
    assert os.path.isfile(os.path.join(cat, "manifest.json"))
    assert bpy.ops.video_sprites.remove_library(index=0) == {"FINISHED"}
    assert rows() == ([], 0)
    assert os.path.isfile(os.path.join(dog, "manifest.json"))
    assert not bpy.ops.video_sprites.remove_library.poll()
    assert not bpy.ops.video_sprites.relink_library.poll()
    assert not bpy.ops.video_sprites.match_frame_rate.poll()
    bpy.context.scene.video_sprites.libraries.add()
    with pytest.raises(RuntimeError, match="no sprite library is selected"):
        bpy.ops.video_sprites.remove_library(index=3)
    assert len(bpy.context.scene.video_sprites.libraries) == 1


def test_relink_a_moved_library_keeps_the_name_actors_use(addon, two_libraries, tmp_path):
    cat, dog = two_libraries
    for path in (cat, dog):
        assert bpy.ops.video_sprites.add_library(directory=path) == {"FINISHED"}
    obj = bpy.data.objects.new("walker", None)
    bpy.context.scene.collection.objects.link(obj)
    obj.video_sprites_actor.is_actor = True
    obj.video_sprites_actor.library = "cat.sprites"
    libraries = scene_mod(addon, "libraries")
    moved = str(tmp_path / "moved.sprites")
    os.rename(cat, moved)
    errors = importlib.import_module(addon.__name__ + ".core.errors")
    with pytest.raises(errors.VideoSpritesError, match="relink it"):
        libraries.actor_library(obj)
    # the folder of another row is refused: two rows on one folder would confuse the actors
    with pytest.raises(RuntimeError, match="already listed as 'dog.sprites'"):
        bpy.ops.video_sprites.relink_library(index=0, directory=dog)
    assert bpy.ops.video_sprites.relink_library(index=0, directory=moved) == {"FINISHED"}
    assert rows() == ([("cat.sprites", moved, 60), ("dog.sprites", dog, 40)], 0)
    item, lib = libraries.actor_library(obj)
    assert item.name == "cat.sprites" and os.path.normpath(lib.path) == moved and len(lib) == 60


def test_match_frame_rate_sets_the_scene_to_the_library(addon, tmp_path):
    ntsc = write_library_at(addon, tmp_path / "ntsc.sprites", 30000 / 1001)
    pal = write_library_at(addon, tmp_path / "pal.sprites", 25.0)
    for path in (ntsc, pal):
        assert bpy.ops.video_sprites.add_library(directory=path) == {"FINISHED"}
    render = bpy.context.scene.render
    render.fps, render.fps_base = 24, 1.0
    # the active library (pal) by default
    assert bpy.ops.video_sprites.match_frame_rate() == {"FINISHED"}
    assert (render.fps, render.fps_base) == (25, 1.0)
    assert bpy.ops.video_sprites.match_frame_rate(library="ntsc.sprites") == {"FINISHED"}
    assert render.fps == 30 and render.fps / render.fps_base == pytest.approx(30000 / 1001, rel=1e-6)
    with pytest.raises(RuntimeError, match="no library named 'ghost'"):
        bpy.ops.video_sprites.match_frame_rate(library="ghost")
    assert render.fps == 30


def test_panel_has_add_remove_relink_beside_the_list_and_shows_the_job_message(addon, two_libraries):
    panel = importlib.import_module(addon.__name__ + ".panels.main_panel")
    log = []

    class Layout:
        def __getattr__(self, method):
            def call(*args, **kwargs):
                log.append((method, args, kwargs))
                return Layout()
            return call

    context = bpy.context
    assert bpy.ops.video_sprites.add_library(directory=two_libraries[0]) == {"FINISHED"}
    job = context.window_manager.video_sprites_job
    job.running, job.label, job.progress, job.message = True, "Find Transitions", 0.5, "stage 2"
    try:
        panel.VSPRITES_PT_main.draw(types.SimpleNamespace(layout=Layout()), context)
    finally:
        job.running, job.message = False, ""
    names = [c[0] for c in log]
    ops = [c[1][0] for c in log if c[0] == "operator"]
    at = names.index("template_list")
    assert ops[:3] == ["video_sprites.add_library", "video_sprites.remove_library", "video_sprites.relink_library"]
    assert names.index("operator") > at  # beside it, after the list in the same row
    assert "video_sprites.match_frame_rate" in ops
    assert ("label", (), {"text": "stage 2"}) in log
