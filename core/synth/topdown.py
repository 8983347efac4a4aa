"""Top-down synthetic footage: a creature seen from straight above, at a known scale.

:func:`render_topdown` renders a top-down clip (optionally under a panning
camera) and :func:`render_grey_topdown` a greyscale arena mouse with a grey fur
rim and an offset contact shadow, both with exact truth, in memory: for the
tests and benchmarks of keying, registration and camera models.
"""

import cv2
import numpy as np

from ..errors import VideoSpritesError
from .clip import _validate

__all__ = ["render_topdown", "render_grey_topdown", "floor_texture"]


def floor_texture(rng, width, height, textured=True):
    """A light grey floor, ``(height, width)`` float32 in 120..230: fine and coarse noise, or flat 175.

    Texture at two scales gives registration something to hold on to at any
    shift; a flat floor (``textured`` False) gives it nothing.
    """
    if not textured:
        return np.full((height, width), 175.0, np.float32)
    floor = 175.0 + 50.0 * cv2.GaussianBlur(rng.standard_normal((height, width)).astype(np.float32), (0, 0), 3.0)
    floor += cv2.GaussianBlur(rng.standard_normal((height, width)).astype(np.float32), (0, 0), 12.0) * 120.0
    return np.clip(floor, 120, 230).astype(np.float32)


