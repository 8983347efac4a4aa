"""A camera that turns: the centred, aligned crops animal trackers export (paper Section 2.1).

The paper reads ground positions off a camera fixed to the floor; the
extractor also follows a camera that pans (a translation,
:class:`~core.extraction.camera.FrameRegistrar`). An aligned ("egocentric")
crop from a tracking tool turns too: the subject stays in the middle of the
frame facing one way while the floor slides and turns under it. Registered as
a translation, or read as a still camera, its ground track is noise, so such
a clip is refused before anything is written, with what to use instead.

:func:`measure_turning` registers pairs of frames spread over the clip with a
similarity transform (Lucas-Kanade corners on the background,
``cv2.estimateAffinePartial2D`` with RANSAC) and reads the background's
rotation per frame; it also looks for the part of the picture that stays put
while the floor moves under it (the subject a crop follows).
:func:`check_turning` raises when the background turns.
"""

import cv2
import numpy as np

from ..errors import VideoSpritesError
from .keying import apply_key

__all__ = ["measure_turning", "check_turning", "TURN_DEG_PER_FRAME"]

#: a background that turns at least this fast (degrees per frame) in most sampled pairs turns with the camera;
#: measured: still and panning clips 0.02 at most, an aligned crop of a walking mouse 0.2 to 3.9 (median 2.2)
TURN_DEG_PER_FRAME = 0.25
#: share of the registered pairs that must turn (a camera bumped once is not a turning camera)
TURN_SHARE = 0.5
_WORK_WIDTH = 480  # frames are measured at most this wide: corners need no more
_MIN_POINTS = 30


def _grey(frame):
    g = cv2.cvtColor(np.ascontiguousarray(frame[..., :3]), cv2.COLOR_BGR2GRAY)
    s = min(1.0, _WORK_WIDTH / g.shape[1])
    if s < 1.0:
        g = cv2.resize(g, (int(round(g.shape[1] * s)), int(round(g.shape[0] * s))), interpolation=cv2.INTER_AREA)
    return g, s


