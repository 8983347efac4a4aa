"""Import Footage through the operator, as a user (or a script) would run it."""

import importlib
import os

import bpy
import numpy as np
import pytest

from motion_library import write_tiny_library


@pytest.fixture
def clip(addon, tmp_path):
    synth = importlib.import_module(addon.__name__ + ".core.synth.clip")
    out = tmp_path / "walk.mp4"
    synth.synthesize(out, frames=40, seed=2, size=(320, 240))
    return out


def test_import_footage_creates_library_on_scene(addon, clip, tmp_path):
    libdir = tmp_path / "libs"
    result = bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir), mirror=True)
    assert result == {"FINISHED"}
    libs = bpy.context.scene.video_sprites.libraries
    assert len(libs) == 1
    item = libs[0]
    assert item.name == "walk.sprites"
    library = importlib.import_module(addon.__name__ + ".core.io.library")
    lib = library.load_library(item.path)
    assert item.count == len(lib) > 0
    assert lib.mirrored.any()
    # running it again updates the same entry instead of listing it twice
    assert bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir),
                                                overwrite=True) == {"FINISHED"}
    assert len(libs) == 1


def test_import_footage_bad_file_reports_and_writes_nothing(addon, tmp_path):
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"not a video at all" * 100)
    libdir = tmp_path / "libs"
    with pytest.raises(RuntimeError, match="broken.mp4"):
        bpy.ops.video_sprites.import_footage(filepath=str(bad), library_dir=str(libdir / "nested"))
    assert len(bpy.context.scene.video_sprites.libraries) == 0
    # the folders made for the job are taken away again
    assert not libdir.exists()


def test_import_footage_more_subjects_than_the_clip_leaves_nothing(addon, clip, tmp_path):
    libdir = tmp_path / "libs"
    with pytest.raises(RuntimeError, match="3 subjects asked for"):
        bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir), subjects=3)
    assert not libdir.exists()
    assert len(bpy.context.scene.video_sprites.libraries) == 0


def test_import_footage_reimport_selects_the_row_it_updated(addon, clip, tmp_path):
    libdir = tmp_path / "libs"
    assert bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir),
                                                mirror=False) == {"FINISHED"}
    settings = bpy.context.scene.video_sprites
    kept = settings.libraries[0].count
    other = tmp_path / "other.sprites"
    write_tiny_library(str(other), n=10)
    assert bpy.ops.video_sprites.add_library(directory=str(other)) == {"FINISHED"}
    assert settings.active_library == 1
    assert bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir), mirror=True,
                                                overwrite=True) == {"FINISHED"}
    assert [lib.name for lib in settings.libraries] == ["walk.sprites", "other.sprites"]
    assert settings.active_library == 0
    assert settings.libraries[0].count == 2 * kept


@pytest.mark.parametrize("under", [False, True])
def test_import_footage_library_folder_that_is_a_file(addon, clip, tmp_path, under):
    blocker = tmp_path / "libs"
    blocker.write_text("a file, not a folder")
    folder = blocker / "deeper" if under else blocker
    needle = "cannot be created: .* is a file" if under else "is a file, not a folder"
    with pytest.raises(RuntimeError, match=needle) as e:
        bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(folder))
    assert str(folder) in str(e.value)
    assert blocker.read_text() == "a file, not a folder"
    assert sorted(os.listdir(tmp_path)) == ["libs", "walk.json", "walk.mp4"]
    assert len(bpy.context.scene.video_sprites.libraries) == 0


def test_import_footage_keeps_existing_library(addon, clip, tmp_path):
    libdir = tmp_path / "libs"
    existing = libdir / "walk.sprites"
    existing.mkdir(parents=True)
    (existing / "mine.txt").write_text("keep me")
    with pytest.raises(RuntimeError, match="already exists"):
        bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir))
    assert (existing / "mine.txt").read_text() == "keep me"


def test_import_footage_greyed_out_while_a_job_runs(addon):
    wm = bpy.context.window_manager
    wm.video_sprites_job.running = True
    try:
        assert not bpy.ops.video_sprites.import_footage.poll()
    finally:
        wm.video_sprites_job.running = False
    assert bpy.ops.video_sprites.import_footage.poll()


def test_import_footage_camera_model_known_length_and_turns(addon, clip, tmp_path):
    import json

    libdir = tmp_path / "libs"
    assert bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir), mirror=False,
                                                camera_model="topdown", known_length=0.4, turns="4",
                                                between=(0.0, 0.0, 200.0, 0.0)) == {"FINISHED"}
    item = bpy.context.scene.video_sprites.libraries[0]
    with open(os.path.join(bpy.path.abspath(item.path), "manifest.json"), encoding="utf-8") as fh:
        manifest = json.load(fh)
    # quarter-turned copies: the row counts them
    assert manifest["turns"] == 4 and item.count == manifest["count"] == 4 * manifest["count_original"] > 0
    cm = manifest["camera_model"]
    assert cm["model"] == "topdown"
    assert cm["scale_from"] == "known length 0.4 m over 200.0 px"
    assert abs(cm["metres_per_pixel"] - 0.002) < 1e-9  # Blender properties are float32


