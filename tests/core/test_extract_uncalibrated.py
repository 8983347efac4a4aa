"""Footage without calibration (issue 14): scale from a known length, the side-view
model, and registering a camera that moves."""

import json
import os

import cv2
import numpy as np
import pytest

from core.extraction.camera import Camera, FrameRegistrar, load_camera
from core.errors import VideoSpritesError
from core.extraction.extract import ExtractOptions, extract
from core.io.library import load_library
from core.io.library_writer import LibraryWriter
from core.synth.topdown import render_topdown

from floor_flow import floor_motion, grey_frames, picture_positions
from synth_frames import ground_errors_mm, write_frames

MPP = 0.00125  # the synthetic floor's true scale: 1.25 mm per pixel
ARENA = (0, 120, 320, 120)  # 320 px across the picture: 0.40 m
FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage")


@pytest.fixture(scope="module")
def static_clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("static") / "clip"
    return folder, write_frames(folder, render_topdown(frames=90, metres_per_pixel=MPP))


@pytest.fixture(scope="module")
def static_lib(static_clip, tmp_path_factory):
    folder, truth = static_clip
    dest = tmp_path_factory.mktemp("static_lib") / "lib"
    # no turned copies (the default "auto" makes quarter turns from above): one sprite per frame, to
    # compare with the truth
    res = extract(str(folder), str(dest), options=ExtractOptions(known_length=0.40, between=ARENA, turns=1))
    return load_library(dest), res, truth


@pytest.fixture(scope="module")
def pan_clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pan") / "clip"
    return folder, write_frames(folder, render_topdown(frames=90, metres_per_pixel=MPP, pan=(1.5, -0.5)))


# -- cameras ----------------------------------------------------------------

def test_side_camera_round_trip_and_json(tmp_path):
    cam = Camera((360, 640), metres_per_pixel=0.004, model="side", origin=(180, 520))
    g = cam.pixel_to_ground(np.array([[200.0, 500.0], [100.0, 600.0]]))
    np.testing.assert_allclose(g, [[0.08, 0.0], [-0.32, 0.0]])  # motion across the picture only
    np.testing.assert_allclose(cam.project(np.array([0.08, 0.0, 0.4])), [200.0, 420.0])
    path = tmp_path / "cam.json"
    cam.save(path)
    back = load_camera(path)
    assert back.model == "side" and back.metres_per_pixel == 0.004
    np.testing.assert_allclose(back.origin, (180, 520))
    moved = cam.shifted((-10.0, 4.0))
    np.testing.assert_allclose(moved.pixel_to_ground(np.array([190.0, 524.0])), [0.08, 0.0])
    # the top-down JSON stays as it was when the origin is the centre
    assert "origin" not in Camera((100, 80), metres_per_pixel=0.001).to_json()
    with pytest.raises(VideoSpritesError, match="calibrated camera"):
        Camera((10, 10), K=np.eye(3), R=np.eye(3), t=[0, 0, 1]).shifted((1, 1))


def test_registrar_measures_a_known_subpixel_shift():
    rng = np.random.default_rng(3)
    big = cv2.GaussianBlur(rng.integers(0, 255, (400, 500, 3)).astype(np.uint8), (0, 0), 2.5)
    reg = FrameRegistrar("shift test")
    for k in range(25):
        d = np.array([1.3, 0.6]) * k  # the camera moves by d: the content by -d
        frame = cv2.warpAffine(big, np.float32([[1, 0, -d[0]], [0, 1, -d[1]]]), (320, 240))
        off = reg.update(frame, k)
        np.testing.assert_allclose(off, -d, atol=0.15, err_msg=f"frame {k}")


# -- (1) scale from a known length ------------------------------------------

def test_known_length_sets_the_top_down_scale(static_lib):
    lib, res, truth = static_lib
    cm = res.camera_model
    assert cm["model"] == "topdown"
    assert abs(cm["metres_per_pixel"] / MPP - 1) < 0.02
    assert "known length 0.4 m over 320.0 px" in res.camera_line()
    assert any(line.startswith("camera: top-down, 1.250 mm/px") for line in res.summary())
    # the scale is used: ground positions in metres match the truth within 2% of the walked extent
    err = ground_errors_mm(lib, truth)
    walked = np.array([r["ground"] for r in truth])
    extent = np.linalg.norm(np.ptp(walked, axis=0)) * 1000
    assert np.percentile(err, 95) < 0.02 * extent
    sizes = np.asarray(lib.size)[:, 0]  # the mouse is 36 px = 45 mm long
    assert abs(np.median(sizes) / (36 * MPP) - 1) < 0.1


