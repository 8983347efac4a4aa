"""Synthetic footage (core.synth.clip, ``synth`` subcommand): video, truth, masks, errors."""

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import numpy.testing as npt
import pytest

from core.extraction.camera import Camera
from core.extraction.footage import open_footage
from core.errors import Cancelled, VideoSpritesError
from core.synth.clip import SynthScene, load_truth, render_frames, synthesize, truth_arrays
from core.synth.creature import gait_parameters
from unwritable import read_only

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PYTHON = sys.executable
W, H = 320, 240


def _cli(args, cwd):
    return subprocess.run([PYTHON, REPO, "synth", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def _green(bgr):
    """Pixels that look like the green paper (G clearly above R and B)."""
    b, g, r = (bgr[..., k].astype(int) for k in range(3))
    return (g > r + 40) & (g > b + 40)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``synth --frames 300 --masks -o x.mp4`` run from a temp folder, decoded."""
    tmp = tmp_path_factory.mktemp("synth_cli")
    res = _cli(["--frames", "300", "--masks", "--quiet", "-o", "x.mp4"], cwd=tmp)
    assert res.returncode == 0, res.stderr
    frames = [f for _, f in open_footage(str(tmp / "x.mp4")).frames()]
    return {"dir": tmp, "stdout": res.stdout, "video": np.array(frames),
            "truth": load_truth(tmp / "x.json"), "masks": np.load(tmp / "x.masks.npy"),
            "shadow": np.load(tmp / "x.shadow.npy")}


@pytest.fixture(scope="module")
def clip():
    """Seed 0, 300 frames in memory: (frames, alpha, shadow, rows)."""
    out = list(render_frames(frames=300, seed=0))
    return (np.array([o[0] for o in out]), np.array([o[1] for o in out]),
            np.array([o[2] for o in out]), [o[3] for o in out])


def test_cli_video_decodes_with_the_right_size_and_count(cli_run):
    v = cli_run["video"]
    assert v.shape == (300, H, W, 3)
    t = cli_run["truth"]
    assert t["frame_count"] == 300 and t["image_size"] == [W, H] and t["fps"] == 30.0
    assert cli_run["masks"].shape == (300, H, W) and cli_run["masks"].dtype == np.uint8
    assert cli_run["shadow"].shape == (300, H, W)
    assert sorted(os.listdir(cli_run["dir"])) == ["x.json", "x.masks.npy", "x.mp4", "x.shadow.npy"]
    assert "300 frames 320x240" in cli_run["stdout"]


def test_truth_points_land_on_the_creature_in_the_decoded_video(cli_run):
    t, v, masks = cli_run["truth"], cli_run["video"], cli_run["masks"]
    cam = Camera.from_json(t["camera"])
    f = cam.K[0, 0]
    checked = 0
    for row in t["frames"]:
        if not row["inside"]:
            continue
        i = row["index"]
        # lowest silhouette pixel: solid in the mask, not green in the video a few px up
        u, vv = row["lowest_point"]
        col = int(round(u))
        assert masks[i, vv, col] >= 128
        assert not _green(v[i, max(vv - 4, 0):vv + 1, col]).all(), i
        # the body is straight above the ground point, within 0.35 m
        gu, gv = (int(round(c)) for c in row["ground_px"])
        reach = int(np.ceil(0.35 * f / row["depth"]))
        band = slice(max(gv - reach, 0), gv + 1)
        assert (masks[i, band, gu] > 128).any(), i
        assert (~_green(v[i, band, gu])).any(), i
        checked += 1
    assert checked > 150


def test_bbox_and_inside_agree_with_the_masks(cli_run):
    t, masks = cli_run["truth"], cli_run["masks"]
    for row in t["frames"]:
        m = masks[row["index"]]
        ys, xs = np.nonzero(m)
        if row["bbox"] is None:
            assert len(ys) == 0
            continue
        assert row["bbox"] == [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]
        x0, y0, x1, y1 = row["bbox"]
        touches = x0 == 0 or y0 == 0 or x1 == W or y1 == H
        assert row["inside"] == (not touches), row["index"]


def test_projected_ground_matches_the_camera(clip):
    rows = clip[3]
    cam = SynthScene().camera
    a = truth_arrays({"frames": rows})
    g3 = np.concatenate([a["ground"], np.zeros((len(rows), 1))], axis=1)
    npt.assert_allclose(a["ground_px"], cam.project(g3), atol=1e-3)
    npt.assert_allclose(a["depth"], cam.depth(g3), atol=1e-5)
    # and back: the camera puts the ground pixel on the ground position
    npt.assert_allclose(cam.pixel_to_ground(a["ground_px"]), a["ground"], atol=1e-4)


@pytest.fixture(scope="module")
def long_clip():
    """Seed 3, 700 frames: per-frame silhouette height (px, from the alpha) and truth rows."""
    heights, rows = [], []
    for _bgr, alpha, _shadow, row in render_frames(frames=700, seed=3):
        ys = np.flatnonzero(alpha.any(axis=1))
        heights.append(ys[-1] - ys[0] + 1)
        rows.append(row)
    return np.array(heights), rows


def test_perspective_far_is_smaller(long_clip):
    heights, rows = long_clip
    inside = np.array([r["inside"] for r in rows])
    h = heights[inside].astype(float)
    depth = np.array([r["depth"] for r in rows])[inside]
    assert depth.max() / depth.min() > 1.5  # it really walks toward and away
    assert np.corrcoef(h, 1.0 / depth)[0, 1] > 0.6
    near, far = depth <= np.quantile(depth, 0.25), depth >= np.quantile(depth, 0.75)
    assert np.median(h[near]) > 1.2 * np.median(h[far])
    # height x depth (the size in metres times f) varies much less than height
    assert np.std(h * depth) / np.mean(h * depth) < 0.8 * np.std(h) / np.mean(h)


def test_same_seed_same_frames_other_seed_different(clip):
    frames, alpha, shadow, rows = clip
    again = list(render_frames(frames=40, seed=0))
    npt.assert_array_equal(np.array([o[0] for o in again]), frames[:40])
    npt.assert_array_equal(np.array([o[1] for o in again]), alpha[:40])
    npt.assert_array_equal(np.array([o[2] for o in again]), shadow[:40])
    assert [o[3] for o in again] == rows[:40]
    other = list(render_frames(frames=40, seed=1))
    assert not np.array_equal(np.array([o[1] for o in other]), alpha[:40])


def test_cli_truth_matches_in_memory_frames_and_masks(cli_run, clip):
    assert cli_run["truth"]["frames"] == clip[3]
    npt.assert_array_equal(cli_run["masks"], clip[1])
    npt.assert_array_equal(cli_run["shadow"], clip[2])
    # the decoded video is the in-memory frames up to compression
    err = np.abs(cli_run["video"][::10].astype(np.int16) - clip[0][::10]).mean()
    assert err < 4.0


def test_gait_phase_follows_speed_and_stance_paws_are_planted(clip):
    rows = clip[3]
    a = truth_arrays({"frames": rows})
    phase, speed = a["phase"], a["speed"]
    assert ((phase >= 0) & (phase < 1)).all()
    step = (phase[1:] - phase[:-1]) % 1.0
    step = np.where(step > 0.999, step - 1.0, step)  # rounding around a wrap
    expected = np.array([gait_parameters(s)["frequency"] for s in speed[:-1]]) / 30.0
    npt.assert_allclose(step, expected, atol=3e-6)
    # faster gait cycles when running, frozen when stopped
    assert expected[a["state"][:-1] == "run"].min() > expected[a["state"][:-1] == "walk"].max() * 0.99
    assert (step[(a["state"][:-1] == "stop") & (speed[:-1] == 0)] == 0).all()
    # phase 0 is the left hind touchdown: it is in stance for phase < duty
    duty = np.array([gait_parameters(s)["duty"] for s in speed])
    npt.assert_array_equal(a["stance"][:, 2], phase < duty)
    # stance paws are on the ground and do not slide
    feet = a["feet"]
    assert np.abs(feet[a["stance"]][:, 2]).max() < 1e-5
    both = a["stance"][1:] & a["stance"][:-1]
    slide = np.linalg.norm(feet[1:, :, :2] - feet[:-1, :, :2], axis=-1)[both]
    assert slide.max() < 1e-4
    # speed and heading are the velocity to the next frame
    d = a["ground"][1:] - a["ground"][:-1]
    v = speed[:-1, None] / 30.0 * np.stack([np.cos(a["heading"][:-1]), np.sin(a["heading"][:-1])], 1)
    npt.assert_allclose(d, v, atol=3e-6)


def test_clip_has_walk_run_stop_and_border_crossings(clip):
    rows = clip[3]
    states = {r["state"] for r in rows}
    assert states == {"walk", "run", "stop"}
    inside = np.array([r["inside"] for r in rows])
    assert 0.5 < inside.mean() < 0.98
    assert all(r["bbox"] is not None for r in rows)  # never leaves the frame entirely
    speeds = np.array([r["speed"] for r in rows])
    assert speeds[[r["state"] == "run" for r in rows]].min() >= 0.85
    assert speeds[[r["state"] == "stop" for r in rows]].max() < 0.02


def test_longer_clip_other_seed_also_has_everything(long_clip):
    rows = long_clip[1]
    assert {r["state"] for r in rows} == {"walk", "run", "stop"}
    assert 0 < sum(not r["inside"] for r in rows) < 350
    assert all(r["bbox"] is not None for r in rows)


def test_composition_matches_alpha_and_shadow(clip):
    frames, alpha, shadow, _rows = clip
    plate = SynthScene().plate.astype(float)
    i = 100
    bg = alpha[i] == 0
    expected = plate * (1 - shadow[i, ..., None] / 255.0)
    diff = np.abs(frames[i][bg] - expected[bg])
    assert diff.max() <= 10 and diff.mean() < 2  # sensor noise only
    assert shadow[i].max() > 60  # a visible shadow
    # the creature has no green on it, so green keying cannot eat it
    solid = alpha[i] == 255
    assert solid.sum() > 300
    assert not _green(frames[i][solid]).any()
    px = frames[i][solid].astype(int)
    assert (px[:, 1] < px[:, 2]).all()  # G < R: brown/tan, never green


def test_plate_background_is_static_outside_the_creature():
    out = list(render_frames(frames=12, seed=0, background="plate"))
    plate = SynthScene(background="plate").plate.astype(int)
    for frame, alpha, shadow, _row in out:
        changed = (np.abs(frame.astype(int) - plate) > 12).any(axis=-1)
        near = cv2.dilate(((alpha > 0) | (shadow > 0)).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert not (changed & ~near).any()
        assert changed.sum() > 200
    assert np.std(plate) > 8  # textured, not flat
    # same walk regardless of background
    assert [o[3] for o in out] == [o[3] for o in render_frames(frames=12, seed=0)]


def test_alpha_is_soft_at_the_edges(clip):
    a = clip[1][50]
    edge = (a > 0) & (a < 255)
    assert edge.sum() > 0.2 * (a == 255).sum() ** 0.5 * 4
    assert len(np.unique(a[edge])) > 30


@pytest.mark.parametrize("args, needle", [
    (["--size", "0x10"], "size 0x10"),
    (["--size", "big"], "--size"),
    (["--frames", "0"], "frames"),
    (["--background", "blue"], "background"),
    (["-o", "missing_dir/x.mp4"], "does not exist"),
])
def test_bad_arguments_give_one_line_and_write_nothing(tmp_path, args, needle):
    res = _cli(["--frames", "5", "-o", "x.mp4"] + args, cwd=tmp_path)  # later options win
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert needle in lines[0]
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("kwargs, needle", [
    ({"size": (321, 240)}, "even"),
    ({"size": (320, 5000)}, "between"),
    ({"fps": 0}, "fps"),
    ({"seed": -1}, "seed"),
    ({"frames": 2.5}, "integers"),
])
def test_bad_api_arguments(tmp_path, kwargs, needle):
    with pytest.raises(VideoSpritesError, match=needle) as err:
        synthesize(tmp_path / "x.mp4", **kwargs)
    assert "\n" not in str(err.value)
    assert os.listdir(tmp_path) == []
    with pytest.raises(VideoSpritesError, match="mp4"):
        synthesize(tmp_path / "x.avi", frames=2)


def test_output_folder_that_is_a_file(tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    with pytest.raises(VideoSpritesError, match="does not exist"):
        synthesize(blocker / "x.mp4", frames=3)


def test_read_only_output_folder_says_so(tmp_path):
    # read_only makes the folder unwritable for root too (CI runs as root), or skips this test alone
    ro = tmp_path / "ro"
    ro.mkdir()
    with read_only(ro):
        with pytest.raises(VideoSpritesError, match="not writable"):
            synthesize(ro / "x.mp4", frames=3)
    assert os.listdir(ro) == []


def test_cancel_leaves_nothing_and_keeps_old_files(tmp_path):
    out = tmp_path / "c.mp4"
    (tmp_path / "c.mp4").write_bytes(b"old video")
    (tmp_path / "c.json").write_text("{}")
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 5

    with pytest.raises(Cancelled):
        synthesize(out, frames=50, masks=True, cancel=cancel)
    assert sorted(os.listdir(tmp_path)) == ["c.json", "c.mp4"]
    assert (tmp_path / "c.mp4").read_bytes() == b"old video"


def test_rerun_replaces_outputs_and_drops_stale_masks(tmp_path):
    out = tmp_path / "r.mp4"
    first = synthesize(out, frames=8, masks=True)
    assert first["masks"] == "r.masks.npy"
    second = synthesize(out, frames=6, seed=2)
    assert sorted(os.listdir(tmp_path)) == ["r.json", "r.mp4"]
    assert second["masks"] is None
    assert load_truth(tmp_path / "r.json") == second
    assert second["frame_count"] == 6 and second["seed"] == 2
    cap = cv2.VideoCapture(str(out))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 6
    cap.release()


def test_render_frames_checks_arguments_eagerly():
    with pytest.raises(VideoSpritesError, match="frames"):
        render_frames(frames=0)
    with pytest.raises(VideoSpritesError, match="background"):
        render_frames(background="paper")


def test_load_truth_rejects_bad_files(tmp_path):
    p = tmp_path / "t.json"
    with pytest.raises(VideoSpritesError, match="no such file"):
        load_truth(p)
    p.write_text("{nope")
    with pytest.raises(VideoSpritesError, match="does not parse"):
        load_truth(p)
    p.write_text(json.dumps({"format": "video-sprites-synth-truth", "version": 1, "frame_count": 2,
                             "frames": []}))
    with pytest.raises(VideoSpritesError, match="frame_count"):
        load_truth(p)


def test_other_sizes_see_the_same_scene():
    a = [o[3] for o in render_frames(frames=30, size=(320, 240))][-1]
    b = [o[3] for o in render_frames(frames=30, size=(640, 480))][-1]
    assert a["ground"] == b["ground"] and a["heading"] == b["heading"]
    npt.assert_allclose(np.array(b["ground_px"]), (np.array(a["ground_px"]) + 0.5) * 2 - 0.5, atol=1e-3)
    x0, y0, x1, y1 = b["bbox"]
    assert b["bbox"] is not None and abs((y1 - y0) - 2 * (a["bbox"][3] - a["bbox"][1])) <= 3


def test_ellipsoid_outline_is_the_exact_projection():
    from core.synth.scene import AA_INSET, _ellipsoid_outlines, projection_matrix, synth_camera

    cam = synth_camera((320, 240))
    rng = np.random.default_rng(0)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    axes = rot * np.array([0.3, 0.1, 0.15])
    centre = np.array([0.2, 0.5, 0.4])
    outline = _ellipsoid_outlines(projection_matrix(cam), centre[None], axes[None])[0].astype(np.float32)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    uv = cam.project(centre + u @ axes.T)
    # signed distance of projected surface points to the (inset) outline: none is
    # farther out than the inset, and the silhouette's rim reaches it
    d = np.array([cv2.pointPolygonTest(outline, (float(x), float(y)), True) for x, y in uv])
    assert d.min() > -(AA_INSET + 0.08)  # 48-gon chords sag by < 0.08 px here
    assert d.min() < -(AA_INSET - 0.1)
