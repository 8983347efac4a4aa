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
import math
from dataclasses import fields

import cv2
import numpy as np

from ..errors import VideoSpritesError
from .camera import Camera
from .footage import open_footage
from .options import ExtractOptions

__all__ = ["calibrate_checkerboard", "calibrate_ground_points", "read_ground_points", "reprojection_error",
           "check_ground_marks", "calibrate_marks", "marker_errors", "describe_fit", "check_sees_ground",
           "recalibrated_options", "MAX_RMS_PX", "MAX_RMS_DIAGONAL"]

#: a fit of marked ground points whose RMS reprojection error exceeds this many pixels, or this
#: fraction of the picture's diagonal if that is more, is refused: the marks and their floor
#: coordinates disagree (a typed coordinate, a mark on the wrong corner). Marks put by eye land within
#: a pixel or two; one floor coordinate 2.4 m off gave 9.9 px RMS on a 240 x 180 picture.
MAX_RMS_PX = 3.0
MAX_RMS_DIAGONAL = 0.005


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


# -- marked ground points named by the front end (Blender's calibration markers) -------------------

def _names(names, n):
    return [str(v) for v in names] if names is not None else [f"point {k + 1}" for k in range(n)]


def _spread(points, tol):
    """Whether ``points`` (N, 2) span a plane: not all on one line (nor all at one place)."""
    centred = np.asarray(points, float) - np.mean(points, axis=0)
    s = np.linalg.svd(centred, compute_uv=False) if len(centred) else np.zeros(2)
    return len(s) >= 2 and s[1] > tol * max(s[0], 1e-12)


def check_ground_marks(image_uv, ground_xy, image_size, names=None, what="marker"):
    """Refuse marked ground points that cannot calibrate a camera, naming the mark at fault.

    Parameters
    ----------
    image_uv : array_like (N, 2)
        Pixel positions (OpenCV: pixel centres at integers), or NaN for a
        mark the front end could not place in the picture (behind the view).
    ground_xy : array_like (N, 2)
        Floor coordinates, metres.
    image_size : (int, int)
        The footage's width and height.
    names : sequence of str, optional
        The marks' names for the messages (default ``point 1``, ...).
    what : str
        What a mark is called in the messages ("marker").

    Raises
    ------
    VideoSpritesError
        Fewer than four marks; a mark off the picture (naming it and its
        pixel); two marks on one pixel or one floor point; every floor
        coordinate on one line, or every mark on one line of the picture.
    """
    uv = np.asarray(image_uv, float).reshape(-1, 2)
    g = np.asarray(ground_xy, float).reshape(-1, 2)
    n = len(uv)
    names = _names(names, n)
    if n < 4:
        listed = f" ({', '.join(names)})" if n else ""
        raise VideoSpritesError(f"calibration needs at least 4 {what}s on the floor, {n} given{listed}; "
                                f"add {4 - n} more")
    w, h = int(image_size[0]), int(image_size[1])
    for k in range(n):
        if not np.all(np.isfinite(g[k])):
            raise VideoSpritesError(f"{what} {names[k]!r}: its floor coordinates {tuple(g[k])} are not numbers")
        u, v = uv[k]
        if not (np.isfinite(u) and np.isfinite(v)):
            raise VideoSpritesError(f"{what} {names[k]!r} is behind the camera, not on the footage frame; "
                                    "move it onto the picture")
        # pixel centres at integers: the picture spans -0.5 .. size - 0.5
        if not (-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5):
            raise VideoSpritesError(f"{what} {names[k]!r} is off the footage frame (at pixel {u:.0f}, {v:.0f} of "
                                    f"a {w}x{h} picture); move it onto the picture")
    for a in range(n):
        for b in range(a + 1, n):
            if np.hypot(*(g[a] - g[b])) < 1e-6:
                raise VideoSpritesError(f"{what}s {names[a]!r} and {names[b]!r} have the same floor coordinates "
                                        f"({g[a][0]:g}, {g[a][1]:g}); give each its own floor point")
            if np.hypot(*(uv[a] - uv[b])) < 0.5:
                raise VideoSpritesError(f"{what}s {names[a]!r} and {names[b]!r} sit on the same pixel; "
                                        "place each on its own floor point")
    if not _spread(g, 1e-3):
        raise VideoSpritesError(f"the {what}s' floor coordinates lie on one line ({', '.join(names)}); at least "
                                "one must lie off the line of the others (a rectangle's corners, say)")
    if not _spread(uv, 1e-3):
        raise VideoSpritesError(f"the {what}s lie on one line of the picture ({', '.join(names)}); spread them "
                                "over the floor")


