"""Extraction on synthetic footage with ground truth (paper Sections 2, 2.1)."""

import os

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from core.extraction.camera import Camera
from core.errors import Cancelled, VideoSpritesError
from core.extraction.extract import ExtractOptions, extract
from core.extraction.keying import apply_key, fit_key
from core.io.library import load_library
from core.extraction.subjects import find_subjects, subject_alpha
from core.synth.clip import synthesize


@pytest.fixture(scope="module")
def green_clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("green") / "walk.mp4"
    truth = synthesize(out, frames=240, seed=5, size=(640, 480), background="green", masks=True)
    return out, truth


@pytest.fixture(scope="module")
def plate_clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("plate") / "walk.mp4"
    truth = synthesize(out, frames=400, seed=4, size=(640, 480), background="plate", masks=True)
    return out, truth


@pytest.fixture(scope="module")
def green_library(green_clip, tmp_path_factory):
    clip, truth = green_clip
    dest = tmp_path_factory.mktemp("libs") / "walk.lib"
    result = extract(str(clip), str(dest), camera=Camera.from_json(truth["camera"]))
    return load_library(dest), result, truth


def _decoded(path):
    from core.extraction.footage import open_footage
    return [f for _, f in open_footage(str(path)).frames()]


def _iou(a, b):
    a, b = a > 0.5, b > 0.5
    return (a & b).sum() / max((a | b).sum(), 1)


@pytest.mark.slow
@pytest.mark.parametrize("clip_name,kind", [("green_clip", "chroma"), ("plate_clip", "difference")])
def test_soft_alpha_matches_true_mask(clip_name, kind, request):
    clip, truth = request.getfixturevalue(clip_name)
    frames = _decoded(clip)
    masks = np.load(str(clip)[:-4] + ".masks.npy", mmap_mode="r")
    model = fit_key(frames[::4], kind)
    ious, soft = [], []
    for row in truth["frames"]:
        if not row["inside"]:
            continue
        i = row["index"]
        alpha, _, _ = apply_key(model, frames[i])
        subs = find_subjects(alpha, 1, 30)
        assert subs, f"no subject in frame {i}"
        full = np.zeros_like(alpha)
        x0, y0, x1, y1 = subs[0].bbox
        full[y0:y1, x0:x1] = subject_alpha(alpha, subs[0])
        ious.append(_iou(full, masks[i] / 255.0))
        soft.append(np.mean((full > 0.05) & (full < 0.95)) / max(np.mean(full > 0.5), 1e-9))
    assert len(ious) > 30
    assert np.mean(ious) >= 0.9, f"mean IoU {np.mean(ious):.3f}"
    assert np.percentile(ious, 10) >= 0.85
    assert np.mean(soft) > 0.02, "alpha has no soft edge"


def _reference_ground(camera, mask):
    """The paper's ground point computed on the true mask: the ray through the
    lowest silhouette point (bottom edge of the lowest row, at the mean column of
    the bottom 15% of the silhouette)."""
    a = mask > 127
    ys, xs = np.nonzero(a)
    top, bottom = ys.min(), ys.max()
    band = ys >= bottom - max(0.15 * (bottom - top + 1), 1) + 1
    return camera.pixel_to_ground(np.array([xs[band].mean(), bottom + 0.5]))


@pytest.mark.slow
def test_ground_position_within_two_percent_of_walked_extent(green_library, green_clip):
    lib, _, truth = green_library
    clip, _ = green_clip
    cam = Camera.from_json(truth["camera"])
    masks = np.load(str(clip)[:-4] + ".masks.npy", mmap_mode="r")
    ref = np.array([_reference_ground(cam, masks[f]) for f in lib.source_frame])
    err = np.linalg.norm(lib.ground - ref, axis=1)
    walked = np.array([r["ground"] for r in truth["frames"] if r["inside"]])
    extent = np.linalg.norm(np.ptp(walked, axis=0))
    assert extent > 0.5
    assert np.percentile(err, 95) <= 0.02 * extent, f"95% error {np.percentile(err, 95):.4f} m of {extent:.2f} m"
    # and the position follows the creature: displacement correlates with the truth's motion
    truth_g = np.array([truth["frames"][f]["ground"] for f in lib.source_frame])
    assert np.corrcoef(lib.ground[:, 0], truth_g[:, 0])[0, 1] > 0.95