def test_manifest_names_the_camera_model(static_lib):
    lib, res, _ = static_lib
    with open(os.path.join(res.libraries[0], "manifest.json"), encoding="utf-8") as fh:
        m = json.load(fh)
    assert m["camera_model"]["model"] == "topdown"
    assert m["camera_model"]["scale_from"].startswith("known length")
    assert m["camera_model"]["registered"] is None
    assert abs(m["camera"]["metres_per_pixel"] - MPP) < 1e-9
    assert m["params"]["camera_model_chosen"] == "topdown"
    # a still camera keeps its plate
    assert m["background"] == "background.png"


def test_without_a_scale_the_summary_says_it_was_assumed(static_clip, tmp_path):
    folder, _ = static_clip
    res = extract(str(folder), str(tmp_path / "lib"), options=ExtractOptions(stop=30, turns=1))
    assert res.camera_model["metres_per_pixel"] == 0.001
    assert "assumed" in res.camera_line()


@pytest.mark.parametrize("opts,match", [
    (dict(known_length=0.4, between=(0, 0, 400, 0)), r"\(400, 0\) lies outside the 320x240 picture"),
    (dict(known_length=0.4), "both the length"),
    (dict(known_length=0.4, between=(3, 3, 3, 4)), "at least 2 pixels apart"),
    (dict(known_length=0.4, between=ARENA, scale=0.001), "give one scale"),
    (dict(subject_height=1.7, camera_model="topdown"), "side view"),
])
def test_bad_scale_options_write_nothing(static_clip, tmp_path, opts, match):
    folder, _ = static_clip
    with pytest.raises(VideoSpritesError, match=match):
        extract(str(folder), str(tmp_path / "lib"), options=ExtractOptions(stop=20, **opts))
    assert os.listdir(tmp_path) == []


# -- (3) the side view ------------------------------------------------------

def _side_clip(folder, frames=60, height_px=200):
    """A figure standing upright on a green screen, walking across the picture and bobbing."""
    folder.mkdir()
    for k in range(frames):
        img = np.full((300, 400, 3), (60, 190, 50), np.uint8)
        x = 80 + 3.0 * k
        bob = 6 * np.sin(k / 3.0)
        top = 260 - height_px - bob
        cv2.ellipse(img, (int(x), int(top + 25)), (18, 25), 0, 0, 360, (60, 80, 200), -1, cv2.LINE_AA)
        cv2.rectangle(img, (int(x - 22), int(top + 50)), (int(x + 22), 260), (40, 40, 160), -1, cv2.LINE_AA)
        cv2.imwrite(str(folder / f"f{k:03d}.png"), img)


def test_side_view_chosen_and_height_as_given(tmp_path):
    _side_clip(tmp_path / "side")
    res = extract(str(tmp_path / "side"), str(tmp_path / "lib"), options=ExtractOptions(subject_height=1.8))
    assert res.camera_model["model"] == "side"
    lib = load_library(tmp_path / "lib")
    assert abs(np.median(np.asarray(lib.size)[:, 1]) / 1.8 - 1) < 0.03
    d = np.asarray(lib.displacement)
    assert np.all(d[:, 1] == 0)  # bobbing is not motion over the floor
    mpp = res.camera_model["metres_per_pixel"]
    np.testing.assert_allclose(np.median(d[:, 0]) / mpp, 3.0, rtol=0.05)  # 3 px per frame across
    # told from the footage alone, too
    res2 = extract(str(tmp_path / "side"), str(tmp_path / "lib2"))
    assert res2.camera_model["model"] == "side" and "upright" in res2.camera_model["reason"]


def test_top_down_clip_is_not_taken_for_a_side_view(static_lib):
    _, res, _ = static_lib
    assert res.camera_model["model"] == "topdown" and "upright in only" in res.camera_model["reason"]


# -- (4) a camera that moves ------------------------------------------------

