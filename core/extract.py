"""Footage to sprite library (paper Sections 2 and 2.1), streaming.

Two passes over the clip. The first samples frames spread over it to choose
and fit the key, build the background model and size the billboard raster.
The second keys every frame, finds the subject(s), drops unusable frames
(subject missing, touching the frame border, cut by the raster, merged with
another subject, not moving), corrects perspective and streams each sprite to
disk. Peak memory depends on the frame size and the sample count, never on
the clip's length.
"""

import os
import shutil
import time
from dataclasses import asdict, dataclass, field

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from .billboard import Raster, billboard_homography, ground_point, warp_to_billboard
from .camera import Camera, load_camera
from .errors import VideoSpritesError
from .footage import open_footage
from .keying import apply_key, choose_key, fit_key, frame_background
from .library import file_sha256
from .library_writer import LibraryWriter
from .progress import check_cancel, report
from .subjects import Subject, find_subjects, subject_alpha

__all__ = ["ExtractOptions", "ExtractResult", "extract", "library_paths", "DROP_REASONS"]

DROP_REASONS = ("missing", "border", "cut", "merged", "still")


@dataclass
class ExtractOptions:
    """Parameters of :func:`extract` (all recorded in the library's manifest).

    Attributes
    ----------
    key : {"auto", "chroma", "difference", "alpha"}
        Keying method; ``auto`` decides from the footage.
    key_colour : (int, int, int) or None
        RGB chroma-key colour; estimated from the footage when None.
    mirror : bool
        Add a mirrored copy of every sprite.
    subjects : int
        Number of subjects to track, each into its own library.
    min_motion : float
        Drop frames whose subject moves slower than this (metres per second).
    min_area : int or None
        Smallest subject in pixels (default: 0.02% of the frame, at least 20).
    raster_height : int or None
        Billboard raster height in pixels (default: the footage's own
        resolution at the nearest sprite, at most 256).
    samples : int
        Frames sampled for the key, the background and the raster size.
    softness : float
        Width of the key's soft edge relative to the default.
    shadow_min : float
        Darkest background scaling still counted as shadow (difference key).
    scale : float
        Metres per pixel of a top-down view without a camera file.
    fps : float or None
        Frame rate override (image sequences default to 30).
    start, stop : int or None
        Use only frames ``start <= i < stop`` of the footage.
    smooth : float
        Standard deviation, in frames, of the smoothing of each run's ground
        track (0: positions exactly as measured).
    """

    key: str = "auto"
    key_colour: tuple = None
    mirror: bool = False
    subjects: int = 1
    min_motion: float = 0.0
    min_area: int = None
    raster_height: int = None
    samples: int = 40
    softness: float = 1.0
    shadow_min: float = 0.5
    scale: float = 0.001
    fps: float = None
    start: int = 0
    stop: int = None
    smooth: float = 6.0

    def validate(self):
        if self.key not in ("auto", "chroma", "difference", "alpha"):
            raise VideoSpritesError(f"unknown key {self.key!r}; choose auto, chroma, difference or alpha")
        if self.subjects < 1:
            raise VideoSpritesError("subjects must be at least 1")
        if self.min_motion < 0:
            raise VideoSpritesError("min-motion must not be negative")
        if self.raster_height is not None and not 16 <= self.raster_height <= 2048:
            raise VideoSpritesError("raster height must be between 16 and 2048 pixels")
        if self.samples < 5:
            raise VideoSpritesError("samples must be at least 5")
        if not self.scale > 0:
            raise VideoSpritesError("scale must be positive")
        if self.smooth < 0:
            raise VideoSpritesError("smooth must not be negative")
        if self.start < 0 or (self.stop is not None and self.stop <= self.start):
            raise VideoSpritesError(f"frame range {self.start}:{self.stop} is empty")
        if self.key_colour is not None and (len(self.key_colour) != 3 or
                                            not all(0 <= int(c) <= 255 for c in self.key_colour)):
            raise VideoSpritesError("key colour must be three values from 0 to 255 (R,G,B)")