def _subject_mask(model, frame, shape):
    """The first key's subject (grown), or None where the key sees too much to be a subject.

    A key fitted to a camera that moves can call half the floor foreground;
    then no mask is better than one that hides the background.
    """
    if model is None:
        return None
    alpha = apply_key(model, frame, alpha_only=True)[0] > 0.5
    if alpha.mean() >= 0.3:
        return None
    m = cv2.resize(alpha.astype(np.uint8), (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)
    return cv2.dilate(m, np.ones((9, 9), np.uint8)) > 0


def _pair(a, b, mask):
    """The background's similarity transform (2x3) from grey ``a`` to ``b``, or None where it cannot be told.

    Corners on the background (the key's subject left out) are followed with
    pyramidal Lucas-Kanade, forward and back (a point that does not come
    back is dropped), and a similarity fitted with RANSAC: the subject's
    points, which move their own way, are outliers.
    """
    h, w = a.shape
    keep = None if mask is None else (~mask).astype(np.uint8) * 255
    pts = cv2.goodFeaturesToTrack(a, 400, 0.001, max(4.0, min(h, w) / 40.0), mask=keep, blockSize=7)
    if pts is None or len(pts) < _MIN_POINTS:
        return None
    lk = dict(winSize=(21, 21), maxLevel=3, criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
    fwd, st1, _ = cv2.calcOpticalFlowPyrLK(a, b, pts, None, **lk)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(b, a, fwd, None, **lk)
    ok = (st1[:, 0] == 1) & (st2[:, 0] == 1) & (np.linalg.norm((back - pts)[:, 0], axis=1) < 0.5)
    if ok.sum() < _MIN_POINTS:
        return None
    p, q = pts[ok, 0], fwd[ok, 0]
    M, inl = cv2.estimateAffinePartial2D(p, q, method=cv2.RANSAC, ransacReprojThreshold=1.0, maxIters=2000,
                                         confidence=0.995)
    if M is None:
        return None
    inl = inl[:, 0].astype(bool)
    # the fit speaks for the background only where its points are many and spread over the picture
    # (a still camera on a bare screen has corners on the subject alone)
    if inl.sum() < _MIN_POINTS:
        return None
    span = np.ptp(p[inl], axis=0) / np.array([w, h], float)
    if span.min() < 0.4:
        return None
    return M


def _off_floor(a, b, M):
    """Pixels of ``b`` that the background's motion ``M`` from ``a`` does not explain (bool, ``b``'s shape)."""
    h, w = a.shape
    af, bf = cv2.GaussianBlur(a, (5, 5), 0).astype(np.float32), cv2.GaussianBlur(b, (5, 5), 0).astype(np.float32)
    moved = cv2.warpAffine(af, M.astype(np.float32), (w, h), flags=cv2.INTER_LINEAR, borderValue=-1.0)
    seen = moved >= 0
    d = np.abs(moved - bf)
    # above the registered background's own residual (noise, interpolation) by a wide margin
    hi = max(6.0 * float(np.median(d[seen])), 12.0) if seen.any() else np.inf
    return seen & (d > hi)


def _stays_put(greys, off_floor, min_area):
    """Centre and area (pixels) of the largest part of the picture that stays put while the floor moves.

    Called only when the background moves. ``greys`` are frames spread over
    the clip: the part a crop follows keeps its look in all of them (low
    spread about its median, a tracker's wobble of a few pixels aside),
    while the floor under it changes. A floor can keep its look by chance
    where it is plain, so the part must also lie where the background's
    motion fails to explain the picture in many pairs (``off_floor``: the
    share of pairs, per pixel). ``(None, area)`` when there is none of at
    least ``min_area`` pixels.
    """
    stack = np.stack([g.astype(np.float32) for g in greys])
    med = np.median(stack, axis=0)
    spread = np.median(np.abs(stack - med), axis=0)
    # the moving floor's own spread sets the scale (sensor noise alone is a grey level or two)
    low = max(0.25 * float(np.median(spread)), 3.0)
    near = cv2.dilate((off_floor >= 0.3).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    stuck = cv2.morphologyEx(((spread < low) & near).astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    # the edges: a filter's or a warp's border, not the picture
    stuck[:4], stuck[-4:], stuck[:, :4], stuck[:, -4:] = 0, 0, 0, 0
    n, _, stats, cents = cv2.connectedComponentsWithStats(stuck, connectivity=8)
    if n < 2:
        return None, 0
    big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    area = int(stats[big, cv2.CC_STAT_AREA])
    # a part as big as a quarter of the picture is a still background, not a subject
    if area < min_area or area > 0.25 * stuck.size:
        return None, area
    return cents[big], area


def measure_turning(clip, model=None, start=0, stop=None, pairs=10, gap=2, window=600):
    """How the background moves between frames spread over the clip, and whether a part stays put.

    Parameters
    ----------
    clip : core.extraction.footage.Footage
    model : KeyModel, optional
        The first key: its subjects are left out of the background's corners.
    start, stop : int
        The frame range.
    pairs : int
        Pairs of frames, spread over the range.
    gap : int
        Frames between the two of a pair.
    window : int
        The pairs are spread over at most this many frames from ``start``:
        reaching a video's frames means decoding every one before them
        (about 3 s for 2,330 frames at 640x480 on a busy 2-core machine),
        and a crop that turns with its subject turns all through.

    Returns
    -------
    dict
        ``pairs`` (registered), ``tried``, ``rotation_deg_per_frame`` and
        ``shift_px_per_frame`` (each pair's, rounded), ``turning`` (share
        of registered pairs turning at least :data:`TURN_DEG_PER_FRAME`),
        ``median_turn_deg_per_frame``, and where the background moves,
        ``stays_put_px`` and ``stays_put_at``: the area and centre (pixels)
        of the largest part of the picture that keeps its look over the
        sampled frames (the subject a crop follows; centre None when there
        is none). Plain numbers: it goes into the manifest.
    """
    stop = clip.count if stop is None else min(stop, clip.count)
    stop = min(stop, start + max(int(window), 2))
    out = {"tried": 0, "pairs": 0, "rotation_deg_per_frame": [], "shift_px_per_frame": [], "turning": 0.0,
           "median_turn_deg_per_frame": None, "stays_put_px": 0, "stays_put_at": None}
    if stop - start < 2:
        return out
    gap = max(1, min(gap, stop - start - 1))
    firsts = sorted({start + int((j + 0.5) * (stop - start - gap) / pairs) for j in range(pairs)})
    got = dict(clip.frames_at(firsts + [f + gap for f in firsts]))
    rots, shifts, greys, off = [], [], [], None
    for f in firsts:
        if f not in got or f + gap not in got:
            continue
        out["tried"] += 1
        a, s = _grey(got[f])
        b, _ = _grey(got[f + gap])
        greys.append(a)
        M = _pair(a, b, _subject_mask(model, got[f], a.shape))
        if M is None:
            continue
        rots.append(float(np.degrees(np.arctan2(M[1, 0], M[0, 0]))) / gap)
        shifts.append(float(np.hypot(M[0, 2], M[1, 2])) / s / gap)
        off = _off_floor(a, b, M).astype(np.float32) + (0.0 if off is None else off)
    out["pairs"] = len(rots)
    out["rotation_deg_per_frame"] = [round(r, 3) for r in rots]
    out["shift_px_per_frame"] = [round(v, 2) for v in shifts]
    if rots:
        turn = np.abs(rots)
        out["turning"] = round(float(np.mean(turn >= TURN_DEG_PER_FRAME)), 3)
        out["median_turn_deg_per_frame"] = round(float(np.median(turn)), 3)
        # what the camera follows, told only where the background moves (a still one keeps it all)
        if len(greys) >= 5 and (out["turning"] >= TURN_SHARE or np.median(shifts) >= 1.0):
            c, area = _stays_put(greys, off / len(rots), max(20, int(2e-4 * greys[0].size)))
            out["stays_put_px"] = int(round(area / s ** 2))
            if c is not None:
                out["stays_put_at"] = [round(float(v) / s, 1) for v in c]
    return out


def check_turning(clip, model=None, kind="difference", start=0, stop=None):
    """Refuse footage whose camera turns; returns :func:`measure_turning`'s figures otherwise.

    Footage keyed by its own alpha (cut-out sprites) has no background to
    measure and is not checked (None). Called in the first pass, before
    anything is written.

    Raises
    ------
    VideoSpritesError
        When the background turns in most sampled pairs: why (the camera
        follows and turns with the subject, or turns), the figures, and
        what to use instead.
    """
    if kind == "alpha":
        return None
    m = measure_turning(clip, model, start, stop)
    if m["pairs"] < 3 or m["turning"] < TURN_SHARE:
        return m
    n_turn = int(round(m["turning"] * m["pairs"]))
    fig = (f"by a median {m['median_turn_deg_per_frame']:.1f} degrees per frame ({n_turn} of {m['pairs']} "
           "pairs of frames checked turn)")
    if m["stays_put_at"] is not None:
        x, y = m["stays_put_at"]
        why = (f"the camera follows and turns with the subject: it stays near ({x:.0f}, {y:.0f}) in the picture "
               f"while the floor turns under it {fig}, as in the centred, aligned crops that animal trackers "
               "export")
    else:
        why = f"the camera turns: the background turns {fig}"
    raise VideoSpritesError(f"{clip.path}: {why}. The footage has no fixed ground to place the subject on "
                            "(a camera that pans can be followed, one that turns cannot), so nothing was "
                            "written. Use the tracker's uncropped original video, or footage from a camera "
                            "that does not turn", path=clip.path)
