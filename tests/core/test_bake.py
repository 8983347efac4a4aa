"""Baking a solved actor to a PNG sequence: the shadow composite, the files, re-bakes and failures."""

import json
import os

import cv2
import numpy as np
import pytest
from numpy.testing import assert_array_equal, assert_allclose

from core.playback.bake import (BAKE_JSON, bake_actor, composite_sprite, plate_path, read_bake, track_digest)
from core.errors import Cancelled, VideoSpritesError
from core.io.library import load_library
from core.io.library_writer import LibraryWriter
from core.io.solution_file import ActorSolution

from unwritable import read_only

RASTER = {"width": 6, "height": 8, "metres_per_pixel": 0.05, "ground_row": 6}


def test_composite_shadow_only_is_black_at_the_shadow_opacity():
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[..., :3] = 200  # colour under alpha 0 must not leak
    shadow = np.array([[128, 0]], np.uint8)
    out = composite_sprite(rgba, shadow)
    assert_array_equal(out[0, 0], [0, 0, 0, 128])
    assert_array_equal(out[0, 1], [0, 0, 0, 0])


def test_composite_sprite_only_keeps_the_sprite():
    rgba = np.array([[[10, 120, 250, 255], [40, 80, 160, 100]]], np.uint8)
    out = composite_sprite(rgba, np.zeros((1, 2), np.uint8))
    assert_array_equal(out, rgba)


