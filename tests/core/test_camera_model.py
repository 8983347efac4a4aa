"""A camera model that fits the footage (issue 22, item 3; item 7's turns from above).

Without a calibrated camera, extraction tells a level side view, an oblique view (an elevated,
tilted camera: perspective makes the subject smaller the higher it is in the picture) and a view
from straight above apart from the sampled silhouettes. An oblique view gets no assumed sizes:
its library says that sizes and speeds are unknown and how to calibrate. Turned copies are made
by default from above and refused where the subject stands upright.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from core.errors import VideoSpritesError
from core.extraction.camera import Camera, load_camera
from core.extraction.extract import ExtractOptions, extract
from core.extraction.view import choose_turns, choose_view, view_figures
from core.io.library import load_library
from core.synth.oblique import render_oblique
from core.synth.topdown import render_topdown

REPO = Path(__file__).resolve().parents[2]


def _write(folder, frames):
    """PNG frames of an iterator of ``(bgr, row, ...)``; returns the rows."""
    folder.mkdir(parents=True)
    rows = []
    for bgr, row, *_ in frames:
        cv2.imwrite(str(folder / f"f{row['index']:04d}.png"), bgr)
        rows.append(row)
    return rows


def _side_clip(folder, frames=40):
    """A figure standing upright on a green screen, walking across the picture on one floor row."""
    folder.mkdir(parents=True)
    for k in range(frames):
        img = np.full((300, 400, 3), (60, 190, 50), np.uint8)
        x = 80 + 3.0 * k
        top = 60 - 6 * np.sin(k / 3.0)
        cv2.ellipse(img, (int(x), int(top + 25)), (18, 25), 0, 0, 360, (60, 80, 200), -1, cv2.LINE_AA)
        cv2.rectangle(img, (int(x - 22), int(top + 50)), (int(x + 22), 260), (40, 40, 160), -1, cv2.LINE_AA)
        cv2.imwrite(str(folder / f"f{k:03d}.png"), img)
    return folder


# one loop of the creature round the floor (12 s at 0.7 m/s), at 8 fps so that the clip stays small
OBLIQUE = dict(frames=96, fps=8.0, speed=0.7)


@pytest.fixture(scope="module")
def oblique_clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("oblique") / "clip"
    return folder, _write(folder, render_oblique(**OBLIQUE))


@pytest.fixture(scope="module")
def oblique_lib(oblique_clip, tmp_path_factory):
    folder, truth = oblique_clip
    dest = tmp_path_factory.mktemp("oblique_lib") / "lib"
    return extract(str(folder), str(dest)), load_library(dest), truth


@pytest.fixture(scope="module")
def side_clip(tmp_path_factory):
    return _side_clip(tmp_path_factory.mktemp("side") / "clip")


# -- the oblique camera model -------------------------------------------------------

def test_oblique_camera_keeps_picture_positions_and_stands_billboards_up_the_picture(tmp_path):
    cam = Camera((320, 240), metres_per_pixel=0.002, model="oblique")
    np.testing.assert_allclose(cam.origin, (160, 120))  # the picture's centre, as top-down
    # the ground is the picture of the floor at one scale: feet at (200, 150) are 40 px right, 30 px down
    np.testing.assert_allclose(cam.pixel_to_ground(np.array([200.0, 150.0])), [0.08, -0.06])
    # a point 0.1 m up stands 50 px higher in the picture than its foot
    np.testing.assert_allclose(cam.project(np.array([[0.08, -0.06, 0.0], [0.08, -0.06, 0.1]])),
                               [[200.0, 150.0], [200.0, 100.0]])
    np.testing.assert_allclose(cam.right_on_ground(np.zeros(2)), [1.0, 0.0])
    moved = cam.shifted((5.0, -3.0))
    np.testing.assert_allclose(moved.pixel_to_ground(np.array([205.0, 147.0])), [0.08, -0.06])
    cam.save(tmp_path / "cam.json")
    back = load_camera(tmp_path / "cam.json")
    assert back.model == "oblique" and back.metres_per_pixel == 0.002
    np.testing.assert_allclose(back.origin, cam.origin)


# -- telling the views apart --------------------------------------------------------

def _silhouettes(rng, n, mid, height, width, area):
    """``(top, bottom, width, area)`` rows for ``n`` subjects centred on rows ``mid``."""
    return np.stack([mid - height / 2, mid + height / 2, width, area], axis=1)[:n]


def test_choose_view_reads_perspective_from_how_size_grows_with_the_row():
    rng = np.random.default_rng(4)
    n = 40
    mid = rng.uniform(60, 200, n)
    # perspective: picture size proportional to the distance below the horizon (row -100 here),
    # times a heading-dependent factor (a quadruped seen side-on or end-on)
    k = (mid + 100) / 200 * rng.uniform(0.8, 1.2, n)
    view, reason = choose_view(_silhouettes(rng, n, mid, 30 * k, 45 * k, 900 * k ** 2))
    assert view == "oblique" and "size grows with its row" in reason
    # from straight above: the same subject at the same size wherever it is, turning
    turned = rng.uniform(0, np.pi, n)
    h, w = 36 * np.abs(np.sin(turned)) + 16, 36 * np.abs(np.cos(turned)) + 16
    view, reason = choose_view(_silhouettes(rng, n, mid, h, w, rng.normal(450, 20, n)))
    assert view == "topdown" and "does not grow" in reason
    # level from the side: upright, feet on one row
    h = rng.normal(200, 3, n)
    view, _ = choose_view(_silhouettes(rng, n, 250 - h / 2, h, h / 3, h * h / 4))
    assert view == "side"
    # upright while the feet wander over the picture: not from straight above, whatever the sizes
    view, reason = choose_view(_silhouettes(rng, n, mid, np.full(n, 90.0), np.full(n, 30.0), np.full(n, 2000.0)))
    assert view == "oblique" and "feet wander" in reason


def test_specks_beside_the_subject_make_no_trend():
    # a second "subject" that is a speck of noise, high in the picture in half the samples: left out of
    # the trend, it cannot make a view from above look like perspective
    rng = np.random.default_rng(5)
    n = 40
    mid = rng.uniform(60, 200, n)
    sil = _silhouettes(rng, n, mid, np.full(n, 20.0), np.full(n, 30.0), rng.normal(450, 20, n))
    specks = _silhouettes(rng, n, rng.uniform(10, 40, n), np.full(n, 3.0), np.full(n, 3.0), np.full(n, 8.0))
    fig = view_figures(np.concatenate([sil, specks]))
    assert fig["trend_subjects"] == n
    assert choose_view(np.concatenate([sil, specks]))[0] == "topdown"


# -- oblique footage ----------------------------------------------------------------

def test_oblique_footage_is_not_read_as_top_down_and_says_sizes_are_unknown(oblique_lib):
    res, lib, _ = oblique_lib
    cm = res.camera_model
    assert cm["model"] == "oblique", res.camera_line()
    assert "size grows with its row" in cm["reason"]
    assert cm["figures"]["size_growth"] > 1.2
    lines = res.summary()
    assert not any("top-down" in line for line in lines), lines
    (note,) = res.notes
    assert "sizes and speeds are unknown" in note
    # how to calibrate, in the command line's words
    assert "calibrate --points" in note and "--camera CAMERA.json" in note
    assert lines[-1] == f"note: {note}"
    with open(os.path.join(res.libraries[0], "manifest.json"), encoding="utf-8") as fh:
        manifest = json.load(fh)
    assert manifest["camera_model"]["warning"] == note
    assert manifest["camera_model"]["sizes"] == "unknown"
    assert manifest["camera"]["model"] == "oblique"
    assert manifest["params"]["camera_model_chosen"] == "oblique"
    # no turned copies on footage whose subject stands
    assert manifest["turns"] == 1 and cm["turns"]["turns"] == 1 and "stands upright" in cm["turns"]["reason"]
    assert len(lib) == len(lib.source_frame) > 0.9 * OBLIQUE["frames"]


def test_oblique_library_stands_at_the_feet_in_the_picture(oblique_lib):
    res, lib, truth = oblique_lib
    cam = Camera.from_json(lib.manifest["camera"])
    # its ground points are where the feet are in the picture: on the silhouette's lowest row (the true
    # matte's, which counts the faintest edge pixel too) and within its columns
    picture = cam.project(np.concatenate([np.asarray(lib.ground), np.zeros((len(lib), 1))], axis=1))
    box = np.array([truth[f]["bbox"] for f in lib.source_frame], float)
    assert np.max(np.abs(picture[:, 1] - box[:, 3])) < 3.0
    assert np.all((picture[:, 0] > box[:, 0]) & (picture[:, 0] < box[:, 2]))
    # and it moves toward and away from the camera as well as across: depth is not thrown away
    assert np.ptp(picture[:, 1]) > 80 and np.ptp(picture[:, 0]) > 120


def test_oblique_footage_is_read_so_on_a_green_screen_too(tmp_path):
    folder = tmp_path / "green"
    _write(folder, render_oblique(background="green", **OBLIQUE))
    res = extract(str(folder), str(tmp_path / "lib"), options=ExtractOptions(stop=48))
    assert res.key == "chroma" and res.camera_model["model"] == "oblique"


# -- turned copies --------------------------------------------------------------------

def test_turns_are_refused_where_the_subject_stands_upright(oblique_clip, side_clip, tmp_path):
    folder, _ = oblique_clip
    with pytest.raises(VideoSpritesError, match="need a view from above.*oblique") as err:
        extract(str(folder), str(tmp_path / "oblique"), options=ExtractOptions(turns=4))
    assert "stands upright" in str(err.value) and "--turns" in str(err.value)
    with pytest.raises(VideoSpritesError, match="need a view from above.*side view"):
        extract(str(side_clip), str(tmp_path / "side"), options=ExtractOptions(turns=2))
    # chosen models are refused before a frame is read
    for model in ("side", "oblique"):
        with pytest.raises(VideoSpritesError, match="stands upright"):
            ExtractOptions(turns=4, camera_model=model).validate()
    assert os.listdir(tmp_path) == []


def test_turns_auto_makes_quarter_turns_from_above_and_none_from_the_side(side_clip, tmp_path):
    top = tmp_path / "top"
    _write(top, render_topdown(frames=30))
    res = extract(str(top), str(tmp_path / "top_lib"))
    assert ExtractOptions().turns == "auto"
    assert res.camera_model["model"] == "topdown"
    assert res.camera_model["turns"] == {"asked": "auto", "turns": 4, "reason": res.camera_model["turns"]["reason"]}
    lib = load_library(tmp_path / "top_lib")
    assert lib.manifest["turns"] == 4 and len(lib) == 4 * res.kept[0] and res.copies == 4
    assert any(line.startswith("turns: 4 (auto: seen from above") for line in res.summary())
    assert not res.notes
    side = extract(str(side_clip), str(tmp_path / "side_lib"))
    assert side.camera_model["model"] == "side" and side.camera_model["turns"]["turns"] == 1
    assert load_library(tmp_path / "side_lib").manifest["turns"] == 1


def test_turns_auto_needs_a_view_told_from_above():
    top = Camera((320, 240), metres_per_pixel=0.001)
    auto = ExtractOptions()
    assert choose_turns(auto, top, {"reason": "chosen"}, "clip")[0] == 4
    # too few subjects sampled to tell: top-down is only assumed, and gets no turned copies
    turns, why = choose_turns(auto, top, {"figures": {"subjects": 3, "assumed": True}}, "clip")
    assert turns == 1 and "assumed" in why
    calibrated = Camera((320, 240), K=np.diag([300.0, 300.0, 1.0]), R=np.eye(3), t=[0, 0, 2])
    assert choose_turns(auto, calibrated, {"reason": "a camera file was given"}, "clip")[0] == 1
    with pytest.raises(VideoSpritesError, match="calibrated"):
        choose_turns(ExtractOptions(turns=2), calibrated, {"reason": "a camera file was given"}, "clip")


def test_cli_turns_auto_and_oblique_choice(side_clip, tmp_path):
    proc = subprocess.run([sys.executable, str(REPO), "extract", str(side_clip), "-o", str(tmp_path / "lib"),
                           "--camera-model", "oblique", "--range", "0:20", "-q"],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "camera: oblique, uncalibrated" in proc.stdout and "turns: 1 (auto" in proc.stdout
    assert "note: the footage is seen at an angle from above" in proc.stdout
    proc = subprocess.run([sys.executable, str(REPO), "extract", str(side_clip), "-o", str(tmp_path / "lib2"),
                           "--turns", "4", "-q"], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode != 0 and "stands upright" in proc.stderr
    assert not (tmp_path / "lib2").exists()