@pytest.mark.slow
def test_panning_camera_registered_within_the_static_accuracy(static_lib, pan_clip, tmp_path):
    s_lib, _, s_truth = static_lib
    folder, truth = pan_clip
    res = extract(str(folder), str(tmp_path / "lib"), options=ExtractOptions(known_length=0.40, between=ARENA,
                                                                               turns=1))
    reg = res.camera_model["registered"]
    assert reg and reg["frames"] == 90
    np.testing.assert_allclose(reg["extent_px"], [1.5 * 89, 0.5 * 89], atol=1.0)
    lib = load_library(tmp_path / "lib")
    err = ground_errors_mm(lib, truth)
    static = ground_errors_mm(s_lib, s_truth)
    assert len(lib) >= 85
    # within the static case's (sub-pixel: 0.08 px) accuracy: registration adds about 0.02 px, and the
    # mosaic background keys the sprite as well as the still camera's median does
    assert np.median(err) < 1.25 * np.median(static), f"median {np.median(err):.3f} mm, static " \
        f"{np.median(static):.3f} mm"
    assert np.percentile(err, 95) < 1.5 * np.percentile(static, 95)
    assert res.camera_model["background"]["kind"] == "mosaic"
    assert res.camera_model["background"]["coverage"] > 0.8
    with open(os.path.join(res.libraries[0], "manifest.json"), encoding="utf-8") as fh:
        m = json.load(fh)
    assert m["camera_model"]["registered"]["motion"] == "translation"
    assert m["background"] is None  # no still plate for a camera that moves


def test_panning_camera_unregistered_is_said_and_wrong(pan_clip, tmp_path):
    folder, truth = pan_clip
    res = extract(str(folder), str(tmp_path / "lib"), options=ExtractOptions(known_length=0.40, between=ARENA,
                                                                               register="off", turns=1))
    assert res.camera_model["moving"] and not res.camera_model["registered"]
    assert "positions follow the camera" in res.camera_line()
    err = ground_errors_mm(load_library(tmp_path / "lib"), truth)
    assert np.median(err) > 20 * MPP * 1000  # the feature matters: without it, tens of pixels off


@pytest.mark.slow
def test_still_subject_under_a_panning_camera_gets_a_still_track(tmp_path):
    write_frames(tmp_path / "clip", render_topdown(frames=60, metres_per_pixel=MPP, pan=(1.0, 0.5), still=True))
    res = extract(str(tmp_path / "clip"), str(tmp_path / "lib"), options=ExtractOptions(register="on", turns=1))
    lib = load_library(tmp_path / "lib")
    g = np.asarray(lib.ground) / 0.001  # pixels of the first frame
    assert len(lib) >= 55
    assert np.max(np.ptp(g, axis=0)) < 1.0, f"track wanders {np.ptp(g, axis=0)} px"
    # while in the picture the mouse moved with the floor
    pic = np.array(list(picture_positions(lib, res.offsets).values()))
    assert np.ptp(pic[:, 0]) > 50 and np.ptp(pic[:, 1]) > 25


def test_textureless_background_cannot_be_registered(tmp_path):
    write_frames(tmp_path / "flat", render_topdown(frames=30, metres_per_pixel=MPP, pan=(1.0, 0.0), textured=False))
    with pytest.raises(VideoSpritesError, match=r"flat: frame \d+: the camera moves but the background has too "
                                                r"little texture") as err:
        extract(str(tmp_path / "flat"), str(tmp_path / "lib"), options=ExtractOptions(register="on"))
    assert "nothing was written" in str(err.value)
    assert not (tmp_path / "lib").exists()


def test_calibrated_camera_refuses_registration(static_clip, tmp_path):
    folder, _ = static_clip
    cam = tmp_path / "cam.json"
    from core.synth.scene import synth_camera
    synth_camera((320, 240)).save(cam)
    with pytest.raises(VideoSpritesError, match="calibrated camera is fixed to the floor"):
        extract(str(folder), str(tmp_path / "lib"), camera=str(cam), options=ExtractOptions(register="on", stop=20))
    assert not (tmp_path / "lib").exists()


# -- real footage -------------------------------------------------------------

def _clip(name):
    path = os.path.abspath(os.path.join(FOOTAGE, name))
    if not os.path.exists(path):
        pytest.skip(f"{path} not present (the shared footage folder is optional)")
    return path


@pytest.mark.slow
@pytest.mark.footage
def test_green_screen_side_view(tmp_path):
    path = _clip("greenscreen_axe_man.mp4")
    res = extract(path, str(tmp_path / "side"), options=ExtractOptions(subject_height=1.75))
    assert res.camera_model["model"] == "side"
    lib = load_library(tmp_path / "side")
    d = np.asarray(lib.displacement)[np.asarray(lib.successor) >= 0]
    assert d[:, 1].std() < d[:, 0].std()  # toward/away varies less than across the picture
    assert abs(np.median(np.asarray(lib.size)[:, 1]) / 1.75 - 1) < 0.03
    # and the footage alone says side view
    auto = extract(path, str(tmp_path / "auto"), options=ExtractOptions(stop=40))
    assert auto.camera_model["model"] == "side"
    # the top-down reading (before this issue) turns bobbing into motion over the floor
    top = extract(path, str(tmp_path / "top"), options=ExtractOptions(camera_model="topdown", turns=1))
    lt = load_library(tmp_path / "top")
    dt = np.asarray(lt.displacement)[np.asarray(lt.successor) >= 0]
    assert top.camera_model["model"] == "topdown" and dt[:, 1].std() > dt[:, 0].std()


