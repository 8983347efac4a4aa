"""Uncalibrated footage: which view it is, its scale, whether the camera moves, the raster (Section 2.1).

Without a calibrated camera the first pass of extraction samples frames spread
over the clip and reads from the subjects' silhouettes whether the footage is
seen from straight above, level from the side, or at an angle from above by an
elevated, tilted camera (:func:`choose_view`: perspective makes the subject
smaller the higher it is in the picture), takes the scale from a known length,
the subject's height or an assumption, and says when sizes are unknown (an
oblique view; :func:`uncalibrated_camera`); it chooses the turned copies
(:func:`choose_turns`: quarter turns from above, none for a subject that
stands) and measures whether the background moves (:func:`camera_motion`).
:func:`fit_raster` sizes the billboard raster every sprite is warped to.
"""

import numpy as np
from scipy import stats

from ..errors import VideoSpritesError
from .billboard import Raster, ground_point
from .camera import Camera, FrameRegistrar
from .keying import apply_key
from .options import CAMERA_LABELS, CLI_CALIBRATE, CLI_NO_TURNS, CLI_SCALE, CLI_TOPDOWN
from .subjects import find_subjects

__all__ = ["fit_raster", "camera_motion", "choose_view", "choose_turns", "view_figures", "uncalibrated_camera",
           "UPRIGHT", "SIZE_GROWTH", "SIZE_R", "BOTH_GROWTH", "BOTH_R"]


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
    """``(top, bottom, width, area)`` rows, width and area (pixels) of each whole subject in the samples."""
    out = []
    for frame in samples:
        alpha, _, _ = apply_key(model, frame, alpha_only=True)
        for sub in find_subjects(alpha, count, min_area):
            if sub.touches_border:
                continue
            rows = np.nonzero(sub.mask.any(axis=1))[0]
            cols = np.nonzero(sub.mask.any(axis=0))[0]
            out.append((sub.bbox[1] + rows.min(), sub.bbox[1] + rows.max() + 1, cols.max() - cols.min() + 1,
                        float(sub.area)))
    return np.asarray(out, float).reshape(-1, 4)


#: a silhouette at least this much taller than wide stands upright
UPRIGHT = 1.3
#: fewer whole subjects sampled than this: too few to tell the view (top-down is assumed)
MIN_SUBJECTS = 5
#: upright in at least this fraction of the sampled frames: a subject that stands (not seen from above)
UPRIGHT_SHARE = 0.8
#: the lowest rows' interquartile range within this fraction of the subject's height: feet on one row
ONE_ROW = 0.1
#: perspective: the subject's size (square root of its area) fitted against its row grows at least this
#: much from the 10th to the 90th percentile of its rows, with at least :data:`SIZE_R` correlation; or
#: both its size and its height grow, each by :data:`BOTH_GROWTH` with :data:`BOTH_R` correlation (a
#: subject kept to a narrower band of rows). Measured (bench/bench_camera_model.py): synthetic clips
#: under the elevated camera grow 1.16-1.72 (size r 0.57-0.90, height r 0.44-0.91); top-down clips,
#: synthetic and shared, 0.96-1.03 (size r -0.33 to 0.18: a mouse that rears by the walls; height r at
#: most 0.24)
SIZE_GROWTH = 1.2
SIZE_R = 0.6
BOTH_GROWTH = 1.1
BOTH_R = 0.45
#: silhouettes more than this factor larger or smaller than the median (square root of area) are left
#: out of the trend: on fly_pair.mp4 with two subjects, specks of 7-10 px against flies of about 60
TREND_BAND = 2.5


def _trend(rows, size):
    """``(growth, r)``: ``size`` fitted against ``rows`` from their 10th to 90th percentile, and the correlation."""
    if len(rows) < 3 or np.ptp(rows) <= 0 or np.ptp(size) <= 0:
        return 1.0, 0.0
    fit = stats.linregress(rows, size)
    lo, hi = np.percentile(rows, [10, 90])
    far, near = fit.intercept + fit.slope * lo, fit.intercept + fit.slope * hi
    growth = float(near / far) if far > 0 else float("inf")
    return growth, float(fit.rvalue)


