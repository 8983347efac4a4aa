"""Footage to sprite library (paper Sections 2 and 2.1), streaming.

Two passes over the clip. The first samples frames spread over it to choose
and fit the key, build the background model and size the billboard raster.
The second keys every frame, finds the subject(s), drops unusable frames
(subject missing, touching the frame border, cut by the raster, merged with
another subject, not moving), corrects perspective and streams each sprite to
disk. Peak memory depends on the frame size and the sample count, never on
the clip's length.

Without a calibrated camera the first pass also picks the uncalibrated model
(top-down or a level side view) and its scale (a known length, the subject's
height, or an assumed 1 mm per pixel), and finds out whether the camera moves
(registered neighbouring frames); a camera that moves has every frame
registered to the background in the second pass, so that ground positions
are the subject's, not the camera's. What was assumed is in the summary and
the manifest (``camera_model``).
"""

import os
import shutil
import time
from dataclasses import asdict, dataclass, field, replace

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import VideoSpritesError
from ..io.library import file_sha256
from ..io.library_writer import LibraryWriter
from ..progress import check_cancel, report
from .billboard import Raster, billboard_homography, ground_point, warp_to_billboard
from .camera import UNCALIBRATED, Camera, FrameRegistrar, load_camera
from .footage import open_footage
from .keying import apply_key, choose_key, fit_key, frame_background
from .mosaic import BackgroundMosaic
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
    scale : float or None
        Metres per pixel of an uncalibrated view (top-down or side); None:
        from ``known_length`` or ``subject_height``, else 1 mm per pixel is
        assumed (and the summary says so).
    camera_model : {"auto", "topdown", "side"}
        Uncalibrated model without a camera file; ``auto`` tells a level side
        view (an upright subject whose feet stay on one row) from a view
        from above, and says why.
    known_length : float or None
        A length in the footage, metres, between the pixels ``between``: sets
        the scale.
    between : (float, float, float, float) or None
        ``x1, y1, x2, y2``: the two ends of ``known_length``, frame pixels.
    subject_height : float or None
        The subject's height, metres: sets a side view's scale (from its
        median height in the sampled frames).
    register : {"auto", "on", "off"}
        Register frames to the background (a camera that moves): ``auto``
        does when the footage shows the camera moving (registered pairs of
        frames four apart, or a temporal median that does not explain the
        frames); ``off`` keeps positions in the picture's frame and says so.
    fps : float or None
        Frame rate override (image sequences default to 30).
    start, stop : int or None
        Use only frames ``start <= i < stop`` of the footage.
    smooth : float
        Standard deviation, in frames, of the smoothing of each run's ground
        track (0: positions exactly as measured).
    turns : {1, 2, 4}
        A view from above only: 4 adds copies of every sprite turned by 90,
        180 and 270 degrees about its ground point, with its motion (2: the
        half turn). Seen from straight above and lit from above, a turned
        animal looks like the same animal heading another way, as a mirrored
        one does (the paper's argument for mirroring), and footage that rarely
        heads one way gets runs that do. Quarter turns make the raster square.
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
    scale: float = None
    camera_model: str = "auto"
    known_length: float = None
    between: tuple = None
    subject_height: float = None
    register: str = "auto"
    fps: float = None
    start: int = 0
    stop: int = None
    smooth: float = 6.0
    turns: int = 1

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
        if self.scale is not None and not (self.scale > 0 and np.isfinite(self.scale)):
            raise VideoSpritesError("scale must be positive")
        if self.camera_model not in ("auto", "topdown", "side"):
            raise VideoSpritesError(f"unknown camera model {self.camera_model!r}; choose auto, topdown or side")
        if self.register not in ("auto", "on", "off"):
            raise VideoSpritesError(f"register must be auto, on or off (got {self.register!r})")
        if (self.known_length is None) != (self.between is None):
            raise VideoSpritesError("a known length needs both the length (metres) and the two pixels it lies "
                                    "between (--known-length L --between X1,Y1,X2,Y2)")
        if self.known_length is not None:
            if not (self.known_length > 0 and np.isfinite(self.known_length)):
                raise VideoSpritesError("known length must be a positive number of metres")
            if len(self.between) != 4 or not all(np.isfinite(float(v)) for v in self.between):
                raise VideoSpritesError("between must be four pixel coordinates X1,Y1,X2,Y2")
            x1, y1, x2, y2 = (float(v) for v in self.between)
            if np.hypot(x2 - x1, y2 - y1) < 2.0:
                raise VideoSpritesError("the known length's two ends must be at least 2 pixels apart")
        if self.subject_height is not None and not (self.subject_height > 0 and np.isfinite(self.subject_height)):
            raise VideoSpritesError("subject height must be a positive number of metres")
        given = [n for n, v in (("--scale", self.scale), ("--known-length", self.known_length),
                                ("--subject-height", self.subject_height)) if v is not None]
        if len(given) > 1:
            raise VideoSpritesError(f"give one scale, not {' and '.join(given)}")
        if self.subject_height is not None and self.camera_model == "topdown":
            raise VideoSpritesError("a subject height sets the scale of a side view; seen from above, give "
                                    "--known-length instead")
        if self.smooth < 0:
            raise VideoSpritesError("smooth must not be negative")
        if self.turns not in (1, 2, 4):
            raise VideoSpritesError(f"turns must be 1 (none), 2 (half turn) or 4 (quarter turns), got {self.turns}")
        if self.turns > 1 and self.camera_model == "side":
            raise VideoSpritesError("turned copies need a view from above; a side view's subject stands upright")
        if self.start < 0 or (self.stop is not None and self.stop <= self.start):
            raise VideoSpritesError(f"frame range {self.start}:{self.stop} is empty")
        if self.key_colour is not None and (len(self.key_colour) != 3 or
                                            not all(0 <= int(c) <= 255 for c in self.key_colour)):
            raise VideoSpritesError("key colour must be three values from 0 to 255 (R,G,B)")


@dataclass
class ExtractResult:
    """What :func:`extract` did.

    ``camera_model`` names the camera model used, its scale and why (also in
    the manifest as ``camera_model``); ``offsets`` maps each frame index to
    the background's registered shift in pixels (a camera that moves; empty
    otherwise).
    """

    libraries: list
    key: str
    key_reason: str
    frames: int
    kept: list
    dropped: list
    raster: dict
    seconds: float
    params: dict = field(default_factory=dict)
    camera_model: dict = field(default_factory=dict)
    offsets: dict = field(default_factory=dict, repr=False)

    def camera_line(self):
        """One line naming the camera model used, its scale and why (as the key is named)."""
        cm = self.camera_model
        if not cm:
            return "camera: unknown"
        text = f"camera: {_LABELS.get(cm['model'], cm['model'])}"
        if cm.get("metres_per_pixel") is not None:
            text += f", {cm['metres_per_pixel'] * 1000:.3f} mm/px ({cm['scale_from']})"
        if cm.get("floor_row") is not None:
            text += f", floor at row {cm['floor_row']:.0f}"
        text += f"; {cm['reason']}"
        reg = cm.get("registered")
        if reg:
            text += (f"; registered to the moving background ({reg['motion']}, {reg['frames']} frames, "
                     f"{reg['key_frames']} key frames, camera moved {reg['extent_px'][0]:.0f} x "
                     f"{reg['extent_px'][1]:.0f} px)")
        elif cm.get("moving"):
            text += "; the camera moves and registration is off: positions follow the camera"
        return text

    @property
    def copies(self):
        """Sprites in a library per kept frame: turned and mirrored copies included."""
        return int(self.params.get("turns", 1)) * (2 if self.params.get("mirror") else 1)

    def summary(self):
        """Human-readable lines."""
        lines = [f"key: {self.key} ({self.key_reason})", self.camera_line(),
                 f"frames read: {self.frames} in {self.seconds:.1f} s ({self.frames / max(self.seconds, 1e-9):.0f}/s)",
                 f"raster: {self.raster['width']}x{self.raster['height']} px at "
                 f"{self.raster['metres_per_pixel'] * 1000:.2f} mm/px"]
        for path, kept, dropped in zip(self.libraries, self.kept, self.dropped):
            why = ", ".join(f"{n} {r}" for r, n in dropped.items() if n) or "none"
            copies = f" ({kept * self.copies} with turned and mirrored copies)" if self.copies > 1 else ""
            lines.append(f"{path}: {kept} sprites{copies}; dropped: {why}")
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
    if camera.model == "side":
        # the billboard stands on the floor row; the subject may be lifted off it (a jump)
        return (max(camera.origin[1], uv[1]) - y0) * mpp, 2 * half * mpp, mpp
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
    if camera.model == "topdown" and opts.turns == 4:
        H = W = max(W, H + H % 2)  # a quarter turn maps the raster onto itself
    gr = H // 2 if camera.model == "topdown" else int(round(h_above / mpp))
    return Raster(max(W, 2), max(H, 2), float(mpp), min(gr, H - 1)), areas, most


def _camera_motion(clip, model, start, stop, pairs=6, gap=4):
    """Median background shift (pixels) over ``gap`` frames at a few places in the clip, or None.

    Each pair is registered with the subjects (as the first key sees them)
    left out; None when no pair could be registered (a background without
    texture shows no camera motion).
    """
    stop = clip.count if stop is None else min(stop, clip.count)
    if stop - start < 2:
        return None
    gap = min(gap, stop - start - 1)
    firsts = [start + int((j + 0.5) * (stop - start - gap) / pairs) for j in range(pairs)]
    got = dict(clip.frames_at(firsts + [f + gap for f in firsts]))
    shifts = []
    reg = FrameRegistrar(clip.path)
    for f in firsts:
        if f not in got or f + gap not in got:
            continue
        masks = []
        for i in (f, f + gap):
            alpha = apply_key(model, got[i], alpha_only=True)[0] > 0.5
            masks.append(alpha if alpha.mean() < 0.3 else None)
        shift, ratio = reg.pair_shift(got[f], got[f + gap], *masks)
        if shift is None:
            continue
        # a shift counts only where it explains the background better than no shift does
        shifts.append(float(np.hypot(*shift)) if ratio < 0.7 else 0.0)
    return float(np.median(shifts)) if shifts else None


def _silhouettes(samples, model, count, min_area):
    """``(top, bottom, width)`` rows and width (pixels) of each whole subject in the samples."""
    out = []
    for frame in samples:
        alpha, _, _ = apply_key(model, frame, alpha_only=True)
        for sub in find_subjects(alpha, count, min_area):
            if sub.touches_border:
                continue
            rows = np.nonzero(sub.mask.any(axis=1))[0]
            cols = np.nonzero(sub.mask.any(axis=0))[0]
            out.append((sub.bbox[1] + rows.min(), sub.bbox[1] + rows.max() + 1, cols.max() - cols.min() + 1))
    return np.asarray(out, float).reshape(-1, 3)


#: a silhouette at least this much taller than wide stands upright
UPRIGHT = 1.3


def _choose_view(sil):
    """``("side" | "topdown", reason)`` from the sampled silhouettes.

    Seen level from the side, a person or animal stands upright in nearly
    every frame and its feet stay on one row; seen from above, a subject
    turns in the picture, so it is not upright in most frames, and it moves
    all over the picture.
    """
    if len(sil) < 5:
        return "topdown", f"only {len(sil)} whole subjects sampled, too few to tell a side view: top-down assumed"
    h = sil[:, 1] - sil[:, 0]
    upright = float(np.mean(h >= UPRIGHT * sil[:, 2]))
    q1, q3 = np.percentile(sil[:, 1], [25, 75])
    spread = float((q3 - q1) / max(np.median(h), 1.0))
    if upright >= 0.8 and spread <= 0.1:
        return "side", (f"the subject stands upright in {upright * 100:.0f}% of sampled frames with its feet on one "
                        f"row (spread {spread * 100:.0f}% of its height): a level side view")
    if upright < 0.8:
        return "topdown", (f"the subject is upright in only {upright * 100:.0f}% of sampled frames: seen from above")
    return "topdown", (f"the subject's lowest row wanders by {spread * 100:.0f}% of its height: seen from above")


def _uncalibrated_camera(opts, samples, model, size, min_area, path, pad):
    """The uncalibrated camera for the footage and what was assumed (a dict for the manifest)."""
    sil = _silhouettes(samples, model, opts.subjects, min_area)
    if opts.camera_model != "auto":
        view, reason = opts.camera_model, "chosen"
    elif opts.subject_height is not None:
        view, reason = "side", "a subject height was given: a level side view"
    else:
        view, reason = _choose_view(sil)
    info = {"model": view, "reason": reason}
    if opts.known_length is not None:
        x1, y1, x2, y2 = (float(v) for v in opts.between)
        w, h = size[0] - 2 * pad, size[1] - 2 * pad
        for x, y in ((x1, y1), (x2, y2)):
            if not (0 <= x <= w and 0 <= y <= h):
                raise VideoSpritesError(f"{path}: the known length's end ({x:g}, {y:g}) lies outside the "
                                        f"{w}x{h} picture", path=path)
        px = float(np.hypot(x2 - x1, y2 - y1))
        mpp = opts.known_length / px
        info["scale_from"] = f"known length {opts.known_length:g} m over {px:.1f} px"
    elif opts.subject_height is not None:
        if not len(sil):
            raise VideoSpritesError(f"{path}: no whole subject in the sampled frames to measure its height on",
                                    path=path)
        px = float(np.median(sil[:, 1] - sil[:, 0]))
        mpp = opts.subject_height / px
        info["scale_from"] = (f"subject height {opts.subject_height:g} m over {px:.0f} px "
                              f"(median of {len(sil)} sampled silhouettes)")
    elif opts.scale is not None:
        mpp = float(opts.scale)
        info["scale_from"] = "given"
    else:
        mpp = 0.001
        info["scale_from"] = ("assumed: 1 mm per pixel; give --known-length or --subject-height "
                              "(or a calibrated --camera) for true sizes and speeds")
    info["metres_per_pixel"] = mpp
    origin = None
    if view == "side":
        if not len(sil):
            raise VideoSpritesError(f"{path}: no whole subject in the sampled frames to find the floor on",
                                    path=path)
        floor = float(np.median(sil[:, 1]))
        origin = (size[0] / 2, floor)
        info["floor_row"] = floor - pad
        info["depth"] = "none: motion across the picture only"
    return Camera(size, metres_per_pixel=mpp, model=view, origin=origin), info


_LABELS = {"pinhole": "calibrated", "topdown": "top-down", "side": "side view"}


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


def _overlap(a, b):
    """Intersection over the smaller of two boxes ``(x0, y0, x1, y1)``."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    small = min((a[2] - a[0]) * (a[3] - a[1]), (b[2] - b[0]) * (b[3] - b[1]))
    return w * h / max(small, 1)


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


def _register_clip(clip, opts, pad, small_model, registrar, cancel, progress, keep=60):
    """Register every frame of the range; returns up to ``keep`` (frame, subject mask, offset) spread over it.

    The samples are what :class:`~core.extraction.mosaic.BackgroundMosaic` takes.
    """
    stop = clip.count if opts.stop is None else min(opts.stop, clip.count)
    total = max(stop - opts.start, 1)
    picks = set(np.linspace(opts.start, stop - 1, min(keep, total)).round().astype(int).tolist())
    samples = []
    for n, (index, frame) in enumerate(clip.frames(start=opts.start)):
        if index >= stop:
            break
        check_cancel(cancel)
        if pad:
            frame = _pad(frame, pad)
        movers = _movers(small_model, frame)
        off = registrar.update(frame, index, movers)
        if index in picks:
            samples.append((frame, movers, off))
        if n % 8 == 0:
            report(progress, 0.02 + 0.33 * min((n + 1) / total, 1.0), f"registering frame {index}")
    if not samples:
        raise VideoSpritesError(f"{clip.path}: no frame could be decoded in range {opts.start}:{opts.stop}",
                                path=clip.path)
    return samples


def _movers(small_model, frame):
    """Full-size mask of whatever the key sees as not background (at half size), grown by a margin.

    Faint parts (legs, wings, a soft edge) count too: left in, they would be
    taken for the background's texture and pull the registration along.
    """
    h, w = frame.shape[:2]
    small = cv2.resize(np.ascontiguousarray(frame[..., :3]), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    alpha, _, _ = apply_key(small_model, small, alpha_only=True)
    m = cv2.dilate((alpha > 0.1).astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (11, 11)))
    return cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST) > 0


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
    camera : core.extraction.camera.Camera or str or None
        Ground-calibrated camera, or a camera JSON path; None means an
        uncalibrated view (top-down or side, see ``options.camera_model``) at
        the scale the options give.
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
    if camera is not None and (opts.camera_model != "auto" or opts.known_length is not None or
                               opts.subject_height is not None or opts.scale is not None):
        raise VideoSpritesError("a calibrated camera file sets the model and the scale; leave out "
                                "--camera-model, --scale, --known-length and --subject-height")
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
    model = fit_key(samples, kind, opts.key_colour, opts.shadow_min, opts.softness)
    motion = None
    if kind == "difference" and not pad:
        # Does the background move? Registered neighbouring frames tell (the temporal median's
        # coverage alone misses a slow pan).
        motion = _camera_motion(clip, model, opts.start, opts.stop)
        if motion is not None and motion > 1.0 and not model.local:
            model = fit_key(samples, kind, opts.key_colour, opts.shadow_min, opts.softness, moving=True)
    if camera is None:
        camera, cam_info = _uncalibrated_camera(opts, samples, model, (clip.size[0] + 2 * pad, clip.size[1] + 2 * pad),
                                                min_area, clip.path, pad)
    else:
        cam_info = {"model": camera.model, "reason": "a camera file was given",
                    "metres_per_pixel": getattr(camera, "metres_per_pixel", None), "scale_from": "camera file"}
    if opts.turns > 1 and camera.model != "topdown":
        raise VideoSpritesError(f"{clip.path}: turned copies need a view from above, but the footage is read as a "
                                f"{camera.model} view ({cam_info.get('reason')}); leave out the turns, or give "
                                "camera model topdown if it is seen from above")
    moving = bool(model.local)
    cam_info["moving"] = moving
    cam_info["background_shift_px_per_4_frames"] = motion
    registrar = None
    if opts.register == "on" or (opts.register == "auto" and moving):
        if camera.model not in UNCALIBRATED:
            raise VideoSpritesError(f"{clip.path}: the camera moves, but a calibrated camera is fixed to the floor; "
                                    "extract without --camera (top-down or side view), which registers the "
                                    "frames to the background, or pass --register off", path=clip.path)
        registrar = FrameRegistrar(clip.path)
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
    mosaic, base = None, 0.02
    if registrar is not None:
        # Registered before anything is written: footage that cannot be registered leaves
        # nothing behind, and the whole clip's frames give the moving background its median.
        samples = _register_clip(clip, opts, pad, small_model, registrar, cancel, progress)
        if model.local:
            mosaic = BackgroundMosaic(samples)
            # the spatial median's noise level counts the floor's texture too
            model = replace(model, noise=min(model.noise, mosaic.noise))
            cam_info["background"] = {"kind": "mosaic", "frames": len(samples), "size": list(mosaic.size),
                                      "coverage": round(mosaic.coverage(), 4), "noise": round(mosaic.noise, 3)}
        del samples
        base = 0.35
    source = {"path": os.path.abspath(clip.path), "sha256": file_sha256(clip.path) if os.path.exists(clip.path)
              else None, "kind": clip.kind, "frames": clip.count, "size": list(clip.size)}
    params = asdict(opts)
    params.update(key_chosen=kind, key_reason=reason, key_model=model.describe(), min_area_px=min_area,
                  camera_model_chosen=cam_info["model"], camera_model_reason=cam_info["reason"],
                  metres_per_pixel=cam_info["metres_per_pixel"])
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
            fcam = camera
            if registrar is not None:
                if index not in registrar.offsets:
                    raise VideoSpritesError(f"{clip.path}: frame {index} decoded now but not when the frames "
                                            "were registered; the file may be damaged", path=clip.path)
                fcam = camera.shifted(registrar.offsets[index])
            if len(dests) > 1 and len(areas) >= 3:
                # With several subjects, the next-largest blob may be noise.
                subs = [s for s in subs if s.area >= 0.25 * np.median(areas[-200:])]
            if not subs:
                background = None
            elif mosaic is not None:
                background = mosaic.background(registrar.offsets[index], lambda: frame_background(model, frame))
            else:
                background = frame_background(model, frame)
            assigned = _assign(tracks, subs, max_jump) if len(dests) > 1 else [subs[0] if subs else None]
            taken = []  # subjects already written this frame (by bbox)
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
                    fine = _refine(model, fcam, raster, frame, background, sub, min_area)
                    if fine is None:
                        dropped[k]["missing"] += 1
                        continue
                    sub, alpha, shadow, colour, origin, clipped = fine
                    if any(_overlap(sub.bbox, b) > 0.5 for b in taken):
                        # two coarse blobs (one subject split in two at half size) refined to the same subject
                        dropped[k]["merged"] += 1
                        continue
                    taken.append(sub.bbox)
                    if sub.touches_border:
                        dropped[k]["border"] += 1
                        continue
                    made = None if clipped else _sprite(fcam, raster, alpha, shadow, colour, origin, sub)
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
                report(progress, base + (0.98 - base) * min(frames_read / total, 1.0), f"frame {index}")
        if frames_read == 0:
            raise VideoSpritesError(f"{clip.path}: no frame could be decoded")
        for k, w in enumerate(writers):
            if len(w) == 0:
                why = ", ".join(f"{n} {r}" for r, n in dropped[k].items() if n)
                raise VideoSpritesError(f"{clip.path}: no usable frames for {dests[k]} ({why})")
        report(progress, 0.98, "turning" if opts.turns > 1 else "mirroring" if opts.mirror else "writing")
        kept = [len(w) for w in writers]
        # The temporal median is the plate only for a still camera; a moving one has none.
        plate = (model.background if model.background is not None and not model.local and registrar is None
                 else None)
        if registrar is not None:
            offs = np.array(list(registrar.offsets.values())).reshape(-1, 2)
            cam_info["registered"] = {
                "motion": "translation", "frames": len(registrar.offsets), "key_frames": registrar.key_frames,
                "extent_px": [float(v) for v in np.ptp(offs, axis=0)],
                "min_correlation": float(min(registrar.correlations)) if registrar.correlations else None,
                "positions": "in the first frame's picture, the camera's motion taken out"}
        else:
            cam_info["registered"] = None
        for k, w in enumerate(writers):
            right = camera.right_on_ground(w.grounds)
            w.finish(mirror=opts.mirror, camera_right=right, smooth=opts.smooth, background=plate,
                     turns=opts.turns,
                     extra_manifest={"extraction": {"frames_read": frames_read, "kept": kept[k],
                                                    "dropped": dropped[k]},
                                     "camera_model": cam_info})
    except BaseException as exc:
        for w in reversed(entered):
            w.__exit__(type(exc), exc, exc.__traceback__)
        raise
    _commit(writers, dests, existed)
    report(progress, 1.0, "done")
    return ExtractResult(dests, kind, reason, frames_read, kept, dropped, raster.as_dict(),
                         time.perf_counter() - t0, params, cam_info,
                         dict(registrar.offsets) if registrar is not None else {})