@pytest.mark.slow
@pytest.mark.footage
def test_fly_pair_registered_to_the_floor(tmp_path):
    path = _clip("fly_pair.mp4")
    res = extract(path, str(tmp_path / "fly"), options=ExtractOptions(subjects=2, stop=600, smooth=0, turns=1))
    reg = res.camera_model["registered"]
    assert reg and max(reg["extent_px"]) > 300
    assert "registered to the moving background" in res.camera_line()
    off = res.offsets
    # the crop moves smoothly (at most 8.5 px a frame here): the mesh floor repeats, and a registration
    # one period off (65 px at frame 570) would show as a jump
    steps = [np.hypot(*(off[t + 1] - off[t])) for t in range(599)]
    assert max(steps) < 20, f"the floor jumps {max(steps):.1f} px at frame {int(np.argmax(steps)) + 1}"
    # A fly that stands on the floor while the crop moves: told by an independent measure of the floor's
    # motion (Lucas-Kanade corners), its registered track must stay still.
    frames = grey_frames(path, 600)
    libs = [load_library(p) for p in res.libraries]
    pics = [picture_positions(lib, off) for lib in libs]
    grounds = [dict(zip(lib.source_frame.tolist(), np.asarray(lib.ground) / 0.001)) for lib in libs]
    checked, agree, moved = [], [], []
    for t in range(595):
        # windows of 5 frames where the floor moves at least 5 px (the flies rarely stand longer
        # while the crop moves: it follows them)
        if np.hypot(*(off[t + 5] - off[t])) < 5 or not all(t in p and t + 5 in p for p in pics):
            continue
        avoid = [[p[f] for p in pics if f in p] for f in range(t, t + 6)]
        floor = floor_motion(frames, t, 5, avoid)
        if floor is None:
            continue
        agree.append(np.hypot(*(off[t + 5] - off[t] - floor)))
        for pic, g in zip(pics, grounds):
            if np.hypot(*(pic[t + 5] - pic[t] - floor)) < 1.0:  # the fly stood on the floor
                checked.append(np.hypot(*(g[t + 5] - g[t])))
                moved.append(np.hypot(*floor))
    # measured: 394 windows, registration and corners within 0.15 px at the median; 13 windows where
    # a fly stood while the floor moved 5-20 px, its track moving at most 1.01 px
    assert len(agree) >= 100 and np.median(agree) < 0.5, f"registration and corner tracking differ {agree}"
    assert len(checked) >= 5, f"only {len(checked)} windows where the floor moved and a fly stood"
    assert max(checked) < 1.5, f"a standing fly's track moved {np.round(checked, 2)} px (floor {moved})"
    assert np.median(moved) > 5


def test_cli_prints_the_scale_used(static_clip, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    folder, _ = static_clip
    repo = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, str(repo), "extract", str(folder), "-o", str(tmp_path / "lib"), "-q", "--range", "0:30",
           "--known-length", "0.40", "--between", "0,120,320,120"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=str(repo))
    assert r.returncode == 0, r.stderr
    assert "camera: top-down, 1.250 mm/px (known length 0.4 m over 320.0 px)" in r.stdout
    r = subprocess.run(cmd[:-2] + ["--between", "0,120,320"], capture_output=True, text=True, cwd=str(repo))
    assert r.returncode == 1 and "--between '0,120,320'" in r.stderr and len(r.stderr.strip().splitlines()) == 1


# -- turned copies (issue 13) -------------------------------------------------