def view_figures(sil):
    """The figures :func:`choose_view` reads from the sampled silhouettes (a dict, for the manifest and bench).

    ``subjects``: whole subjects sampled; ``upright``: the fraction at least
    :data:`UPRIGHT` times taller than wide; ``row_spread``: the lowest rows'
    interquartile range over the median height; ``size_growth`` and
    ``size_r``: how the subject's size (the square root of its area) grows
    with its row in the picture (fitted from the 10th to the 90th percentile
    of the rows of its middles, and the correlation); ``height_growth`` and
    ``height_r``: the same for its height; ``trend_subjects``: how many
    silhouettes the trends rest on (within :data:`TREND_BAND` of the median
    size). The middle row, not the lowest:
    seen from above, a subject heading down the picture is taller and so
    reaches lower, a trend that is not perspective.
    """
    n = len(sil)
    out = {"subjects": int(n)}
    if n == 0:
        return out
    h = sil[:, 1] - sil[:, 0]
    mid = 0.5 * (sil[:, 0] + sil[:, 1])
    q1, q3 = np.percentile(sil[:, 1], [25, 75])
    out["upright"] = round(float(np.mean(h >= UPRIGHT * sil[:, 2])), 4)
    out["row_spread"] = round(float((q3 - q1) / max(np.median(h), 1.0)), 4)
    keep = np.ones(n, bool)
    if sil.shape[1] > 3:
        size = np.sqrt(sil[:, 3])
        # specks and blobs of noise (the second subject of a frame that shows one) are no subject's size
        keep = np.abs(np.log(np.maximum(size, 1e-9) / np.median(size))) < np.log(TREND_BAND)
        g, r = _trend(mid[keep], size[keep])
        out["size_growth"], out["size_r"] = round(g, 4), round(r, 4)
    g, r = _trend(mid[keep], h[keep])
    out["height_growth"], out["height_r"] = round(g, 4), round(r, 4)
    out["trend_subjects"] = int(keep.sum())
    return out


def choose_view(sil):
    """``("side" | "oblique" | "topdown", reason)`` from the sampled silhouettes.

    Seen level from the side, a person or animal stands upright in nearly
    every frame and its feet stay on one row. Seen at an angle from above
    (an elevated, tilted camera), perspective makes it smaller the farther it
    is, and farther is higher in the picture: its size grows with its row; and
    a subject that stands upright while its feet wander over the picture is
    seen that way too. Seen from straight above, a subject turns in the
    picture, so it is not upright in most frames, and its size does not
    depend on where it is.
    """
    fig = view_figures(sil)
    n = fig["subjects"]
    if n < MIN_SUBJECTS:
        return "topdown", f"only {n} whole subjects sampled, too few to tell a side view: top-down assumed"
    upright, spread = fig["upright"], fig["row_spread"]
    growth, r = fig.get("size_growth", 1.0), fig.get("size_r", 0.0)
    tall, tall_r = fig.get("height_growth", 1.0), fig.get("height_r", 0.0)
    trend = (f"size {growth:.2f}x and height {tall:.2f}x from the top of its rows to the bottom, correlations "
             f"{r:.2f} and {tall_r:.2f}" if "size_growth" in fig else "")
    if upright >= UPRIGHT_SHARE and spread <= ONE_ROW:
        return "side", (f"the subject stands upright in {upright * 100:.0f}% of sampled frames with its feet on one "
                        f"row (spread {spread * 100:.0f}% of its height): a level side view")
    grows = ((growth >= SIZE_GROWTH and r >= SIZE_R) or
             (min(growth, tall) >= BOTH_GROWTH and min(r, tall_r) >= BOTH_R))
    if fig.get("trend_subjects", 0) >= 8 and grows:
        return "oblique", (f"the subject's size grows with its row in the picture ({trend}): farther is higher "
                           "in the picture and smaller, an elevated camera tilted down")
    if upright >= UPRIGHT_SHARE:
        return "oblique", (f"the subject stands upright in {upright * 100:.0f}% of sampled frames while its feet "
                           f"wander over the picture (spread {spread * 100:.0f}% of its height): seen at an angle "
                           "from above")
    why = f"the subject is upright in only {upright * 100:.0f}% of sampled frames"
    if trend:
        why += f" and its size does not grow with its row ({trend})"
    return "topdown", why + ": seen from above"