def _cutout_clip(folder, cam, grounds, height=0.5):
    """Frames of a flat cut-out figure standing upright on the ground, facing the camera.

    The figure (``height`` metres tall) is exactly the paper's planar-billboard
    assumption, so after correction its height must not depend on depth.
    """
    import cv2

    th, tw = 200, 120  # texture pixels
    tex = np.zeros((th, tw, 4), np.uint8)
    cv2.ellipse(tex, (60, 40), (26, 32), 0, 0, 360, (40, 60, 200, 255), -1, cv2.LINE_AA)
    cv2.rectangle(tex, (30, 70), (90, 199), (30, 40, 150, 255), -1, cv2.LINE_AA)
    mpt = height / th
    folder.mkdir()
    for k, g in enumerate(grounds):
        g3 = np.array([g[0], g[1], 0.0])
        right = np.append(cam.right_on_ground(np.asarray(g, float)), 0.0)
        corners = np.array([[0, 0], [tw, 0], [tw, th], [0, th]], np.float32)
        world = [g3 + (c[0] - tw / 2) * mpt * right + (th - c[1]) * mpt * np.array([0, 0, 1.0]) for c in corners]
        H = cv2.getPerspectiveTransform(corners, cam.project(np.array(world)).astype(np.float32))
        layer = cv2.warpPerspective(tex, H, cam.image_size, flags=cv2.INTER_AREA)
        frame = np.empty((cam.image_size[1], cam.image_size[0], 3), np.float32)
        frame[:] = (50, 190, 60)
        a = layer[..., 3:].astype(np.float32) / 255
        frame = layer[..., :3] * a + frame * (1 - a)
        cv2.imwrite(str(folder / f"f{k:03d}.png"), frame.astype(np.uint8))


@pytest.mark.parametrize("x", [0.0, -0.6])
def test_billboard_height_independent_of_depth(tmp_path, x):
    from core.synth.scene import synth_camera

    cam = synth_camera((640, 480))
    grounds = [(x, y) for y in np.linspace(-0.4, 1.6, 10)]
    _cutout_clip(tmp_path / "frames", cam, grounds)
    extract(str(tmp_path / "frames"), str(tmp_path / "lib"), camera=cam)
    lib = load_library(tmp_path / "lib")
    assert len(lib) == len(grounds)
    assert_allclose(lib.ground, grounds, atol=0.02)
    depth = cam.depth(np.c_[lib.ground, np.zeros(len(lib))])
    assert depth.max() / depth.min() > 1.3, "the figure should go from near to far"
    # in the footage the apparent height shrinks with depth ...
    import cv2
    raw = []
    for k in range(len(grounds)):
        img = cv2.imread(str(tmp_path / "frames" / f"f{k:03d}.png")).astype(int)
        ys = np.nonzero(((img[..., 1] < img[..., 2] + 20) | (img[..., 1] < img[..., 0] + 20)).any(axis=1))[0]
        raw.append(ys.max() - ys.min() + 1)
    raw = np.array(raw, float)
    assert raw[0] / raw[-1] > 1.25
    # ... while the corrected billboard height stays within 3%, at the true metric height
    a = np.asarray(lib.rgba[..., 3]) > 127
    top = a.any(axis=2).argmax(axis=1)
    corrected = (lib.raster["ground_row"] - top).astype(float)
    assert np.ptp(corrected) / corrected.mean() <= 0.03, corrected
    assert_allclose(lib.size[:, 1], 0.5, rtol=0.05)


def test_border_frames_dropped_and_counted(green_library):
    lib, result, truth = green_library
    outside = {r["index"] for r in truth["frames"] if not r["inside"]}
    assert outside, "the clip should have frames where the creature touches the border"
    assert not outside & set(lib.source_frame.tolist())
    dropped = result.dropped[0]
    assert dropped["border"] + dropped["missing"] >= len(outside) * 0.9
    assert result.kept[0] == len(lib)
    assert lib.manifest["extraction"]["dropped"] == dropped


def test_library_contents(green_library, green_clip):
    from core.io.library import file_sha256

    lib, result, truth = green_library
    assert lib.rgba.shape[1:] == (lib.raster["height"], lib.raster["width"], 4)
    assert lib.manifest["source"]["sha256"] == file_sha256(str(green_clip[0]))
    assert lib.manifest["params"]["key_chosen"] == "chroma"
    # natural successors link consecutive source frames only
    s = lib.successor
    has = s >= 0
    assert_array_equal(lib.source_frame[s[has]], lib.source_frame[has] + 1)
    # displacement is the step to the successor along the run's smoothed ground track:
    # it adds up to the run's travel, with far less frame-to-frame jitter than the raw steps
    raw = lib.ground[s[has]] - lib.ground[has]
    assert_allclose(lib.displacement[has].sum(axis=0), raw.sum(axis=0), atol=0.05)

    def turning(d):
        a = np.arctan2(d[:, 1], d[:, 0])
        return np.median(np.abs(np.angle(np.exp(1j * np.diff(a)))))

    moving = np.linalg.norm(raw, axis=1) > 0.005
    assert turning(lib.displacement[has][moving]) < 0.5 * turning(raw[moving])
    # the shadow is dark where the creature's feet meet the floor: under the ground row
    gr = lib.raster["ground_row"]
    band = np.asarray(lib.shadow[:, gr - 3:gr + 3]).astype(float)
    assert band.mean() > np.asarray(lib.shadow[:, :5]).astype(float).mean() + 5