def test_composite_sprite_over_shadow_by_hand():
    # a_s = 0.5, s = 0.5: a = 0.5 + 0.5 * 0.5 = 0.75, rgb = rgb_s * 0.5 / 0.75
    rgba = np.array([[[240, 120, 60, 255 // 2 + 1]]], np.uint8)  # 128/255
    shadow = np.array([[128]], np.uint8)
    a_s = s = 128 / 255
    a = a_s + s * (1 - a_s)
    out = composite_sprite(rgba, shadow)
    assert out[0, 0, 3] == round(a * 255)
    assert_allclose(out[0, 0, :3], np.array([240, 120, 60]) * a_s / a, atol=0.5)
    # an opaque sprite hides its shadow entirely
    opaque = composite_sprite(np.array([[[1, 2, 3, 255]]], np.uint8), np.array([[255]], np.uint8))
    assert_array_equal(opaque[0, 0], [1, 2, 3, 255])
    # seen over a plate P, the composite is the sprite over (P darkened by the shadow)
    plate = np.array([200.0, 100.0, 50.0])
    direct = np.array([240, 120, 60]) * a_s + plate * (1 - s) * (1 - a_s)
    baked = out[0, 0, :3] * (out[0, 0, 3] / 255) + plate * (1 - out[0, 0, 3] / 255)
    assert_allclose(baked, direct, atol=1.0)


def test_composite_refuses_mismatched_shapes():
    with pytest.raises(VideoSpritesError, match="do not match"):
        composite_sprite(np.zeros((4, 4, 4), np.uint8), np.zeros((4, 5), np.uint8))


def _library(path, n=6):
    h, w = RASTER["height"], RASTER["width"]
    with LibraryWriter(str(path), RASTER, 30.0, {"path": "test"}, {}) as wr:
        for i in range(n):
            rgba = np.zeros((h, w, 4), np.uint8)
            rgba[1:6, 1:5] = (40 * i, 255 - 40 * i, 90, 255)  # opaque body, colour per sprite
            rgba[1, 1] = (250, 250, 250, 64)  # a soft edge pixel
            shadow = np.zeros((h, w), np.uint8)
            shadow[5:8, 0:6] = 150  # the contact shadow band around and below the feet
            wr.add(rgba, shadow, (0.01 * i, 0.0), (0.2, 0.25), i)
        wr.finish()
    return load_library(str(path))


@pytest.fixture
def lib(tmp_path):
    return _library(tmp_path / "lib.sprites")


def _actor(sprites, first=5, name="walker"):
    n = len(sprites)
    frames = np.arange(first, first + n, dtype=np.int64)
    return ActorSolution(name, "lib", 0, frames, np.asarray(sprites, np.int64), np.zeros((n, 2)),
                         np.zeros((n, 2)), np.zeros(n, bool))


def _read_rgba(path):
    return cv2.cvtColor(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGRA2RGBA)


def test_bake_writes_one_straight_alpha_png_per_step(lib, tmp_path):
    folder = tmp_path / "sprites" / "walker"
    (tmp_path / "sprites").mkdir()
    seen = []
    rec = bake_actor(_actor([2, 3, 4, 0]), lib, str(folder), progress=lambda f, m: seen.append(f))
    assert rec.files == ("0001.png", "0002.png", "0003.png", "0004.png")
    assert (rec.first_frame, rec.count, rec.size) == (5, 4, (6, 8))
    assert sorted(os.listdir(folder)) == ["0001.png", "0002.png", "0003.png", "0004.png", BAKE_JSON]
    for file, sprite in zip(rec.files, [2, 3, 4, 0]):
        img = _read_rgba(folder / file)
        assert img.shape == (8, 6, 4)
        assert_array_equal(img, composite_sprite(lib.rgba[sprite], lib.shadow[sprite]))
    # straight alpha: the opaque body keeps its full colour, the shadow is black at its opacity
    img = _read_rgba(folder / "0001.png")
    assert_array_equal(img[3, 2], [80, 175, 90, 255])
    assert_array_equal(img[7, 0], [0, 0, 0, 150])
    assert_array_equal(img[0, 0], [0, 0, 0, 0])
    data = json.loads((folder / BAKE_JSON).read_text())
    assert data["files"] == list(rec.files) and data["first_frame"] == 5 and data["count"] == 4
    assert data["digest"] == track_digest([2, 3, 4, 0], range(5, 9))
    assert read_bake(str(folder)) == rec
    assert seen[-1] == 1.0


def test_bake_with_dissolve_blends_only_the_frame_after_each_jump(lib, tmp_path):
    from core.playback.dissolve import dissolve_jumps
    folder = tmp_path / "walker"
    seq = [2, 3, 0, 1, 1]  # 3 -> 0 jumps (3's successor is 4); 0 -> 1 is natural; 1 -> 1 holds
    rec = bake_actor(_actor(seq), lib, str(folder), dissolve=True)
    plain = [composite_sprite(lib.rgba[k], lib.shadow[k]) for k in seq]
    got = [_read_rgba(folder / f) for f in rec.files]
    for k in (0, 1, 3, 4):
        assert_array_equal(got[k], plain[k])
    expected = dissolve_jumps(plain, seq, lib.successor, lambda k: composite_sprite(lib.rgba[k], lib.shadow[k]))
    assert_array_equal(got[2], expected[2])
    assert not np.array_equal(got[2], plain[2])
    # the even premultiplied blend of sprite 4 (what would have come next) and sprite 0, on the body
    a, b = composite_sprite(lib.rgba[4], lib.shadow[4]), plain[2]
    assert_array_equal(got[2][3, 2, :3], ((a[3, 2, :3].astype(int) + b[3, 2, :3]) / 2 + 0.5).astype(int))
    assert rec.dissolve and read_bake(str(folder)).dissolve
    assert json.loads((folder / BAKE_JSON).read_text())["dissolve"] is True
    # without it, the frames are the sprites as they are
    rec = bake_actor(_actor(seq), lib, str(folder))
    assert_array_equal(_read_rgba(folder / rec.files[2]), plain[2])
    assert not rec.dissolve and not read_bake(str(folder)).dissolve


def test_rebake_removes_only_what_the_last_bake_listed(lib, tmp_path):
    folder = tmp_path / "walker"
    bake_actor(_actor([0, 1, 2, 3, 4]), lib, str(folder))
    (folder / "notes.txt").write_text("keep me")
    (folder / "0042.png").write_bytes(b"artist's own")  # looks like ours but was not listed
    rec = bake_actor(_actor([5, 4], first=1), lib, str(folder))
    assert sorted(os.listdir(folder)) == ["0001.png", "0002.png", "0042.png", BAKE_JSON, "notes.txt"]
    assert (folder / "notes.txt").read_text() == "keep me"
    assert (folder / "0042.png").read_bytes() == b"artist's own"
    assert_array_equal(_read_rgba(folder / "0001.png"), composite_sprite(lib.rgba[5], lib.shadow[5]))
    assert rec.count == 2 and read_bake(str(folder)).first_frame == 1
    # no temporary folder left beside it
    assert sorted(os.listdir(tmp_path)) == ["lib.sprites", "walker"]


def test_rebake_refuses_to_overwrite_a_stranger_file(lib, tmp_path):
    folder = tmp_path / "walker"
    bake_actor(_actor([0]), lib, str(folder))
    (folder / "0002.png").write_bytes(b"mine")
    before = sorted(os.listdir(folder))
    with pytest.raises(VideoSpritesError, match="0002.png"):
        bake_actor(_actor([0, 1, 2]), lib, str(folder))
    assert sorted(os.listdir(folder)) == before and (folder / "0002.png").read_bytes() == b"mine"
    assert sorted(os.listdir(tmp_path)) == ["lib.sprites", "walker"]


def _snapshot(folder):
    return {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder))}


def test_cancelled_bake_leaves_the_old_sequence(lib, tmp_path):
    folder = tmp_path / "walker"
    bake_actor(_actor([0, 1, 2]), lib, str(folder))
    before = _snapshot(folder)
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 2

    with pytest.raises(Cancelled):
        bake_actor(_actor([5, 5, 5, 5, 5]), lib, str(folder), cancel=cancel)
    assert _snapshot(folder) == before
    assert sorted(os.listdir(tmp_path)) == ["lib.sprites", "walker"]


def test_failed_bake_leaves_the_old_sequence(lib, tmp_path, monkeypatch):
    folder = tmp_path / "walker"
    bake_actor(_actor([0, 1, 2]), lib, str(folder))
    before = _snapshot(folder)
    real = cv2.imwrite
    count = []

    def failing(path, img):
        count.append(path)
        return False if len(count) == 3 else real(path, img)

    monkeypatch.setattr(cv2, "imwrite", failing)
    with pytest.raises(VideoSpritesError, match="writing 0003.png"):
        bake_actor(_actor([4, 4, 4, 4]), lib, str(folder))
    assert _snapshot(folder) == before
    assert sorted(os.listdir(tmp_path)) == ["lib.sprites", "walker"]


def test_bake_refuses_bad_input_and_writes_nothing(lib, tmp_path):
    with pytest.raises(VideoSpritesError, match="holds 6"):
        bake_actor(_actor([0, 6]), lib, str(tmp_path / "a"))
    bad = _actor([0, 1])
    bad.frames = np.array([1, 3])
    with pytest.raises(VideoSpritesError, match="not consecutive"):
        bake_actor(bad, lib, str(tmp_path / "a"))
    with pytest.raises(VideoSpritesError, match="does not exist"):
        bake_actor(_actor([0]), lib, str(tmp_path / "missing" / "a"))
    (tmp_path / "f").write_text("")
    with pytest.raises(VideoSpritesError, match="is a file"):
        bake_actor(_actor([0]), lib, str(tmp_path / "f"))
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / BAKE_JSON).write_text("{not json")
    with pytest.raises(VideoSpritesError, match="does not parse"):
        bake_actor(_actor([0]), lib, str(tmp_path / "b"))
    assert sorted(os.listdir(tmp_path)) == ["b", "f", "lib.sprites"]
    assert os.listdir(tmp_path / "b") == [BAKE_JSON]


def test_bake_into_an_unwritable_folder_says_so(lib, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    with read_only(ro):
        with pytest.raises(VideoSpritesError, match="not writable"):
            bake_actor(_actor([0]), lib, str(ro / "walker"))
    assert os.listdir(ro) == []


def test_plate_path_is_the_background_png_when_there_is_one(lib):
    assert plate_path(lib) is None
    cv2.imwrite(os.path.join(lib.path, "background.png"), np.zeros((4, 4, 3), np.uint8))
    assert plate_path(lib) == os.path.join(lib.path, "background.png")
    assert plate_path(lib.path) == plate_path(lib)


@pytest.mark.slow
def test_extraction_saves_the_temporal_median_background_with_the_library(tmp_path):
    from core.extraction.camera import Camera
    from core.extraction.extract import ExtractOptions, extract
    from core.synth.clip import SynthScene, synthesize

    clip = tmp_path / "walk.mp4"
    truth = synthesize(clip, frames=300, seed=4, size=(320, 240), background="plate")
    dest = tmp_path / "walk.sprites"
    extract(str(clip), str(dest), camera=Camera.from_json(truth["camera"]), options=ExtractOptions(mirror=False))
    lib = load_library(str(dest))
    path = plate_path(lib)
    assert path == os.path.join(lib.path, "background.png") and lib.manifest["background"] == "background.png"
    plate = cv2.imread(path)
    true_plate = SynthScene((320, 240), 4, "plate").plate
    assert plate.shape == true_plate.shape
    # the walker (it stops now and then, so a long enough clip) is gone from the median: the floor,
    # up to the video's compression
    diff = cv2.GaussianBlur(np.abs(plate.astype(np.float32) - true_plate[..., :3]).mean(axis=2), (9, 9), 0)
    assert np.mean(diff) < 6.0 and diff.max() < 25.0, (np.mean(diff), diff.max())
    assert sorted(os.listdir(tmp_path)) == ["walk.json", "walk.mp4", "walk.sprites"]
