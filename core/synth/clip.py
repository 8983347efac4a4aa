"""Synthetic footage with exact ground truth: the ``synth`` subcommand.

A procedurally animated quadruped (:mod:`core.synth.creature`) walks, turns,
stops and runs on a flat floor seen by a calibrated pinhole camera
(:func:`core.synth.scene.synth_camera`), in front of green paper or a tiled
floor plate, with a soft contact shadow. Every frame comes with the truth:
ground position, heading, gait phase, speed, state, whether the creature is
fully inside the frame, its bounding box and lowest silhouette pixel, and
optionally the exact alpha matte and shadow opacity.

Each frame is composed as (per pixel, values in [0, 1])::

    ground = background * (1 - shadow)
    frame  = creature_premultiplied + ground * (1 - alpha) + sensor_noise

so ``alpha`` (``OUT.masks.npy``) and ``shadow`` (``OUT.shadow.npy``) are the
true mattes of what is in the video. The truth JSON format is described in
``docs/synth.md``.
"""

import contextlib
import json
import math
import operator
import os
import secrets

import cv2
import numpy as np

from ..errors import VideoSpritesError
from ..io.atomic import probe_writable
from ..io.json_files import read_json
from ..io.npystream import NpyStreamWriter
from ..progress import check_cancel, report
from .creature import LEGS, RUN_THRESHOLD, STOP_SPEED, FootPlanter, Walker, dimensions, pose
from .scene import CreatureRasteriser, NoiseBank, green_background, plate_background, synth_camera

__all__ = ["TRUTH_FORMAT", "TRUTH_VERSION", "BACKGROUNDS", "SynthScene", "render_frames", "synthesize", "load_truth",
           "truth_arrays", "output_paths"]

TRUTH_FORMAT = "video-sprites-synth-truth"
TRUTH_VERSION = 1
BACKGROUNDS = ("green", "plate")
MIN_SIDE, MAX_SIDE = 32, 4096
MAX_FRAMES = 10_000_000


def _validate(frames, seed, size, background, fps):
    try:
        frames = operator.index(frames)
        seed = operator.index(seed)
        w, h = (operator.index(v) for v in size)
    except (TypeError, ValueError):
        raise VideoSpritesError(f"frames, seed and size must be integers "
                                f"(got frames={frames!r}, seed={seed!r}, size={size!r})") from None
    if not 1 <= frames <= MAX_FRAMES:
        raise VideoSpritesError(f"frames must be between 1 and {MAX_FRAMES} (got {frames})")
    if seed < 0:
        raise VideoSpritesError(f"seed must be a non-negative integer (got {seed})")
    if not (MIN_SIDE <= w <= MAX_SIDE and MIN_SIDE <= h <= MAX_SIDE):
        raise VideoSpritesError(f"size {w}x{h}: width and height must be between "
                                f"{MIN_SIDE} and {MAX_SIDE} pixels")
    if w % 2 or h % 2:
        # the mp4v encoder silently drops an odd last row/column
        raise VideoSpritesError(f"size {w}x{h}: width and height must be even")
    if background not in BACKGROUNDS:
        raise VideoSpritesError(f"background must be one of {', '.join(BACKGROUNDS)} "
                                f"(got {background!r})")
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise VideoSpritesError(f"fps must be a number (got {fps!r})") from None
    if not (math.isfinite(fps) and 1.0 <= fps <= 240.0):
        raise VideoSpritesError(f"fps must be between 1 and 240 (got {fps})")
    return frames, seed, (w, h), background, fps


def _r(x, nd=6):
    return round(float(x), nd)


