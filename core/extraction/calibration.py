"""Calibrating the camera to the ground plane (paper Section 2.1), with OpenCV.

Two sources:

* a checkerboard filmed or photographed several times (images, a folder or a
  video): ``cv2.findChessboardCorners`` and ``cv2.calibrateCamera`` give the
  intrinsics; the board's pose in one chosen view defines the ground plane;
* four or more marked ground points with known metric coordinates in one
  image: a single-view calibration with the principal point at the image
  centre, square pixels and no distortion (or ``cv2.solvePnP`` when the
  intrinsics are known).

Both return a :class:`core.extraction.camera.Camera` whose world frame has the ground at
``z = 0`` with ``z`` up.
"""

import csv

import cv2
import numpy as np

from ..errors import VideoSpritesError
from .camera import Camera
from .footage import open_footage

__all__ = ["calibrate_checkerboard", "calibrate_ground_points", "read_ground_points", "reprojection_error"]


def _z_up(R, t):
    """Flip a board/ground frame so that the camera sits above it (z up)."""
    centre = -R.T @ t
    if centre[2] < 0:
        flip = np.diag([1.0, -1.0, -1.0])  # 180 degrees about x keeps x, reverses y and z
        R = R @ flip
        t = t.copy()
    return R, t


def reprojection_error(camera, ground_xy, image_uv):
    """RMS pixel distance between projected ground points and their marks."""
    g = np.asarray(ground_xy, float)
    uv = camera.project(np.c_[g, np.zeros(len(g))])
    return float(np.sqrt(np.mean(np.sum((uv - np.asarray(image_uv, float)) ** 2, axis=1))))


def calibrate_ground_points(image_uv, ground_xy, image_size, K=None, dist=None):
    """Camera from marked ground points.

    Parameters
    ----------
    image_uv : array_like (N, 2)
        Pixel positions of the marks, N >= 4, not all on one line.
    ground_xy : array_like (N, 2)
        Their ground coordinates, metres.
    image_size : (int, int)
        Width and height of the footage.
    K, dist : array_like, optional
        Known intrinsics; only the pose is estimated then.

    Returns
    -------
    camera : Camera
    rms : float
        Reprojection error in pixels.
    """
    uv = np.asarray(image_uv, np.float64).reshape(-1, 2)
    g = np.asarray(ground_xy, np.float64).reshape(-1, 2)
    if len(uv) != len(g):
        raise VideoSpritesError(f"ground points: {len(uv)} image points but {len(g)} ground points")
    if len(uv) < 4:
        raise VideoSpritesError(f"ground points: need at least 4 marked points, got {len(uv)}")
    centred = g - g.mean(axis=0)
    if np.linalg.matrix_rank(centred, tol=1e-6) < 2:
        raise VideoSpritesError("ground points: the points lie on one line; mark points spread over the floor")
    obj = np.c_[g, np.zeros(len(g))].astype(np.float32)
    w, h = int(image_size[0]), int(image_size[1])
    if K is None:
        K0 = np.array([[max(w, h), 0, (w - 1) / 2.0], [0, max(w, h), (h - 1) / 2.0], [0, 0, 1]])
        flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO |
                 cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
        try:
            _, K, dist, rvecs, tvecs = cv2.calibrateCamera([obj], [uv.astype(np.float32)], (w, h), K0,
                                                           np.zeros(5), flags=flags)
        except cv2.error as err:
            raise VideoSpritesError(f"ground points: calibration failed ({err.msg.strip()})") from None
        rvec, tvec = rvecs[0], tvecs[0]
    else:
        K = np.asarray(K, float)
        dist = np.zeros(5) if dist is None else np.asarray(dist, float)
        ok, rvec, tvec = cv2.solvePnP(obj, uv, K, dist)
        if not ok:
            raise VideoSpritesError("ground points: no camera pose fits the points")
    R, _ = cv2.Rodrigues(rvec)
    R, t = _z_up(R, tvec.ravel())
    if (-R.T @ t)[2] <= 0:
        raise VideoSpritesError("ground points: the fitted camera is not above the ground; check the points")
    cam = Camera((w, h), K=K, dist=dist, R=R, t=t)
    return cam, reprojection_error(cam, g, uv)


def read_ground_points(path):
    """Read ``u,v,x,y`` rows (pixels, metres) from a CSV file; a header row is allowed."""
    rows = []
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            for n, row in enumerate(csv.reader(fh), start=1):
                if not row or row[0].strip().startswith("#"):
                    continue
                try:
                    rows.append([float(v) for v in row[:4]])
                    if len(row) < 4:
                        raise ValueError
                except ValueError:
                    if n == 1:
                        continue  # header
                    raise VideoSpritesError(f"{path}: line {n}: expected u,v,x,y numbers") from None
    except OSError as err:
        raise VideoSpritesError(f"{path}: cannot read ground points ({err.strerror})") from None
    if not rows:
        raise VideoSpritesError(f"{path}: no ground points found")
    a = np.array(rows)
    return a[:, :2], a[:, 2:4]


def calibrate_checkerboard(source, board, square, ground_view=0, max_views=40, progress=None):
    """Camera from checkerboard views; the board in ``ground_view`` lies on the ground.

    Parameters
    ----------
    source : str
        Video, image folder or printf pattern showing the board.
    board : (int, int)
        Inner corners per row and per column (e.g. (9, 6)).
    square : float
        Square side in metres.
    ground_view : int
        Which usable view (in order) has the board lying on the floor.
    max_views : int
        Use at most this many views, spread over the source.

    Returns
    -------
    camera : Camera
    rms : float
        Reprojection error in pixels.
    """
    cols, rows = int(board[0]), int(board[1])
    if cols < 2 or rows < 2 or not square > 0:
        raise VideoSpritesError("checkerboard: board needs at least 2x2 inner corners and a positive square size")
    clip = open_footage(source)
    step = max(clip.count // (max_views * 3), 1)
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    objs, imgs, found_frames = [], [], []
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    for i, frame in clip.frames(step=step):
        gray = cv2.cvtColor(frame[..., :3], cv2.COLOR_BGR2GRAY)
        ok, corners = cv2.findChessboardCorners(gray, (cols, rows),
                                                cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit)
            objs.append(obj)
            imgs.append(corners)
            found_frames.append(i)
            if len(objs) >= max_views:
                break
    if not objs:
        raise VideoSpritesError(f"{source}: calibration pattern not found (looked for a {cols}x{rows} "
                                "inner-corner checkerboard)")
    if ground_view >= len(objs):
        raise VideoSpritesError(f"{source}: the board was found in {len(objs)} views; ground view "
                                f"{ground_view} does not exist")
    flags = 0 if len(objs) >= 3 else (cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST |
                                      cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(objs, imgs, clip.size, None, None, flags=flags)
    R, _ = cv2.Rodrigues(rvecs[ground_view])
    R, t = _z_up(R, tvecs[ground_view].ravel())
    return Camera(clip.size, K=K, dist=dist.ravel(), R=R, t=t), float(rms)
