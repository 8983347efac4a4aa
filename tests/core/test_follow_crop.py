"""A camera that follows and turns with the subject (issue 22, item 3): the centred, aligned crops that
animal trackers export are refused with what to use instead; a crop that only follows (a translation), a
still camera and a panning one are not."""

import os

import cv2
import numpy as np
import pytest

from core.errors import VideoSpritesError
from core.extraction.extract import ExtractOptions, extract
from core.extraction.follow import TURN_DEG_PER_FRAME, check_turning, measure_turning
from core.extraction.footage import open_footage
from core.io.library import load_library
from core.synth.follow_crop import render_follow_crop
from core.synth.topdown import render_topdown

from synth_frames import ground_errors_mm, write_frames

MPP = 0.00125  # both renderers' floor scale
FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage")


def _snapshot(folder):
    """Every file under ``folder`` with its bytes."""
    out = {}
    for root, _, files in os.walk(folder):
        for name in files:
            p = os.path.join(root, name)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = fh.read()
    return out


@pytest.fixture(scope="module")
def turning(tmp_path_factory):
    folder = tmp_path_factory.mktemp("turning") / "clip"
    return folder, write_frames(folder, render_follow_crop(frames=60, turn=True))


@pytest.fixture(scope="module")
def sliding(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sliding") / "clip"
    return folder, write_frames(folder, render_follow_crop(frames=90, turn=False))


@pytest.fixture(scope="module")
def still(tmp_path_factory):
    folder = tmp_path_factory.mktemp("still") / "clip"
    return folder, write_frames(folder, render_topdown(frames=90, metres_per_pixel=MPP))


def _to_first(row, first):
    """Affine map from a frame's pixels to the first frame's, from the truth (where the floor is)."""

    def crop_to_floor(r):
        a = np.radians(r["angle"])
        rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        p = np.array(r["ground"]) / MPP * np.array([1.0, -1.0])  # the mouse on the floor, pixels, y down
        return rot, p - rot @ np.array(r["ground_px"])

    rk, bk = crop_to_floor(row)
    r0, b0 = crop_to_floor(first)
    return np.hstack([r0.T @ rk, (r0.T @ (bk - b0))[:, None]]).astype(np.float32)


@pytest.mark.parametrize("turn", [True, False])
def test_follow_crop_truth_matches_its_frames(turn):
    frames = list(render_follow_crop(frames=41, turn=turn))
    first_img, first = frames[0]
    for img, row in frames[10::10]:
        # the mouse stays at the crop's centre (the tracker's error aside), facing up when turned
        assert np.hypot(*(np.array(row["ground_px"]) - 128.0)) < 8.0
        if not turn:
            np.testing.assert_allclose(row["offset"], -np.array(row["ground"]) / MPP * [1, -1], atol=8.0)
        # the floor of this frame, put where the truth says it lies in the first frame, is the first frame's
        M = _to_first(row, first)
        a, b = (cv2.cvtColor(x, cv2.COLOR_BGR2GRAY).astype(np.float32) for x in (img, first_img))
        back = cv2.warpAffine(a, M, (256, 256), flags=cv2.INTER_LINEAR)
        keep = cv2.warpAffine(np.ones_like(a), M, (256, 256), flags=cv2.INTER_LINEAR) > 0.999
        for r in (row, first):  # the mouse, where it is in either, is not floor
            c = M @ np.r_[r["ground_px"], 1.0] if r is row else np.array(r["ground_px"])
            yy, xx = np.mgrid[:256, :256]
            keep &= np.hypot(xx - c[0], yy - c[1]) > 26
        assert keep.sum() > 0.3 * 256 * 256
        warped, unwarped = np.abs(back - b)[keep].mean(), np.abs(a - b)[keep].mean()
        # sensor noise alone (two frames of sigma 2) differs by 2.3 on average; the floor's texture by 6
        assert warped < 3.0 and unwarped > 2 * warped, f"frame {row['index']}: {warped:.1f} vs {unwarped:.1f}"


def test_turning_measured_as_the_truth_turns(turning):
    folder, truth = turning
    m = measure_turning(open_footage(str(folder)))
    assert m["pairs"] == m["tried"] == 10
    assert m["turning"] >= 0.8  # measured 0.9: the first pair (the loop's straightest part) turns 0.17 deg/frame
    # the picture's turn per frame, as the truth has it, over the clip
    d = np.abs((np.diff([r["angle"] for r in truth]) + 180) % 360 - 180)
    assert abs(m["median_turn_deg_per_frame"] / np.median(d) - 1) < 0.25, (m, np.median(d))
    # what stays put while the floor turns is the mouse at the crop's centre
    assert m["stays_put_px"] > 150
    assert np.hypot(*(np.array(m["stays_put_at"]) - 128)) < 12


def test_turning_crop_refused_and_nothing_written(turning, tmp_path):
    folder, _ = turning
    with pytest.raises(VideoSpritesError) as err:
        extract(str(folder), str(tmp_path / "new"), options=ExtractOptions(scale=MPP, turns=1))
    msg = str(err.value)
    assert msg.startswith(str(folder))
    assert "the camera follows and turns with the subject" in msg
    assert "degrees per frame" in msg and "no fixed ground" in msg
    assert "nothing was written" in msg and "uncropped original video" in msg
    assert err.value.path == str(folder)
    assert os.listdir(tmp_path) == []
    # an existing library asked to be replaced stays as it was
    old = tmp_path / "old"
    old.mkdir()
    (old / "manifest.json").write_text("{}")
    before = _snapshot(tmp_path)
    with pytest.raises(VideoSpritesError, match="turns with the subject"):
        extract(str(folder), str(old), options=ExtractOptions(scale=MPP), overwrite=True)
    assert _snapshot(tmp_path) == before and sorted(os.listdir(tmp_path)) == ["old"]


def test_a_turning_camera_without_a_subject_that_stays_put_is_named_as_turning(turning, monkeypatch, tmp_path):
    folder, _ = turning
    real = measure_turning

    def no_subject(*a, **kw):
        m = real(*a, **kw)
        return dict(m, stays_put_px=0, stays_put_at=None)

    monkeypatch.setattr("core.extraction.follow.measure_turning", no_subject)
    with pytest.raises(VideoSpritesError, match=r"the camera turns: the background turns by a median [\d.]+ "
                                                r"degrees per frame"):
        check_turning(open_footage(str(folder)))


@pytest.mark.slow
def test_following_crop_without_turning_registered_within_the_still_accuracy(sliding, still, tmp_path):
    folder, truth = sliding
    res = extract(str(folder), str(tmp_path / "slide"), options=ExtractOptions(scale=MPP, turns=1))
    assert res.camera_model["turning"]["turning"] == 0.0
    assert res.camera_model["registered"]["frames"] == 90
    s_folder, s_truth = still
    extract(str(s_folder), str(tmp_path / "still"), options=ExtractOptions(scale=MPP, turns=1))
    err = ground_errors_mm(load_library(tmp_path / "slide"), truth)
    base = ground_errors_mm(load_library(tmp_path / "still"), s_truth)
    assert len(err) >= 85
    # measured: median 0.08 mm against the still camera's 0.11, 95% 0.21 against 0.22
    assert np.median(err) < 1.5 * np.median(base), (np.median(err), np.median(base))
    assert np.percentile(err, 95) < 1.5 * np.percentile(base, 95)
    # the ground track is the mouse's walk, not the crop's centre
    walked = np.array([r["ground"] for r in truth])
    assert np.ptp(np.asarray(load_library(tmp_path / "slide").ground)[:, 0]) > 0.5 * np.ptp(walked[:, 0])


def test_still_clip_not_refused(still, tmp_path):
    folder, _ = still
    res = extract(str(folder), str(tmp_path / "lib"), options=ExtractOptions(scale=MPP, turns=1, stop=40))
    t = res.camera_model["turning"]
    assert t["pairs"] >= 8 and t["turning"] == 0.0 and t["median_turn_deg_per_frame"] < 0.05
    assert max(t["shift_px_per_frame"]) < 0.1
    assert len(load_library(tmp_path / "lib")) >= 35


def test_panning_clip_not_refused(tmp_path):
    write_frames(tmp_path / "pan", render_topdown(frames=40, metres_per_pixel=MPP, pan=(1.5, -0.5)))
    m = check_turning(open_footage(str(tmp_path / "pan")))
    assert m["pairs"] == 10 and m["turning"] == 0.0
    assert max(abs(r) for r in m["rotation_deg_per_frame"]) < TURN_DEG_PER_FRAME / 10
    np.testing.assert_allclose(m["shift_px_per_frame"], np.hypot(1.5, 0.5), atol=0.1)


def test_cut_out_sprites_are_not_checked():
    assert check_turning(None, kind="alpha") is None


@pytest.mark.footage
@pytest.mark.parametrize("name", ["fly_pair.mp4", "openfield_mouse.mp4", "greenscreen_axe_man.mp4"])
def test_shared_clips_not_refused(name):
    path = os.path.abspath(os.path.join(FOOTAGE, name))
    if not os.path.exists(path):
        pytest.skip(f"{path} not present (the shared footage folder is optional)")
    m = check_turning(open_footage(path))
    # measured: at most 0.01 degrees per frame on the fly crop (which pans up to 6 px a frame) and the mouse
    assert m["turning"] == 0.0
    assert all(abs(r) < TURN_DEG_PER_FRAME / 5 for r in m["rotation_deg_per_frame"])