def _longest_run_centre(row):
    """Centre column of the longest run of true values in a boolean row."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], row.astype(np.int8), [0]])))
    starts, ends = edges[0::2], edges[1::2]  # run k covers starts[k] .. ends[k] - 1
    k = int(np.argmax(ends - starts))
    return (starts[k] + ends[k] - 1) / 2


def _clip(origin, shape, w, h):
    """Frame and layer slices of a layer placed at ``origin``, or None if off-screen."""
    x0, y0 = origin
    lh, lw = shape[:2]
    fx0, fy0, fx1, fy1 = max(x0, 0), max(y0, 0), min(x0 + lw, w), min(y0 + lh, h)
    if fx1 <= fx0 or fy1 <= fy0:
        return None
    return ((slice(fy0, fy1), slice(fx0, fx1)),
            (slice(fy0 - y0, fy1 - y0), slice(fx0 - x0, fx1 - x0)))


class SynthScene:
    """One synthetic clip's fixed parts: camera, background, noise and the walker.

    Parameters
    ----------
    size : (int, int)
        Image width and height (even, 32 to 4096).
    seed : int
        Everything random (path, background, noise) derives from it.
    background : {"green", "plate"}
    fps : float

    Notes
    -----
    The path depends only on ``seed``, ``fps`` and the image's aspect ratio;
    the background and noise streams are separate, so switching background
    does not change where the creature walks.
    """

    def __init__(self, size=(320, 240), seed=0, background="green", fps=30.0):
        _, self.seed, self.size, self.background, self.fps = _validate(1, seed, size, background, fps)
        self.camera = synth_camera(self.size)
        self._fn = (self.camera.K[0, 0] / self.size[0], self.camera.K[1, 1] / self.size[1])
        self._rast = CreatureRasteriser(self.camera)
        rng_bg = np.random.default_rng([self.seed, 2])
        if self.background == "green":
            self.plate = green_background(self.size, rng_bg)
        else:
            self.plate = plate_background(self.camera, rng_bg)
        self.plate.setflags(write=False)
        self._noise_seed = [self.seed, 3]
        self._path_seed = [self.seed, 1]

    # The walker steers in normalised image coordinates (0..1 across the image)
    # computed from f/W and f/H, which depend only on the aspect ratio, so the
    # path is the same at every image size of one aspect ratio.
    def _view(self, xy):
        xc = self.camera.R @ np.array([xy[0], xy[1], 0.0]) + self.camera.t
        return 0.5 + xc[0] / xc[2] * self._fn[0], 0.5 + xc[1] / xc[2] * self._fn[1]

    def _unview(self, uv):
        d = self.camera.R.T @ np.array([(uv[0] - 0.5) / self._fn[0], (uv[1] - 0.5) / self._fn[1], 1.0])
        c = self.camera.centre
        return c[:2] - c[2] / d[2] * d[:2]

    def header(self, frames):
        """The truth file's fields other than ``frames``."""
        return {
            "format": TRUTH_FORMAT, "version": TRUTH_VERSION, "fps": self.fps, "frame_count": int(frames),
            "image_size": list(self.size), "seed": self.seed, "background": self.background,
            "camera": self.camera.to_json(),
            "creature": dict(dimensions(), legs=list(LEGS)),
            "states": {"stop_below_speed": STOP_SPEED, "run_from_speed": RUN_THRESHOLD},
        }

    def frames(self, frames):
        """Yield ``(bgr, alpha, shadow, row)`` for ``frames`` frames from the start.

        ``bgr`` is (H, W, 3) uint8, ``alpha`` and ``shadow`` (H, W) uint8 (0-255),
        ``row`` the frame's truth dict. Arrays are fresh for every frame.
        """
        w, h = self.size
        centre = self._unview((0.5, 0.56))
        walker = Walker(np.random.default_rng(self._path_seed), self.fps, self._view, self._unview, centre)
        noise = NoiseBank(self.size, np.random.default_rng(self._noise_seed))
        planter = FootPlanter()
        rast = self._rast
        for index in range(int(frames)):
            m = walker.sample()
            p = pose(m, planter)
            layer, lorig = rast.creature_layer(p)
            shade, sorig = rast.shadow_layer(p, (m["x"], m["y"]), m["heading"])
            frame = self.plate.copy()
            alpha = np.zeros((h, w), np.uint8)
            shadow = np.zeros((h, w), np.uint8)

            cut = _clip(sorig, shade.shape, w, h)
            if cut is not None:
                fs, ls = cut
                s = shade[ls]
                shadow[fs] = s
                region = frame[fs].astype(np.uint16)
                frame[fs] = (region * (255 - s[..., None].astype(np.uint16)) + 127) // 255
            cut = _clip(lorig, layer.shape, w, h)
            if cut is not None:
                fs, ls = cut
                lay = layer[ls]
                a = lay[..., 3]
                alpha[fs] = a
                region = frame[fs].astype(np.uint16)
                under = (region * (255 - a[..., None].astype(np.uint16)) + 127) // 255
                frame[fs] = np.minimum(under + lay[..., :3], 255)
            noise.apply(frame)
            yield frame, alpha, shadow, self._row(index, m, p, layer, lorig, alpha, cut)
            walker.advance()

    def _row(self, index, m, p, layer, lorig, alpha, cut):
        w, h = self.size
        a = layer[..., 3]
        rows = np.flatnonzero(a.any(axis=1))
        cols = np.flatnonzero(a.any(axis=0))
        x0, y0 = lorig
        full = (x0 + cols[0], y0 + rows[0], x0 + cols[-1] + 1, y0 + rows[-1] + 1)
        inside = bool(full[0] >= 1 and full[1] >= 1 and full[2] <= w - 1 and full[3] <= h - 1)
        bbox = None
        if cut is not None:
            fs, _ls = cut
            vis = alpha[fs]
            vr, vc = np.flatnonzero(vis.any(axis=1)), np.flatnonzero(vis.any(axis=0))
            if len(vr):
                bbox = [int(fs[1].start + vc[0]), int(fs[0].start + vr[0]),
                        int(fs[1].start + vc[-1] + 1), int(fs[0].start + vr[-1] + 1)]
        solid = a >= 128
        srows = np.flatnonzero(solid.any(axis=1))
        if len(srows) == 0:  # a creature so small that nothing is half covered
            solid, srows = a > 0, rows
        r = srows[-1]
        lowest = [_r(x0 + _longest_run_centre(solid[r]), 1), int(y0 + r)]
        g3 = np.array([m["x"], m["y"], 0.0])
        gpx = self._rast.project(g3)
        return {
            "index": index, "time": _r(index / self.fps),
            "ground": [_r(m["x"]), _r(m["y"])], "heading": _r(m["heading"]),
            "phase": _r(m["phase"]) % 1.0, "speed": _r(m["speed"]), "state": m["state"],
            "inside": inside, "bbox": bbox, "lowest_point": lowest,
            "ground_px": [_r(gpx[0], 4), _r(gpx[1], 4)], "depth": _r(self._rast.depth(g3)),
            "stance": [bool(s) for s in p["stance"]],
            "feet": [[_r(v, 5) for v in f] for f in p["feet"]],
        }