@dataclass
class ExtractResult:
    """What :func:`extract` did."""

    libraries: list
    key: str
    key_reason: str
    frames: int
    kept: list
    dropped: list
    raster: dict
    seconds: float
    params: dict = field(default_factory=dict)

    def summary(self):
        """Human-readable lines."""
        lines = [f"key: {self.key} ({self.key_reason})",
                 f"frames read: {self.frames} in {self.seconds:.1f} s ({self.frames / max(self.seconds, 1e-9):.0f}/s)",
                 f"raster: {self.raster['width']}x{self.raster['height']} px at "
                 f"{self.raster['metres_per_pixel'] * 1000:.2f} mm/px"]
        for path, kept, dropped in zip(self.libraries, self.kept, self.dropped):
            why = ", ".join(f"{n} {r}" for r, n in dropped.items() if n) or "none"
            lines.append(f"{path}: {kept} sprites; dropped: {why}")
        return lines


def library_paths(dest, subjects):
    """Library folder(s) written for ``subjects`` subjects: ``dest`` or ``dest_1``, ``dest_2``, ..."""
    dest = os.path.abspath(os.fspath(dest))
    if subjects == 1:
        return [dest]
    return [f"{dest}_{k + 1}" for k in range(subjects)]


def _sample(footage, n, cancel, start=0, stop=None):
    stop = footage.count if stop is None else min(stop, footage.count)
    step = max((stop - start) // n, 1)
    out = []
    for i, frame in footage.frames(start=start, step=step):
        check_cancel(cancel)
        if i >= stop:
            break
        out.append(frame)
        if len(out) >= n:
            break
    return out


def _subject_extent(camera, sub):
    """(height above ground, width, metres per pixel) of a subject, metres."""
    uv, g = ground_point(camera, sub.mask, sub.bbox[:2], sub.centroid)
    mpp = float(camera.metres_per_pixel_at(g))
    x0, y0, x1, y1 = sub.bbox
    if camera.model == "topdown":
        r = max(abs(x0 - sub.centroid[0]), abs(x1 - sub.centroid[0]), abs(y0 - sub.centroid[1]),
                abs(y1 - sub.centroid[1]))
        return 2 * r * mpp, 2 * r * mpp, mpp
    half = max(sub.centroid[0] - x0, x1 - sub.centroid[0])
    return (uv[1] - y0) * mpp, 2 * half * mpp, mpp


def _fit_raster(camera, samples, model, opts, min_area):
    """``(raster or None, subject areas, most subjects seen apart in one sample)``."""
    heights, widths, mpps, areas = [], [], [], []
    most = 0
    for frame in samples:
        alpha, _, _ = apply_key(model, frame, alpha_only=True)
        subs = find_subjects(alpha, opts.subjects, min_area)
        most = max(most, len(subs))
        if len(subs) == opts.subjects:
            areas.extend(s.area for s in subs)
        for sub in subs:
            if sub.touches_border:
                continue
            try:
                h, w, m = _subject_extent(camera, sub)
            except VideoSpritesError:
                continue
            heights.append(h)
            widths.append(w)
            mpps.append(m)
    if not heights:
        return None, areas, most
    h_above = max(heights) * 1.3
    width = max(widths) * 1.35
    if camera.model == "topdown":
        # seen from above the subject turns in the image: a square, centred
        total_m = width = max(h_above, width)
    else:
        total_m = 1.3 * h_above  # 30% below the ground line for the shadow in front
    if opts.raster_height:
        mpp = total_m / opts.raster_height
    else:
        mpp = max(min(mpps), total_m / 256.0)
    H = int(np.ceil(total_m / mpp))
    W = int(np.ceil(width / mpp / 2.0)) * 2
    gr = H // 2 if camera.model == "topdown" else int(round(h_above / mpp))
    return Raster(max(W, 2), max(H, 2), float(mpp), min(gr, H - 1)), areas, most


_ALPHA_PAD = 8


def _pad(frame, pad):
    return cv2.copyMakeBorder(frame, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)


class _Track:
    def __init__(self):
        self.last_xy = None
        self.last_frame = None
        self.last_ground = None


def _assign(tracks, subs, max_jump):
    """Match subjects to tracks by centroid distance (Hungarian)."""
    out = [None] * len(tracks)
    if not subs:
        return out
    if all(t.last_xy is None for t in tracks):
        for k, s in enumerate(sorted(subs, key=lambda s: (s.centroid[0], s.centroid[1]))[:len(tracks)]):
            out[k] = s
        return out
    far = 1e9
    cost = np.full((len(tracks), len(subs)), far)
    for a, t in enumerate(tracks):
        for b, s in enumerate(subs):
            if t.last_xy is None:
                cost[a, b] = max_jump * 0.99
            else:
                cost[a, b] = np.hypot(s.centroid[0] - t.last_xy[0], s.centroid[1] - t.last_xy[1])
    rows, cols = linear_sum_assignment(cost)
    for a, b in zip(rows, cols):
        if cost[a, b] < max_jump:
            out[a] = subs[b]
    return out


def _raster_window(camera, raster, ground, frame_size, margin):
    """Frame window (x0, y0, x1, y1) covering a billboard at ``ground``."""
    Hm = billboard_homography(camera, ground, raster)
    corners = np.array([[0, 0, 1], [raster.width - 1, 0, 1], [raster.width - 1, raster.height - 1, 1],
                        [0, raster.height - 1, 1]], float) @ Hm.T
    corners = corners[:, :2] / corners[:, 2:]
    fw, fh = frame_size
    return (int(max(np.floor(corners[:, 0].min()) - margin, 0)), int(max(np.floor(corners[:, 1].min()) - margin, 0)),
            int(min(np.ceil(corners[:, 0].max()) + margin + 1, fw)),
            int(min(np.ceil(corners[:, 1].max()) + margin + 1, fh)))


def _union(a, b):
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


def _shift(sub, dx, dy, frame_size):
    """A window subject moved to frame coordinates, with its border flag recomputed."""
    x0, y0, x1, y1 = sub.bbox
    bbox = (x0 + dx, y0 + dy, x1 + dx, y1 + dy)
    touches = bbox[0] <= 0 or bbox[1] <= 0 or bbox[2] >= frame_size[0] or bbox[3] >= frame_size[1]
    return Subject(bbox, sub.area, (sub.centroid[0] + dx, sub.centroid[1] + dy), bool(touches), sub.mask)


def _detect(small_model, frame, count, min_area):
    """Subjects found on the frame at half size, in full-size coordinates."""
    h, w = frame.shape[:2]
    small = cv2.resize(frame[..., :3] if frame.shape[2] == 4 else frame, (w // 2, h // 2),
                       interpolation=cv2.INTER_AREA)
    if frame.shape[2] == 4:
        a_small = cv2.resize(frame[..., 3], (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        small = np.dstack([small, a_small])
    alpha, _, _ = apply_key(small_model, small, alpha_only=True)
    out = []
    for s in find_subjects(alpha, count, max(min_area // 4, 5), edge=1):
        x0, y0, x1, y1 = s.bbox
        out.append(Subject((2 * x0, 2 * y0, min(2 * x1, w), min(2 * y1, h)), 4 * s.area,
                           (2 * s.centroid[0] + 0.5, 2 * s.centroid[1] + 0.5), s.touches_border, None))
    return out


def _refine(model, camera, raster, frame, background, coarse, min_area):
    """Key the coarse subject's billboard window at full size.

    Returns ``(subject, alpha, shadow, colour, origin)`` with the arrays of the
    window, or None when the subject cannot be found there.
    """
    size = (frame.shape[1], frame.shape[0])
    x0, y0, x1, y1 = coarse.bbox
    if camera.model == "topdown":
        uv = np.asarray(coarse.centroid)
    else:
        uv = np.array([coarse.centroid[0], y1])
    g = camera.pixel_to_ground(uv)
    win = _union(_raster_window(camera, raster, g, size, 12),
                 (max(x0 - 6, 0), max(y0 - 6, 0), min(x1 + 6, size[0]), min(y1 + 6, size[1])))
    alpha, shadow, colour = apply_key(model, frame, roi=win, background=background)
    subs = find_subjects(alpha, 3, min_area)
    if not subs:
        return None
    cx, cy = coarse.centroid[0] - win[0], coarse.centroid[1] - win[1]
    best = min(subs, key=lambda s: (s.centroid[0] - cx) ** 2 + (s.centroid[1] - cy) ** 2)
    sub = _shift(best, win[0], win[1], size)
    # A component ending at a window edge that is not the frame's edge did not fit.
    bx0, by0, bx1, by1 = sub.bbox
    clipped = ((bx0 <= win[0] and win[0] > 0) or (by0 <= win[1] and win[1] > 0) or
               (bx1 >= win[2] and win[2] < size[0]) or (by1 >= win[3] and win[3] < size[1]))
    return sub, alpha, shadow, colour, (win[0], win[1]), clipped


def _sprite(camera, raster, alpha, shadow, colour, origin, sub):
    """Billboard RGBA and shadow for one subject, or None when the raster cuts it.

    ``alpha``, ``shadow`` and ``colour`` cover a window of the frame whose
    top-left pixel is ``origin``; ``sub`` is in frame coordinates.
    """
    uv, g = ground_point(camera, sub.mask, sub.bbox[:2], sub.centroid)
    wh, ww = alpha.shape
    ox, oy = origin
    sx0, sy0, sx1, sy1 = sub.bbox
    a_win = np.zeros((wh, ww), np.float32)
    sa = subject_alpha(alpha[sy0 - oy:sy1 - oy, sx0 - ox:sx1 - ox],
                       Subject((0, 0, sx1 - sx0, sy1 - sy0), sub.area, sub.centroid, False, sub.mask))
    a_win[sy0 - oy:sy1 - oy, sx0 - ox:sx1 - ox] = sa
    # Warp premultiplied colour so edges do not pick up the background's
    # colour; 8-bit throughout (OpenCV's fast paths), rounding error only
    # where alpha is tiny.
    a8 = cv2.convertScaleAbs(a_win, alpha=255.0)
    pm = cv2.multiply(colour, cv2.merge((a8, a8, a8)), scale=1.0 / 255.0)
    bb = warp_to_billboard(camera, g, raster, cv2.merge((pm, a8)), origin)
    a = bb[..., 3]
    if a.max() <= 127:
        return None
    if max(a[0].max(), a[:, 0].max(), a[:, -1].max()) > 127:
        return None  # the subject reaches past the raster: cut
    a3 = cv2.merge((a, a, a))
    rgb = cv2.divide(bb[..., :3], a3, scale=255.0)
    rgba = cv2.cvtColor(cv2.merge((rgb, a)), cv2.COLOR_BGRA2RGBA)
    sh_win = cv2.convertScaleAbs(shadow * (1.0 - a_win), alpha=255.0)
    sh8 = warp_to_billboard(camera, g, raster, sh_win, origin)
    ys, xs = np.nonzero(a > 127)
    mpp = raster.metres_per_pixel
    size = ((xs.max() - xs.min() + 1) * mpp, (ys.max() - ys.min() + 1) * mpp)
    return rgba, sh8, g, size


def _commit(writers, dests, existed):
    """Rename every finished library into place: all of them, or (new ones) none.

    When one rename fails, the libraries this call already put in place that
    did not exist before are taken away again, so several subjects never leave
    half a result. (A library replaced with ``overwrite`` cannot be brought
    back; its new version stays.)
    """
    done = []
    try:
        for k, w in enumerate(writers):
            w.__exit__(None, None, None)
            done.append(k)
    except BaseException as exc:
        for w in writers[len(done) + 1:]:
            w.__exit__(type(exc), exc, exc.__traceback__)
        for k in done:
            if not existed[k]:
                shutil.rmtree(dests[k], ignore_errors=True)
        raise


def extract(footage, dest, camera=None, options=None, overwrite=False, progress=None, cancel=None):
    """Turn a clip into sprite libraries.

    Parameters
    ----------
    footage : str
        Video file, image folder or printf pattern.
    dest : str
        Library folder (with several subjects, ``dest_1``, ``dest_2``, ...).
    camera : core.camera.Camera or str or None
        Ground-calibrated camera, or a camera JSON path; None means a top-down
        view at ``options.scale`` metres per pixel.
    options : ExtractOptions, optional
    overwrite : bool
        Replace existing libraries (only once the new ones are complete).
    progress, cancel : callable, optional
        See :mod:`core.progress`.

    Returns
    -------
    ExtractResult

    Raises
    ------
    VideoSpritesError
        Unreadable footage, bad camera, no subject found, or no usable frame.
        Nothing is written then.
    """
    t0 = time.perf_counter()
    opts = options or ExtractOptions()
    opts.validate()
    dests = library_paths(dest, opts.subjects)
    existed = [os.path.exists(d) for d in dests]
    for d in dests:
        if os.path.exists(d) and not overwrite:
            raise VideoSpritesError(f"{d} already exists; pass --overwrite to replace it")
        if not os.path.isdir(os.path.dirname(d)):
            raise VideoSpritesError(f"cannot write {d}: folder {os.path.dirname(d)} does not exist")
    clip = open_footage(footage, fps=opts.fps)
    if isinstance(camera, (str, os.PathLike)):
        camera = load_camera(camera)
    if camera is not None and tuple(camera.image_size) != tuple(clip.size):
        raise VideoSpritesError(f"camera is for {camera.image_size[0]}x{camera.image_size[1]} images but "
                                f"{clip.path} is {clip.size[0]}x{clip.size[1]}")
    min_area = opts.min_area or max(20, int(2e-4 * clip.size[0] * clip.size[1]))
    report(progress, 0.0, "sampling frames")
    samples = _sample(clip, opts.samples, cancel, opts.start, opts.stop)
    if not samples:
        raise VideoSpritesError(f"{clip.path}: no frame could be decoded in range {opts.start}:{opts.stop}")
    if opts.key == "auto":
        kind, reason = choose_key(samples, clip.channels)
    else:
        kind, reason = opts.key, "chosen"
    # Frames that are already cut-out sprites often touch their own edges;
    # a transparent margin keeps them from counting as "touching the border".
    pad = _ALPHA_PAD if kind == "alpha" else 0
    if pad:
        samples = [_pad(f, pad) for f in samples]
        if camera is not None and camera.model == "pinhole":
            K = camera.K.copy()
            K[:2, 2] += pad
            camera = Camera((clip.size[0] + 2 * pad, clip.size[1] + 2 * pad), K, camera.dist, camera.R, camera.t)
    if camera is None:
        camera = Camera((clip.size[0] + 2 * pad, clip.size[1] + 2 * pad), metres_per_pixel=opts.scale)
    model = fit_key(samples, kind, opts.key_colour, opts.shadow_min, opts.softness)
    raster, areas, most = _fit_raster(camera, samples, model, opts, min_area)
    if raster is None:
        raise VideoSpritesError(f"{clip.path}: no subject found (checked {len(samples)} frames spread over "
                                f"the clip with the {kind} key); try another --key")
    if most < opts.subjects:
        # Told before any library is begun: tracking cannot fill a library for a subject never seen.
        raise VideoSpritesError(f"{clip.path}: {opts.subjects} subjects asked for, but no more than {most} "
                                f"{'was' if most == 1 else 'were'} seen apart in the {len(samples)} frames "
                                "checked; ask for fewer subjects")
    del samples
    small_model = model.downscaled(2)
    source = {"path": os.path.abspath(clip.path), "sha256": file_sha256(clip.path) if os.path.exists(clip.path)
              else None, "kind": clip.kind, "frames": clip.count, "size": list(clip.size)}
    params = asdict(opts)
    params.update(key_chosen=kind, key_reason=reason, key_model=model.describe(), min_area_px=min_area)
    tracks = [_Track() for _ in dests]
    dropped = [dict.fromkeys(DROP_REASONS, 0) for _ in dests]
    max_jump = 0.25 * max(clip.size)
    # subject areas from frames where every subject was found apart (seeded
    # from the samples), to tell two touching subjects from one
    areas = list(areas)
    frames_read = 0
    writers = [LibraryWriter(d, raster.as_dict(), clip.fps, source, params, camera.to_json(), overwrite)
               for d in dests]
    entered = []
    try:
        for w in writers:
            entered.append(w.__enter__())
        stop = clip.count if opts.stop is None else min(opts.stop, clip.count)
        total = max(stop - opts.start, 1)
        for index, frame in clip.frames(start=opts.start):
            if opts.stop is not None and index >= opts.stop:
                break
            check_cancel(cancel)
            frames_read += 1
            if pad:
                frame = _pad(frame, pad)
            subs = _detect(small_model, frame, len(dests), min_area)
            if len(dests) > 1 and len(areas) >= 3:
                # With several subjects, the next-largest blob may be noise.
                subs = [s for s in subs if s.area >= 0.25 * np.median(areas[-200:])]
            background = frame_background(model, frame) if subs else None
            assigned = _assign(tracks, subs, max_jump) if len(dests) > 1 else [subs[0] if subs else None]
            for k, sub in enumerate(assigned):
                tr, w = tracks[k], writers[k]
                if sub is None:
                    dropped[k]["missing"] += 1
                    continue
                tr.last_xy = sub.centroid
                # Fewer components than subjects, one of them far larger than
                # a subject usually is: two subjects touch and form one blob.
                if (len(dests) > 1 and len(subs) < len(dests) and len(areas) >= 3 and
                        sub.area > 1.5 * np.median(areas[-200:])):
                    dropped[k]["merged"] += 1
                    continue
                if len(subs) == len(dests):
                    areas.append(sub.area)
                if sub.touches_border:
                    dropped[k]["border"] += 1
                    continue
                try:
                    fine = _refine(model, camera, raster, frame, background, sub, min_area)
                    if fine is None:
                        dropped[k]["missing"] += 1
                        continue
                    sub, alpha, shadow, colour, origin, clipped = fine
                    if sub.touches_border:
                        dropped[k]["border"] += 1
                        continue
                    made = None if clipped else _sprite(camera, raster, alpha, shadow, colour, origin, sub)
                except VideoSpritesError:
                    made = None
                if made is None:
                    dropped[k]["cut"] += 1
                    continue
                rgba, sh, g, size = made
                if opts.min_motion > 0:
                    prev_frame, prev_ground = tr.last_frame, tr.last_ground
                    tr.last_frame, tr.last_ground = index, g
                    if prev_frame == index - 1 and np.hypot(*(g - prev_ground)) * clip.fps < opts.min_motion:
                        dropped[k]["still"] += 1
                        continue
                w.add(rgba, sh, g, size, index)
            if frames_read % 8 == 0:
                report(progress, 0.02 + 0.96 * min(frames_read / total, 1.0), f"frame {index}")
        if frames_read == 0:
            raise VideoSpritesError(f"{clip.path}: no frame could be decoded")
        for k, w in enumerate(writers):
            if len(w) == 0:
                why = ", ".join(f"{n} {r}" for r, n in dropped[k].items() if n)
                raise VideoSpritesError(f"{clip.path}: no usable frames for {dests[k]} ({why})")
        report(progress, 0.98, "mirroring" if opts.mirror else "writing")
        kept = [len(w) for w in writers]
        # The temporal median is the plate only for a still camera; a moving one has none.
        plate = model.background if model.background is not None and not model.local else None
        for k, w in enumerate(writers):
            right = camera.right_on_ground(w.grounds)
            w.finish(mirror=opts.mirror, camera_right=right, smooth=opts.smooth, background=plate,
                     extra_manifest={"extraction": {"frames_read": frames_read, "kept": kept[k],
                                                    "dropped": dropped[k]}})
    except BaseException as exc:
        for w in reversed(entered):
            w.__exit__(type(exc), exc, exc.__traceback__)
        raise
    _commit(writers, dests, existed)
    report(progress, 1.0, "done")
    return ExtractResult(dests, kind, reason, frames_read, kept, dropped, raster.as_dict(),
                         time.perf_counter() - t0, params)