def render_topdown(frames=120, size=(320, 240), metres_per_pixel=0.00125, pan=(0.0, 0.0), textured=True,
                   still=False, seed=0):
    """A top-down clip at a known scale, optionally with a camera that pans: frames and truth in memory.

    A dark elliptical "mouse" (36 x 16 px) walks a smooth loop over a light
    floor seen from straight above. With ``pan`` the camera moves by that
    many pixels per frame (x right, y down), so the floor's content moves the
    other way; the mouse's loop is carried along with the camera so that it
    stays in view (with ``still`` it stands still on the floor instead).

    Parameters
    ----------
    frames : int
    size : (int, int)
        Width and height, pixels.
    metres_per_pixel : float
        The floor's scale.
    pan : (float, float)
        Camera motion, pixels per frame.
    textured : bool
        A floor with fine texture (registrable) or a flat one (not).
    still : bool
        The mouse stands still on the floor.
    seed : int

    Returns
    -------
    iterator of (bgr, row)
        ``bgr`` (H, W, 3) uint8; ``row`` with ``index``, ``ground`` (metres,
        world origin at the first frame's centre, y up), ``ground_px`` (the
        mouse's centre in this frame, pixels) and ``offset`` (the floor's
        shift in this frame from the first, pixels).
    """
    frames, seed, size, _, _ = _validate(frames, seed, size, "plate", 30.0)
    if not metres_per_pixel > 0:
        raise VideoSpritesError("metres_per_pixel must be positive")
    w, h = size
    pan = np.asarray(pan, float).reshape(2)
    rng = np.random.default_rng([seed, 7])
    margin = int(np.ceil(np.abs(pan).max() * frames)) + 8
    fh, fw = h + 2 * margin, w + 2 * margin
    floor = floor_texture(rng, fw, fh, textured)
    noise_rng = np.random.default_rng([seed, 8])
    centre = np.array([w / 2.0, h / 2.0])
    amp = np.array([0.3 * w, 0.25 * h])

    def loop(k):
        t = 2 * np.pi * k / 90.0
        return centre + amp * np.array([np.sin(t), np.sin(2 * t) / 2]), amp * np.array([np.cos(t), np.cos(2 * t)])

    for k in range(frames):
        cam = pan * k  # camera position, pixels from the first frame's
        if still:
            pos, vel = centre + np.array([-0.2 * w, 0.1 * h]), np.array([1.0, 0.3])
        else:
            pos, vel = loop(k)
            pos = pos + cam
        # the sensor integrates the floor over each pixel: sample it 4x finer, then average
        M = np.float32([[0.25, 0, margin + cam[0] - 0.375], [0, 0.25, margin + cam[1] - 0.375]])
        img = cv2.warpAffine(floor, M, (4 * w, 4 * h), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        img = cv2.merge([img * 0.95, img, img * 0.9])
        inframe = pos - cam
        ang = float(np.degrees(np.arctan2(vel[1], vel[0])))
        fx = tuple(int(round(v * 16)) for v in inframe)
        body = np.zeros((h, w), np.float32)
        cv2.ellipse(body, fx, (18 * 16, 8 * 16), ang, 0, 360, 1.0, -1, cv2.LINE_AA, 4)
        img = img * (1 - body[..., None]) + 30.0 * body[..., None]
        img += noise_rng.normal(0.0, 2.0, img.shape).astype(np.float32)
        bgr = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        g = (pos - centre) * metres_per_pixel * np.array([1.0, -1.0])
        yield bgr, {"index": k, "ground": [float(g[0]), float(g[1])], "ground_px": [float(v) for v in inframe],
                    "offset": [float(-cam[0]), float(-cam[1])]}


def _aa_ellipse(size, centre, axes, angle):
    """Anti-aliased ellipse coverage in [0, 1], float32 (H, W)."""
    w, h = size
    out = np.zeros((h, w), np.float32)
    if min(axes) <= 0:
        return out
    c = tuple(int(round(v * 16)) for v in centre)
    ax = tuple(int(round(v * 16)) for v in axes)
    cv2.ellipse(out, c, ax, angle, 0, 360, 1.0, -1, cv2.LINE_AA, 4)
    return out


def render_grey_topdown(frames=120, size=(320, 240), rim=4.0, rim_grey=0.55, shadow=0.3,
                        shadow_offset=(5.0, 4.0), still_from=None, subject=True, seed=0):
    """A greyscale top-down clip of a dark "mouse" with a soft grey fur rim: frames and exact mattes.

    The mouse (a 36 x 16 px dark body, grown by ``rim`` pixels of fur) walks
    the loop of :func:`render_topdown` over a grey floor. Its fur fades from
    the body's near-black to ``rim_grey`` times the floor's grey at its edge,
    so that the rim is, pixel for pixel, what a shadow on the floor would
    look like; the fur is opaque (part of the true matte). A soft contact
    shadow of opacity ``shadow`` lies on the floor beside it, shifted by
    ``shadow_offset`` pixels (light from one side). Every channel is equal.

    Parameters
    ----------
    frames : int
    size : (int, int)
    rim : float
        Width of the grey fur, pixels (0: a plain dark ellipse).
    rim_grey : float
        The fur's outer edge as a fraction of the floor's grey.
    shadow : float
        Contact-shadow opacity at its darkest (0: none).
    shadow_offset : (float, float)
        Shift of the shadow from the mouse, pixels.
    still_from : int or None
        From this frame on, the mouse stands still where it is.
    subject : bool
        False renders the empty floor (a clean plate), same noise stream.
    seed : int

    Returns
    -------
    iterator of (bgr, alpha, shadow, row)
        ``bgr`` (H, W, 3) uint8 (grey); ``alpha`` and ``shadow`` (H, W)
        float32 true mattes in [0, 1]; ``row`` with ``index``, ``ground_px``
        (the mouse's centre, pixels) and ``still``.
    """
    frames, seed, size, _, _ = _validate(frames, seed, size, "plate", 30.0)
    w, h = size
    rng = np.random.default_rng([seed, 9])
    floor = 165.0 + 6.0 * cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 6.0)
    floor += 10.0 * cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 40.0) * 8.0
    floor = np.clip(floor, 120, 210).astype(np.float32)
    noise_rng = np.random.default_rng([seed, 10])
    centre = np.array([w / 2.0, h / 2.0])
    amp = np.array([0.3 * w, 0.25 * h])
    pos = vel = None
    for k in range(frames):
        if still_from is None or k <= still_from or pos is None:
            t = 2 * np.pi * k / 90.0
            pos = centre + amp * np.array([np.sin(t), np.sin(2 * t) / 2])
            vel = amp * np.array([np.cos(t), np.cos(2 * t)])
        still = still_from is not None and k > still_from
        img = floor.copy()
        alpha = np.zeros((h, w), np.float32)
        shade = np.zeros((h, w), np.float32)
        if subject:
            ang = float(np.degrees(np.arctan2(vel[1], vel[0])))
            body = _aa_ellipse(size, pos, (18.0, 8.0), ang)
            alpha = _aa_ellipse(size, pos, (18.0 + rim, 8.0 + rim), ang)
            if shadow > 0:
                sh = _aa_ellipse(size, pos + np.asarray(shadow_offset, float), (18.0 + rim, 8.0 + rim), ang)
                shade = cv2.GaussianBlur(sh, (0, 0), 2.0) * shadow
            # the fur: near-black at the body, rim_grey of the floor at the outer edge
            core = np.clip(cv2.GaussianBlur(body, (0, 0), max(rim / 2.0, 0.5)) * 2.0, 0.0, 1.0) if rim else body
            colour = 28.0 * core + rim_grey * floor * (1.0 - core)
            img = img * (1.0 - shade)
            img = img * (1.0 - alpha) + colour * alpha
        img = img + noise_rng.normal(0.0, 2.0, img.shape).astype(np.float32)
        grey = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        yield (cv2.merge([grey, grey, grey]), alpha, shade,
               {"index": k, "ground_px": [float(pos[0]), float(pos[1])], "still": bool(still)})