def render_frames(frames=300, seed=0, size=(320, 240), background="green", fps=30.0):
    """Synthetic frames in memory, without writing anything.

    Parameters are those of :func:`synthesize`. Arguments are checked now,
    before the first frame is asked for.

    Returns
    -------
    iterator of (bgr, alpha, shadow, row)
        ``bgr`` (H, W, 3) uint8 as it goes into the video; ``alpha`` (H, W)
        uint8 true creature coverage; ``shadow`` (H, W) uint8 true shadow
        opacity; ``row`` the frame's truth dict (see ``docs/synth.md``). The
        scene's header (camera, sizes) is ``SynthScene(...).header(frames)``.

    Examples
    --------
    >>> for bgr, alpha, shadow, row in render_frames(frames=10):  # doctest: +SKIP
    ...     print(row["state"], row["bbox"])
    """
    frames = _validate(frames, seed, size, background, fps)[0]
    return SynthScene(size, seed, background, fps).frames(frames)


def output_paths(out_path):
    """The files one run writes, by role: ``video``, ``truth``, ``masks``, ``shadow``."""
    out = os.path.abspath(os.fspath(out_path))
    stem = out[:-4] if out.lower().endswith(".mp4") else out
    return {"video": out, "truth": stem + ".json", "masks": stem + ".masks.npy",
            "shadow": stem + ".shadow.npy"}


