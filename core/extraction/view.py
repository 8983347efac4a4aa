"""Uncalibrated footage: which view it is, its scale, whether the camera moves, the raster (Section 2.1).

Without a calibrated camera the first pass of extraction samples frames spread
over the clip and reads from the subjects' silhouettes whether the footage is
seen from above or level from the side (:func:`choose_view`), takes the scale
from a known length, the subject's height or an assumption
(:func:`uncalibrated_camera`), and measures whether the background moves
(:func:`camera_motion`). :func:`fit_raster` sizes the billboard raster every
sprite is warped to.
"""

import numpy as np

from ..errors import VideoSpritesError
from .billboard import Raster, ground_point
from .camera import Camera, FrameRegistrar
from .keying import apply_key
from .subjects import find_subjects

__all__ = ["fit_raster", "camera_motion", "choose_view", "uncalibrated_camera", "UPRIGHT"]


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


def fit_raster(camera, samples, model, opts, min_area):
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


def camera_motion(clip, model, start, stop, pairs=6, gap=4):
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


def choose_view(sil):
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


def uncalibrated_camera(opts, samples, model, size, min_area, path, pad):
    """The uncalibrated camera for the footage and what was assumed (a dict for the manifest)."""
    sil = _silhouettes(samples, model, opts.subjects, min_area)
    if opts.camera_model != "auto":
        view, reason = opts.camera_model, "chosen"
    elif opts.subject_height is not None:
        view, reason = "side", "a subject height was given: a level side view"
    else:
        view, reason = choose_view(sil)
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