def test_import_footage_bad_known_length_writes_nothing(addon, clip, tmp_path):
    libdir = tmp_path / "libs"
    with pytest.raises(RuntimeError, match="lies outside the 320x240 picture"):
        bpy.ops.video_sprites.import_footage(filepath=str(clip), library_dir=str(libdir), known_length=0.4,
                                             between=(0.0, 0.0, 900.0, 0.0))
    assert not libdir.exists()
    assert len(bpy.context.scene.video_sprites.libraries) == 0


@pytest.mark.slow
def test_import_footage_with_a_clean_plate_keeps_a_still_subject(addon, tmp_path):
    # a grey mouse that walks for 20 of 150 frames, then sits still (tests/core/test_clean_plate.py)
    from test_clean_plate import FRAMES, write_still_clip

    shots, plate = write_still_clip(str(tmp_path))
    libdir = tmp_path / "libs"
    frame = os.path.join(shots, sorted(os.listdir(shots))[0])
    assert bpy.ops.video_sprites.import_footage(filepath=frame, image_sequence=True, library_dir=str(libdir),
                                                mirror=False, clean_plate=plate) == {"FINISHED"}
    item = bpy.context.scene.video_sprites.libraries[0]
    library = importlib.import_module(addon.__name__ + ".core.io.library").load_library(item.path)
    assert len(library) >= 0.95 * FRAMES
    assert library.manifest["params"]["clean_plate"] == os.path.abspath(plate)
    # both at once is refused before anything is written
    with pytest.raises(RuntimeError, match="not both"):
        bpy.ops.video_sprites.import_footage(filepath=frame, image_sequence=True, library_dir=str(tmp_path / "b"),
                                             clean_plate=plate, clean_plate_frame=3)
    assert not (tmp_path / "b").exists()


def test_summary_notes_name_the_blender_option(addon):
    words = importlib.import_module(addon.__name__ + ".operators.import_footage").blender_words
    options = importlib.import_module(addon.__name__ + ".core.extraction.options")
    note = options.still_subject("difference", False, None, [{"missing": 140}], 150)["note"]
    assert options.CLI_CLEAN_PLATE in note
    said = words(note)
    assert "Clean Plate" in said and "--clean-plate" not in said


def test_oblique_footage_imports_flat_under_its_camera_and_says_how_to_calibrate(addon, clip, tmp_path):
    # The synthetic clip is seen by an elevated, tilted camera (issue 22, item 3): imported with the
    # defaults it is read as oblique, not top-down; no turned copies; the warning in Blender's words.
    import json

    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    op = bpy.ops.video_sprites.import_footage
    assert op.get_rna_type().properties["turns"].default == "auto"
    libdir = tmp_path / "libs"
    assert op(filepath=str(clip), library_dir=str(libdir), mirror=False) == {"FINISHED"}
    item = bpy.context.scene.video_sprites.libraries[0]
    with open(os.path.join(bpy.path.abspath(item.path), "manifest.json"), encoding="utf-8") as fh:
        manifest = json.load(fh)
    cm = manifest["camera_model"]
    assert cm["model"] == "oblique" and manifest["turns"] == 1 and item.count == manifest["count_original"]
    said = importlib.import_module(addon.__name__ + ".operators.import_footage").blender_words(cm["warning"])
    assert "sizes and speeds are unknown" in said
    assert "Calibrate From Markers or Calibrate From Camera, in the Video Sprites sidebar's Calibration box" in said
    assert "--camera" not in said and "calibrate --points" not in said
    # asking for turns is refused in Blender's words, and nothing is written
    with pytest.raises(RuntimeError, match="stands upright") as err:
        op(filepath=str(clip), library_dir=str(tmp_path / "turned"), turns="4")
    assert "set Turns to Auto or None" in str(err.value) and "--turns" not in str(err.value)
    assert not (tmp_path / "turned").exists()
    # Footage Camera: straight down over the picture, so the library's ground points land on its pixels
    scene = bpy.context.scene
    assert bpy.ops.video_sprites.camera_from_file(from_library=True) == {"FINISHED"}
    cam = scene.camera
    assert cam.data.type == "ORTHO" and cam["video_sprites_model"] == "oblique"
    core = importlib.import_module(addon.__name__ + ".core.extraction.camera").Camera.from_json(manifest["camera"])
    lib = importlib.import_module(addon.__name__ + ".core.io.library").load_library(item.path)
    w, h = core.image_size
    for g in np.asarray(lib.ground)[:: max(len(lib) // 5, 1)]:
        q = world_to_camera_view(scene, cam, Vector((float(g[0]), float(g[1]), 0.0)))
        px = np.array([q.x * w - 0.5, (1.0 - q.y) * h - 0.5])
        np.testing.assert_allclose(px, core.project(np.array([g[0], g[1], 0.0])), atol=1e-3)
    actors = importlib.import_module(addon.__name__ + ".scene.actors")
    assert actors.library_lies_flat(lib)