def _check_output(out_path):
    out = os.path.abspath(os.fspath(out_path))
    if not out.lower().endswith(".mp4"):
        raise VideoSpritesError(f"{out_path}: output must be an .mp4 file")
    folder = os.path.dirname(out)
    if not os.path.isdir(folder):
        raise VideoSpritesError(f"cannot write {out_path}: folder {folder} does not exist")
    try:
        probe_writable(folder)
    except OSError as err:
        raise VideoSpritesError(f"cannot write {out_path}: folder {folder} is not writable "
                                f"({err.strerror or err})") from None
    if os.path.isdir(out):
        raise VideoSpritesError(f"cannot write {out_path}: it is a folder")


def _temp_beside(path):
    """Create an empty hidden temp file beside ``path`` (umask permissions, unlike mkstemp)."""
    folder, name = os.path.split(path)
    ext = os.path.splitext(name)[1]  # OpenCV picks the container from it
    for _attempt in range(100):
        tmp = os.path.join(folder, f".{name}.{secrets.token_hex(4)}.partial{ext}")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return tmp
        except FileExistsError:
            continue
        except OSError as err:
            raise VideoSpritesError(f"cannot write {path}: {err.strerror}") from None
    raise VideoSpritesError(f"cannot write {path}: no free temporary name in {folder}")