def test_quarter_turns_give_every_heading_from_above(static_clip, tmp_path):
    folder, _ = static_clip
    res = extract(str(folder), str(tmp_path / "t"), options=ExtractOptions(known_length=0.40, between=ARENA,
                                                                            mirror=True, turns=4, stop=40))
    lib = load_library(tmp_path / "t")
    n = res.kept[0]
    assert len(lib) == 8 * n and res.copies == 8 and lib.manifest["turns"] == 4
    assert f"({8 * n} with turned and mirrored copies)" in " ".join(res.summary())
    w, h, gr = lib.raster["width"], lib.raster["height"], lib.raster["ground_row"]
    assert w == h and gr == h // 2
    d = np.asarray(lib.displacement, np.float64)
    # copy k of sprite i (k * n + i) moves as sprite i turned k quarter turns counter-clockwise
    np.testing.assert_allclose(d[n:2 * n], np.stack([-d[:n, 1], d[:n, 0]], 1), atol=1e-6)
    np.testing.assert_allclose(d[2 * n:3 * n], -d[:n], atol=1e-6)
    np.testing.assert_allclose(d[3 * n:4 * n], np.stack([d[:n, 1], -d[:n, 0]], 1), atol=1e-6)
    # ... and looks it: the image turned about the ground point, which stays on the raster's centre
    a = np.asarray(lib.rgba[:n, ..., 3])
    off = h - 1 - 2 * gr  # np.rot90 turns about the raster's centre, half a pixel from the ground point
    for k, shift in ((1, (-off, 0)), (2, (-off, -off)), (3, (0, -off))):
        turned = np.roll(np.rot90(a, k, axes=(1, 2)), shift, axis=(1, 2))
        np.testing.assert_array_equal(np.asarray(lib.rgba[k * n:(k + 1) * n, ..., 3]), turned)
        # the subject keeps its distance from the ground point
        ys, xs = np.nonzero(np.asarray(lib.rgba[k * n, ..., 3]) > 128)
        y0, x0 = np.nonzero(a[0] > 128)
        assert abs(np.hypot(ys - gr, xs - w // 2).mean() - np.hypot(y0 - gr, x0 - w // 2).mean()) < 0.5
    s = np.asarray(lib.successor)
    for k in range(8):  # runs stay inside their copy
        own = s[k * n:(k + 1) * n]
        assert np.all((own[own >= 0] >= k * n) & (own[own >= 0] < (k + 1) * n))
    assert lib.mirrored[4 * n:].all() and not lib.mirrored[:4 * n].any()


def test_turns_refuse_a_side_view_and_write_nothing(tmp_path):
    with pytest.raises(VideoSpritesError, match="turns must be auto, 1"):
        ExtractOptions(turns=3).validate()
    with pytest.raises(VideoSpritesError, match="side view"):
        ExtractOptions(turns=4, camera_model="side").validate()
    _side_clip(tmp_path / "side")
    with pytest.raises(VideoSpritesError, match="need a view from above.*side view"):
        extract(str(tmp_path / "side"), str(tmp_path / "lib"), options=ExtractOptions(turns=2))
    assert not (tmp_path / "lib").exists()


def test_turned_copies_share_tags_and_need_a_square_raster(tmp_path):
    raster = {"width": 6, "height": 6, "metres_per_pixel": 0.01, "ground_row": 3}
    with LibraryWriter(str(tmp_path / "lib"), raster, 30.0, {"path": "t"}, {}) as w:
        for t in range(5):
            img = np.zeros((6, 6, 4), np.uint8)
            img[3, 3:5] = 255  # the ground pixel and the one east of it
            w.add(img, np.zeros((6, 6), np.uint8), (0.02 * t, 0.0), (0.02, 0.01), t)
        w.finish(turns=4, mirror=True, tags={"still": [4]})
    lib = load_library(tmp_path / "lib")
    assert np.asarray(lib.tags["still"]).tolist() == [4, 9, 14, 19, 24, 29, 34, 39]
    # the pixel east of the ground point turns north, west and south of it; the ground pixel stays
    for k, (r, c) in enumerate([(3, 4), (2, 3), (3, 2), (4, 3)]):
        lit = np.argwhere(np.asarray(lib.rgba[5 * k, ..., 3]) == 255).tolist()
        assert sorted(lit) == sorted([[3, 3], [r, c]]), (k, lit)
    np.testing.assert_allclose(np.asarray(lib.size)[5], [0.01, 0.02])  # a quarter turn swaps width and depth
    with pytest.raises(ValueError, match="square raster"):
        with LibraryWriter(str(tmp_path / "lib2"), dict(raster, width=8), 30.0, {"path": "t"}, {}) as w:
            w.add(np.zeros((6, 8, 4), np.uint8), np.zeros((6, 8), np.uint8), (0.0, 0.0), (0.02, 0.01), 0)
            w.finish(turns=4)
    assert not (tmp_path / "lib2").exists()