def test_mirror_doubles_and_flips(green_clip, tmp_path):
    clip, truth = green_clip
    cam = Camera.from_json(truth["camera"])
    extract(str(clip), str(tmp_path / "m.lib"), camera=cam, options=ExtractOptions(mirror=True, stop=60))
    lib = load_library(tmp_path / "m.lib")
    n = len(lib) // 2
    assert len(lib) == 2 * n and lib.mirrored[n:].all() and not lib.mirrored[:n].any()
    assert_array_equal(lib.rgba[n:], lib.rgba[:n, :, ::-1])
    right = cam.right_on_ground(lib.ground[:n])
    d, dm = lib.displacement[:n], lib.displacement[n:]
    assert_allclose(np.sum(dm * right, axis=1), -np.sum(d * right, axis=1), atol=1e-5)
    perp = np.stack([-right[:, 1], right[:, 0]], axis=1)
    assert_allclose(np.sum(dm * perp, axis=1), np.sum(d * perp, axis=1), atol=1e-5)
    s = lib.successor
    assert_array_equal(s[n:][s[:n] >= 0], s[:n][s[:n] >= 0] + n)


def test_existing_library_is_not_overwritten(green_clip, tmp_path):
    clip, truth = green_clip
    dest = tmp_path / "keep.lib"
    dest.mkdir()
    (dest / "precious.txt").write_text("mine")
    with pytest.raises(VideoSpritesError, match="already exists"):
        extract(str(clip), str(dest))
    assert (dest / "precious.txt").read_text() == "mine"
    extract(str(clip), str(dest), camera=Camera.from_json(truth["camera"]),
            options=ExtractOptions(stop=40), overwrite=True)
    assert not (dest / "precious.txt").exists()
    assert len(load_library(dest)) > 0


def test_cancel_leaves_nothing(green_clip, tmp_path):
    clip, truth = green_clip
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 60

    with pytest.raises(Cancelled):
        extract(str(clip), str(tmp_path / "c.lib"), camera=Camera.from_json(truth["camera"]), cancel=cancel)
    assert os.listdir(tmp_path) == []


def test_progress_reported(green_clip, tmp_path):
    clip, truth = green_clip
    seen = []
    extract(str(clip), str(tmp_path / "p.lib"), camera=Camera.from_json(truth["camera"]),
            options=ExtractOptions(stop=50), progress=lambda f, m: seen.append(f))
    assert seen[0] == 0.0 and seen[-1] == 1.0 and np.all(np.diff(seen) >= 0)


@pytest.mark.slow
def test_deterministic(green_clip, tmp_path):
    clip, truth = green_clip
    cam = Camera.from_json(truth["camera"])
    for name in ("a", "b"):
        extract(str(clip), str(tmp_path / name), camera=cam, options=ExtractOptions(stop=40))
    a, b = load_library(tmp_path / "a"), load_library(tmp_path / "b")
    assert_array_equal(a.rgba, b.rgba)
    assert_array_equal(a.ground, b.ground)


@pytest.mark.slow
def test_min_motion_drops_still_frames(plate_clip, tmp_path):
    clip, truth = plate_clip
    stops = [r for r in truth["frames"][:150] if r["state"] == "stop" and r["inside"]]
    assert stops, "the clip's first 150 frames should include a stop"
    cam = Camera.from_json(truth["camera"])
    res = extract(str(clip), str(tmp_path / "mm"), camera=cam, options=ExtractOptions(min_motion=0.08, stop=150))
    lib = load_library(tmp_path / "mm")
    assert res.dropped[0]["still"] >= 0.5 * len(stops)
    speeds = np.linalg.norm(lib.displacement[lib.successor >= 0], axis=1) * lib.fps
    assert np.median(speeds) >= 0.05


@pytest.mark.slow
def test_difference_key_on_plate(plate_clip, tmp_path):
    clip, truth = plate_clip
    res = extract(str(clip), str(tmp_path / "p"), camera=Camera.from_json(truth["camera"]),
                  options=ExtractOptions(stop=200))
    assert res.key == "difference"
    inside = sum(r["inside"] for r in truth["frames"][:200])
    assert res.kept[0] >= 0.9 * inside