def synthesize(out_path, frames=300, seed=0, size=(320, 240), background="green", fps=30.0,
               masks=False, progress=None, cancel=None):
    """Render a synthetic clip to ``out_path`` (.mp4) with its truth beside it.

    Writes ``OUT.mp4`` (mp4v), ``OUT.json`` (the truth) and, with ``masks``,
    ``OUT.masks.npy`` (N, H, W) uint8 alpha and ``OUT.shadow.npy`` (N, H, W)
    uint8 shadow opacity. Everything is built under temporary names in the
    same folder and renamed into place at the end, replacing earlier files of
    the same names; on error or cancel nothing is left and earlier files are
    untouched. Without ``masks``, stale ``OUT.masks.npy``/``OUT.shadow.npy``
    from an earlier run are removed (they would not match the new video).
    Memory does not grow with ``frames`` beyond the truth rows (~2 kB each).

    Parameters
    ----------
    out_path : str or os.PathLike
        Video file to write; must end in ``.mp4``; its folder must exist.
    frames : int
        Number of frames (>= 1).
    seed : int
        Same seed, same arguments -> identical frames and truth.
    size : (int, int)
        Width and height in pixels, even, 32 to 4096.
    background : {"green", "plate"}
        Green paper, or a static tiled floor (for background subtraction).
    fps : float
        Frame rate, 1 to 240.
    masks : bool
        Also write the true alpha and shadow arrays.
    progress, cancel : callable, optional
        See :mod:`core.progress`.

    Returns
    -------
    dict
        The truth, equal to what :func:`load_truth` reads back.

    Raises
    ------
    VideoSpritesError
        Bad arguments, or the output cannot be written.
    Cancelled
        When ``cancel()`` returned true; nothing was written.
    """
    frames, seed, size, background, fps = _validate(frames, seed, size, background, fps)
    _check_output(out_path)
    paths = output_paths(out_path)
    scene = SynthScene(size, seed, background, fps)
    w, h = size
    wanted = ["video", "truth"] + (["masks", "shadow"] if masks else [])
    tmps = {}
    writer = None
    stores = []
    try:
        for role in wanted:
            tmps[role] = _temp_beside(paths[role])
        writer = cv2.VideoWriter(tmps["video"], cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        if not writer.isOpened():
            raise VideoSpritesError(f"cannot write {paths['video']}: OpenCV could not open an mp4v "
                                    f"video writer for it")
        if masks:
            stores = [NpyStreamWriter(tmps["masks"], (h, w), np.uint8),
                      NpyStreamWriter(tmps["shadow"], (h, w), np.uint8)]
        header = scene.header(frames)
        header["video"] = os.path.basename(paths["video"])
        header["masks"] = os.path.basename(paths["masks"]) if masks else None
        header["shadow"] = os.path.basename(paths["shadow"]) if masks else None
        rows = []
        with open(tmps["truth"], "w", encoding="utf-8") as fh:
            fh.write("{\n")
            for key, value in header.items():
                fh.write(f"  {json.dumps(key)}: {json.dumps(value)},\n")
            fh.write('  "frames": [\n')
            step = max(1, frames // 200)
            for bgr, alpha, shadow, row in scene.frames(frames):
                check_cancel(cancel)
                writer.write(bgr)
                for store, arr in zip(stores, (alpha, shadow)):
                    store.append(arr)
                fh.write(("    " if not rows else ",\n    ") + json.dumps(row))
                rows.append(row)
                if row["index"] % step == 0:
                    report(progress, row["index"] / frames, f"frame {row['index'] + 1} of {frames}")
            fh.write("\n  ]\n}\n")
            fh.flush()
            os.fsync(fh.fileno())
        writer.release()
        writer = None
        for store in stores:
            store.close()
        # the truth goes last: a truth file beside a video means the set is whole
        for role in ["masks", "shadow", "video", "truth"]:
            if role in tmps:
                os.replace(tmps.pop(role), paths[role])
        if not masks:
            for role in ("masks", "shadow"):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(paths[role])
    except OSError as err:
        raise VideoSpritesError(f"cannot write {paths['video']}: {err}") from None
    finally:
        if writer is not None:
            writer.release()
        for store in stores:
            store.close()
        for tmp in tmps.values():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    report(progress, 1.0, f"wrote {frames} frames")
    header["frames"] = rows
    return header


_ROW_KEYS = ("index", "ground", "heading", "phase", "speed", "state", "inside", "bbox",
             "lowest_point", "ground_px")


def load_truth(path):
    """Read and check a truth JSON written by :func:`synthesize`.

    Returns
    -------
    dict
        As written; ``Camera.from_json(truth["camera"])`` gives the camera and
        :func:`truth_arrays` the per-frame fields as arrays.
    """
    d = read_json(path, "synth truth file")
    if d.get("format") != TRUTH_FORMAT:
        raise VideoSpritesError(f"{path}: not a {TRUTH_FORMAT} file")
    if d.get("version") != TRUTH_VERSION:
        raise VideoSpritesError(f"{path}: truth version {d.get('version')!r} is not supported")
    frames = d.get("frames")
    if not isinstance(frames, list) or len(frames) != d.get("frame_count"):
        raise VideoSpritesError(f"{path}: frames list does not match frame_count")
    for k, row in enumerate(frames):
        if not isinstance(row, dict) or any(key not in row for key in _ROW_KEYS) or row["index"] != k:
            raise VideoSpritesError(f"{path}: frame {k}: truth row is incomplete or out of order")
    return d


def truth_arrays(truth):
    """Per-frame truth as numpy arrays (``bbox`` rows are -1 where not visible).

    Returns
    -------
    dict
        ``ground`` (N, 2), ``heading``, ``phase``, ``speed``, ``depth`` (N,),
        ``state`` (N,) str, ``inside`` (N,) bool, ``bbox`` (N, 4) int,
        ``lowest_point`` (N, 2), ``ground_px`` (N, 2), ``stance`` (N, 4) bool,
        ``feet`` (N, 4, 3).
    """
    f = truth["frames"]
    out = {k: np.array([r[k] for r in f], float) for k in
           ("ground", "heading", "phase", "speed", "depth", "lowest_point", "ground_px", "feet")}
    out["state"] = np.array([r["state"] for r in f])
    out["inside"] = np.array([r["inside"] for r in f], bool)
    out["stance"] = np.array([r["stance"] for r in f], bool).reshape(len(f), 4)
    out["bbox"] = np.array([r["bbox"] if r["bbox"] is not None else [-1] * 4 for r in f], int).reshape(len(f), 4)
    return out
