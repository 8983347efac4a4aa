"""A following crop of top-down footage: the centred, aligned clips that animal trackers export.

Tracking tools (SLEAP, DeepLabCut, idtracker) can export a crop that follows
the tracked animal: the animal stays in the middle of every frame, and with
an "egocentric" (aligned) crop the picture also turns with the animal so that
it always faces the same way, while the floor moves and rotates under it.
Such a clip breaks the paper's assumption of a camera fixed to the ground
(Section 2.1: ground positions are read off the picture); the extractor must
notice it (:mod:`core.extraction.follow`). :func:`render_follow_crop` makes
one, with exact truth, in memory: a dark elliptical "mouse" like
:func:`core.synth.topdown.render_topdown`'s walks a figure of eight over a
large textured floor, and each frame is the window around it, turned to its
heading (``turn=True``) or only moved with it (``turn=False``).
"""

import cv2
import numpy as np

from ..errors import VideoSpritesError
from .clip import _validate
from .topdown import floor_texture

__all__ = ["render_follow_crop"]

_SS = 4  # supersampling: the sensor integrates the floor over each pixel


def _path(k, period, amp):
    """Position (floor pixels from the loop's centre) and velocity (pixels per frame) at frame ``k``."""
    t = 2 * np.pi * k / period
    w = 2 * np.pi / period
    pos = amp * np.array([np.sin(t), np.sin(2 * t) / 2])
    vel = amp * np.array([np.cos(t), np.cos(2 * t)]) * w
    return pos, vel


def render_follow_crop(frames=120, size=(256, 256), metres_per_pixel=0.00125, turn=True, period=240.0,
                       amplitude=(120.0, 90.0), jitter=2.0, textured=True, seed=0):
    """A crop that follows a walking mouse over a textured floor, turned to its heading or not.

    The mouse (a dark 36 x 16 px ellipse) walks a figure of eight on a floor
    seen from straight above at ``metres_per_pixel``. Each frame is the
    ``size`` window centred on the mouse (plus a tracker's ``jitter``): with
    ``turn`` the window is also turned so that the mouse always faces up,
    and the floor turns under it (by up to a few degrees per frame); without
    it the floor only slides under the mouse.

    Parameters
    ----------
    frames : int
    size : (int, int)
        The crop's width and height, pixels (even).
    metres_per_pixel : float
        The floor's scale.
    turn : bool
        Turn the crop with the mouse's heading (an aligned, egocentric crop).
    period : float
        Frames per loop of the figure of eight (longer: slower).
    amplitude : (float, float)
        Half the loop's extent on the floor, pixels.
    jitter : float
        Standard deviation of the tracker's error in centring the crop,
        pixels (0: exactly centred).
    textured : bool
        A floor with fine texture, or a flat one.
    seed : int

    Returns
    -------
    iterator of (bgr, row)
        ``bgr`` (H, W, 3) uint8; ``row`` with ``index``, ``ground`` (the
        mouse on the floor, metres, y up, origin at the first frame's crop
        centre, axes those of the floor: the first frame's picture axes when
        ``turn`` is False), ``ground_px`` (the mouse's centre in this frame,
        pixels), ``heading`` (its direction of travel on the floor, degrees,
        counter-clockwise from +x), ``angle`` (how far the picture is turned
        from the floor's axes, degrees counter-clockwise; 0 without
        ``turn``) and ``offset`` (the floor's shift in this frame from the
        first, pixels, without ``turn``; None with it, where no shift says
        where the floor went).

    Raises
    ------
    VideoSpritesError
        Bad frames, size, seed, scale, period or jitter.
    """
    frames, seed, size, _, _ = _validate(frames, seed, size, "plate", 30.0)
    if not metres_per_pixel > 0:
        raise VideoSpritesError(f"metres_per_pixel must be positive (got {metres_per_pixel!r})")
    if not period > 0:
        raise VideoSpritesError(f"period must be a positive number of frames (got {period!r})")
    if not jitter >= 0:
        raise VideoSpritesError(f"jitter must be zero or more pixels (got {jitter!r})")
    w, h = size
    amp = np.asarray(amplitude, float).reshape(2)
    rng = np.random.default_rng([seed, 21])
    # the floor holds the loop and a turned crop's corners wherever it goes
    reach = int(np.ceil(np.hypot(w, h) / 2 + 4 * jitter)) + 8
    fw, fh = int(2 * (amp[0] + reach)), int(2 * (amp[1] + reach))
    floor = floor_texture(rng, fw, fh, textured)
    floor = cv2.merge([floor * 0.95, floor, floor * 0.9])
    jitter_rng = np.random.default_rng([seed, 22])
    noise_rng = np.random.default_rng([seed, 23])
    mid = np.array([fw / 2.0, fh / 2.0])  # the loop's centre on the floor, floor pixels
    q0 = np.array([w / 2.0, h / 2.0])  # the crop's centre, crop pixels
    first = None
    for k in range(frames):
        pos, vel = _path(k, period, amp)
        p = mid + pos  # the mouse on the floor (floor pixels, y down)
        c = p + jitter_rng.normal(0.0, jitter, 2) if jitter else p.copy()  # where the tracker centred the crop
        heading = float(np.degrees(np.arctan2(-vel[1], vel[0])))  # counter-clockwise, y up
        # the picture's axes turned counter-clockwise from the floor's so that its up is the heading
        angle = heading - 90.0 if turn else 0.0
        a = np.radians(angle)
        # crop pixel q shows floor point c + rot (q - q0) (y down: counter-clockwise is -sin below)
        rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        # supersampled: crop pixel q's centre is sub-pixels 4q + 1.5
        A = rot / _SS
        b = c - rot @ q0 + A @ np.full(2, 0.5 - _SS / 2.0)
        M = np.float32(np.hstack([A, b[:, None]]))
        img = cv2.warpAffine(floor, M, (_SS * w, _SS * h), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        inframe = q0 + rot.T @ (p - c)  # the mouse in the crop
        ang_img = angle - heading  # cv2's ellipse angle turns clockwise in the picture
        fx = tuple(int(round(v * 16)) for v in inframe)
        body = np.zeros((h, w), np.float32)
        cv2.ellipse(body, fx, (18 * 16, 8 * 16), ang_img, 0, 360, 1.0, -1, cv2.LINE_AA, 4)
        img = img * (1 - body[..., None]) + 30.0 * body[..., None]
        img += noise_rng.normal(0.0, 2.0, img.shape).astype(np.float32)
        bgr = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        if first is None:
            first = c.copy()
        g = (p - first) * metres_per_pixel * np.array([1.0, -1.0])
        yield bgr, {"index": k, "ground": [float(g[0]), float(g[1])],
                    "ground_px": [float(v) for v in inframe], "heading": heading, "angle": float(angle),
                    "offset": None if turn else [float(v) for v in first - c]}