def choose_turns(opts, camera, cam_info, path):
    """``(turns, reason)``: the turned copies a library gets, or a refusal.

    ``auto`` makes quarter turns (4) where the footage is seen from above
    (top-down, chosen or told from the footage): there a turned animal looks
    like the same animal heading another way, and footage that rarely heads
    one way gets runs that do. Anywhere else the subject stands upright, and
    a turned copy would lie on its side: none (1), and asking for turns is
    refused.

    Raises
    ------
    VideoSpritesError
        Turns asked for on footage whose subject stands upright (naming the
        camera model, why it was read so, and the remedy).
    """
    model = camera.model
    label = CAMERA_LABELS.get(model, model)
    why = cam_info.get("reason", "")
    if opts.turns == "auto":
        if model == "topdown" and cam_info.get("figures", {}).get("assumed"):
            return 1, "auto: top-down was assumed, not told from the footage, so no turned copies"
        if model == "topdown":
            return 4, "auto: seen from above, so quarter-turned copies add every heading"
        return 1, f"auto: {label} view, whose subject stands upright, so no turned copies"
    if opts.turns > 1 and model != "topdown":
        raise VideoSpritesError(f"{path}: turned copies need a view from above, but the footage is read as "
                                f"{label} ({why}): its subject stands upright, and a turned copy would lie on its "
                                f"side; {CLI_NO_TURNS}, or {CLI_TOPDOWN} if it is seen from straight above",
                                path=path)
    return int(opts.turns), "chosen"


def uncalibrated_camera(opts, samples, model, size, min_area, path, pad):
    """The uncalibrated camera for the footage and what was assumed (a dict for the manifest).

    An oblique view (an elevated, tilted camera) has no one scale: the
    picture shrinks with the distance. Without a calibrated camera it gets
    the ``oblique`` model (upright billboards at the feet's picture
    positions, see :class:`~core.extraction.camera.Camera`), and the dict's
    ``warning`` says that sizes and speeds are unknown and how to calibrate
    (:data:`~core.extraction.options.CLI_CALIBRATE`; other front ends put
    their own words in its place).
    """
    sil = _silhouettes(samples, model, opts.subjects, min_area)
    figures = view_figures(sil)
    if opts.camera_model != "auto":
        view, reason = opts.camera_model, "chosen"
    else:
        view, reason = choose_view(sil)
        if figures["subjects"] < MIN_SUBJECTS:
            figures["assumed"] = True  # not told from the footage: no turned copies on it (choose_turns)
        if opts.subject_height is not None and view == "topdown":
            # a subject with a height stands: not seen from straight above
            view, reason = "side", "a subject height was given: a level side view"
    info = {"model": view, "reason": reason, "figures": figures}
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
    elif view == "oblique":
        mpp = 0.001
        info["scale_from"] = "unknown: 1 mm per pixel of the picture stands in for it"
    else:
        mpp = 0.001
        info["scale_from"] = f"assumed: 1 mm per pixel; give {CLI_SCALE} for true sizes and speeds"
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
    elif view == "oblique":
        info["depth"] = "unknown: ground positions are the feet's places in the picture, at one scale"
        info["sizes"] = "unknown"
        given = ("" if info["scale_from"].startswith("unknown")
                 else f" (the scale given, {info['scale_from']}, holds only at that distance)")
        info["warning"] = ("the footage is seen at an angle from above (an elevated, tilted camera), and no "
                           f"calibrated camera was given: sizes and speeds are unknown{given}, since the picture's "
                           f"scale changes with the distance; positions are the picture's. For true sizes, "
                           f"{CLI_CALIBRATE}")
    return Camera(size, metres_per_pixel=mpp, model=view, origin=origin), info
