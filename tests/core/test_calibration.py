"""Camera calibration to the ground plane: marked points and checkerboards."""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose

from core.extraction.calibration import calibrate_checkerboard, calibrate_ground_points, read_ground_points
from core.extraction.camera import Camera, load_camera, look_at
from core.errors import VideoSpritesError

REPO = Path(__file__).resolve().parents[2]


def true_camera(size=(640, 480)):
    R, t = look_at([0.4, -3.0, 2.2], [0.0, 1.0, 0.0])
    K = [[520.0, 0, (size[0] - 1) / 2], [0, 520.0, (size[1] - 1) / 2], [0, 0, 1]]
    return Camera(size, K=K, R=R, t=t)


def test_camera_round_trips_ground_points():
    cam = true_camera()
    g = np.random.default_rng(0).uniform([-1, 0], [1, 2.5], (50, 2))
    uv = cam.project(np.c_[g, np.zeros(len(g))])
    assert_allclose(cam.pixel_to_ground(uv), g, atol=1e-6)
    assert cam.centre[2] == pytest.approx(2.2)


def test_ground_points_recover_the_camera(tmp_path):
    cam = true_camera()
    g = np.array([[-1, 0], [1, 0], [1, 2], [-1, 2], [0, 1], [0.5, 1.5], [-0.7, 0.6]], float)
    uv = cam.project(np.c_[g, np.zeros(len(g))]) + np.random.default_rng(1).normal(0, 0.3, (len(g), 2))
    fitted, rms = calibrate_ground_points(uv, g, cam.image_size)
    assert rms < 1.0
    assert fitted.K[0, 0] == pytest.approx(520, rel=0.03)
    assert_allclose(fitted.centre, cam.centre, atol=0.06)
    probe = np.array([[0.2, 0.7], [-0.5, 1.8], [0.9, 0.3]])
    assert_allclose(fitted.pixel_to_ground(cam.project(np.c_[probe, np.zeros(3)])), probe, atol=0.01)


def test_ground_point_errors():
    with pytest.raises(VideoSpritesError, match="at least 4"):
        calibrate_ground_points(np.zeros((3, 2)), np.zeros((3, 2)), (640, 480))
    line = np.c_[np.linspace(0, 1, 5), np.zeros(5)]
    with pytest.raises(VideoSpritesError, match="one line"):
        calibrate_ground_points(np.random.default_rng(0).uniform(0, 400, (5, 2)), line, (640, 480))


def _board_image(cam, cols, rows, square, origin):
    """Render a checkerboard lying on the ground through ``cam`` (white margin around)."""
    px = 20
    w, h = (cols + 3) * px, (rows + 3) * px
    board = np.full((h, w), 255, np.uint8)
    for r in range(rows + 1):
        for c in range(cols + 1):
            if (r + c) % 2 == 0:
                board[(r + 1) * px:(r + 2) * px, (c + 1) * px:(c + 2) * px] = 0
    # board pixel (x, y) -> ground metres; inner corner (0, 0) at origin
    s = square / px
    src = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float32)
    ground = (src - 2 * px) * s + np.asarray(origin)
    dst = cam.project(np.c_[ground, np.zeros(4)]).astype(np.float32)
    H = cv2.getPerspectiveTransform(src, dst)
    return cv2.warpPerspective(board, H, cam.image_size, borderValue=200)


def test_checkerboard_calibration(tmp_path):
    cols, rows, square = 7, 5, 0.12
    K = [[520.0, 0, 319.5], [0, 520.0, 239.5], [0, 0, 1]]
    views = []
    eyes = [[0.3, -2.2, 1.8], [-0.9, -1.8, 1.4], [1.0, -2.0, 2.3], [0.0, -1.2, 2.6], [-0.4, -2.6, 1.2],
            [0.8, -1.5, 1.6]]
    for k, eye in enumerate(eyes):
        R, t = look_at(eye, [0.4, 0.3, 0.0])
        cam = Camera((640, 480), K=K, R=R, t=t)
        img = _board_image(cam, cols, rows, square, (0.0, 0.0))
        cv2.imwrite(str(tmp_path / f"view{k}.png"), img)
        views.append(cam)
    fitted, rms = calibrate_checkerboard(str(tmp_path), (cols, rows), square, ground_view=0)
    assert rms < 2.0  # the rendered board is aliased; real boards do better
    assert fitted.K[0, 0] == pytest.approx(520, rel=0.03)
    # the ground view's board lies on the ground: the fitted camera sits where view 0's does,
    # up to the board's own axes (origin at the first inner corner)
    assert fitted.centre[2] == pytest.approx(views[0].centre[2], rel=0.05)
    probe = np.array([[0.1, 0.1], [0.6, 0.4]])
    uv = views[0].project(np.c_[probe, np.zeros(2)])
    got = fitted.pixel_to_ground(uv)
    assert np.linalg.norm(got[0] - got[1]) == pytest.approx(np.linalg.norm(probe[0] - probe[1]), rel=0.03)


def test_checkerboard_not_found_names_the_source(tmp_path):
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((240, 320), 128, np.uint8))
    with pytest.raises(VideoSpritesError, match="calibration pattern not found") as e:
        calibrate_checkerboard(str(tmp_path), (7, 5), 0.05)
    assert str(tmp_path) in str(e.value)


def test_calibrate_subcommand_writes_camera_json(tmp_path):
    cam = true_camera()
    g = np.array([[-1, 0], [1, 0], [1, 2], [-1, 2], [0, 1], [0.5, 1.5]], float)
    uv = cam.project(np.c_[g, np.zeros(len(g))])
    pts = tmp_path / "points.csv"
    pts.write_text("u,v,x,y\n" + "\n".join(f"{a},{b},{c},{d}" for (a, b), (c, d) in zip(uv, g)))
    out = tmp_path / "camera.json"
    r = subprocess.run([sys.executable, str(REPO), "calibrate", "--points", str(pts), "--size", "640x480",
                        "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    fitted = load_camera(out)
    assert_allclose(fitted.centre, cam.centre, atol=0.02)
    uv2, g2 = read_ground_points(pts)
    assert_allclose(g2, g)


def test_bad_camera_json_is_named(tmp_path):
    bad = tmp_path / "cam.json"
    bad.write_text("{not json")
    with pytest.raises(VideoSpritesError, match="does not parse") as e:
        load_camera(bad)
    assert str(bad) in str(e.value)
    bad.write_text(json.dumps({"format": "video-sprites-camera", "version": 1, "image_size": [4, 4]}))
    with pytest.raises(VideoSpritesError, match="invalid camera"):
        load_camera(bad)