def marker_errors(camera, ground_xy, image_uv):
    """Pixel distance between each projected ground point and its mark, (N,)."""
    g = np.asarray(ground_xy, float).reshape(-1, 2)
    uv = camera.project(np.c_[g, np.zeros(len(g))])
    return np.hypot(*(uv - np.asarray(image_uv, float).reshape(-1, 2)).T)


def describe_fit(errors, names=None, what="marker"):
    """One line on how well a camera reprojects the marks.

    For example ``"reprojects within 0.40 px RMS over 6 markers (worst: Marker.003, 0.71 px)"``.
    """
    e = np.asarray(errors, float).ravel()
    names = _names(names, len(e))
    rms = float(np.sqrt(np.mean(e ** 2))) if len(e) else float("nan")
    worst = int(np.argmax(e))
    return (f"reprojects within {rms:.2f} px RMS over {len(e)} {what}s "
            f"(worst: {names[worst]}, {e[worst]:.2f} px)")


def calibrate_marks(image_uv, ground_xy, image_size, names=None, what="marker"):
    """:func:`calibrate_ground_points` for marks named by the front end.

    Checks the marks first (:func:`check_ground_marks`), and refuses a fit
    worse than :data:`MAX_RMS_PX` (or :data:`MAX_RMS_DIAGONAL` of the
    picture's diagonal) naming the worst mark.

    Returns
    -------
    camera : Camera
    errors : ndarray (N,)
        Each mark's reprojection error, pixels.
    summary : str
        :func:`describe_fit`'s line.
    """
    names = _names(names, len(np.asarray(image_uv).reshape(-1, 2)))
    check_ground_marks(image_uv, ground_xy, image_size, names, what)
    cam, _ = calibrate_ground_points(image_uv, ground_xy, image_size)
    check_sees_ground(cam, "the calibrated camera")
    errors = marker_errors(cam, ground_xy, image_uv)
    rms = float(np.sqrt(np.mean(errors ** 2)))
    if not rms <= max(MAX_RMS_PX, MAX_RMS_DIAGONAL * float(np.hypot(*image_size))):
        worst = int(np.argmax(errors))
        raise VideoSpritesError(f"the {what}s do not fit one camera: the best one {describe_fit(errors, names, what)}"
                                f"; check {names[worst]!r}: its floor coordinates and where it sits on the picture")
    return cam, errors, describe_fit(errors, names, what)


def check_sees_ground(camera, name="camera", min_down_deg=1.0):
    """Refuse a pinhole camera that does not look down at the floor.

    The ray through the picture's centre (the principal point) must point at
    least ``min_down_deg`` below the horizon, from a centre above the ground:
    a camera that looks level or up sees the floor in a thin band at most, and
    ground points near its horizon are far away and ill-measured.

    Raises
    ------
    VideoSpritesError
        Naming the camera, its height or how far above the horizon it looks.
    """
    c = camera.centre
    if not c[2] > 0:
        raise VideoSpritesError(f"{name} is {'on' if c[2] == 0 else 'below'} the ground (height {c[2]:.3g} m); "
                                "it must look down at the floor from above")
    w, h = camera.image_size
    d = camera.pixel_rays(np.array([(w - 1) / 2.0, (h - 1) / 2.0]))
    down = math.degrees(math.asin(float(np.clip(-d[2], -1.0, 1.0))))
    if down < min_down_deg:
        where = "level with the horizon" if abs(down) < min_down_deg else f"{-down:.1f} degrees above the horizon"
        raise VideoSpritesError(f"{name} does not see the ground: the centre of its view points {where}; tilt "
                                f"it down at the floor (at least {min_down_deg:g} degree below the horizon)")


def recalibrated_options(params):
    """The options a library was extracted with, to extract it again with a calibrated camera.

    Parameters
    ----------
    params : dict
        The manifest's ``params`` (every option and what extraction chose).

    Returns
    -------
    ExtractOptions
        The recorded options, less those a camera file sets (the camera
        model, the scale, the known length, the subject's height) and the
        turned copies (a calibrated camera is not a view from straight above).
    """
    names = {f.name for f in fields(ExtractOptions)}
    kept = {k: v for k, v in dict(params or {}).items() if k in names}
    for key in ("key_colour", "between"):
        if kept.get(key) is not None:
            kept[key] = tuple(kept[key])
    kept.update(camera_model="auto", scale=None, known_length=None, between=None, subject_height=None, turns=1)
    opts = ExtractOptions(**kept)
    opts.validate()
    return opts
