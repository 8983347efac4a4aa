"""One frame's subjects: tracked across frames, keyed at full size, warped to billboard sprites.

The second pass of extraction finds the subjects of each frame at half size
(:func:`detect`), matches them to the subjects of earlier frames
(:func:`assign`, SciPy's assignment solver), keys each one's billboard window
at full size (:func:`refine`) and warps it onto the ground-standing billboard
of Section 2.1 (:func:`billboard_sprite`).
"""

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from .billboard import billboard_homography, ground_point, warp_to_billboard
from .keying import apply_key
from .subjects import Subject, find_subjects, subject_alpha

__all__ = ["Track", "assign", "overlap", "detect", "movers", "refine", "billboard_sprite"]


class Track:
    """Where one subject was last seen: its centroid, and its last kept frame and ground point."""

    def __init__(self):
        self.last_xy = None
        self.last_frame = None
        self.last_ground = None


def assign(tracks, subs, max_jump):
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


def overlap(a, b):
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


def detect(small_model, frame, count, min_area):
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


def movers(small_model, frame):
    """Full-size mask of whatever the key sees as not background (at half size), grown by a margin.

    Faint parts (legs, wings, a soft edge) count too: left in, they would be
    taken for the background's texture and pull the registration along.
    """
    h, w = frame.shape[:2]
    small = cv2.resize(np.ascontiguousarray(frame[..., :3]), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    alpha, _, _ = apply_key(small_model, small, alpha_only=True)
    m = cv2.dilate((alpha > 0.1).astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (11, 11)))
    return cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST) > 0


def refine(model, camera, raster, frame, background, coarse, min_area):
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


def billboard_sprite(camera, raster, alpha, shadow, colour, origin, sub):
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
