"""Soft keying: chroma key, background subtraction, and the contact shadow.

Both keys give a soft alpha in [0, 1] (float32) and a shadow opacity in [0, 1]
for background pixels that the subject darkens. The thresholds are learned
from sampled frames of the footage itself (:func:`fit_key`), so that the same
code keys a green screen, a white open field and an infrared fly arena.

Chroma key works in OpenCV's YCrCb space: the key colour is a tight cluster in
(Cr, Cb); alpha rises from 0 to 1 as a pixel's chroma distance to the key grows
from the background's spread to a few times that. Spill is removed by taking
the key colour's chroma out of semi-transparent and edge pixels.

Background subtraction compares each frame to a temporal median of sampled
frames. A pixel that equals the background scaled by ``s`` in
``[shadow_min, 1]`` is explained as shadow (darker, same colour); what the
scaled background cannot explain is subject. This keeps dark shadows out of the
mouse's alpha and keeps a black mouse (far darker than any shadow) in it.

A grey subject on a grey floor has a fur rim that the scaled background
explains too: its soft edge is, pixel for pixel, the floor darkened. Such a
rim is kept whole by growing the subject's core into the shadow-explained
pixels connected to it that are darker than ``rim_below`` (the background
scaled by less than that). The level is learned from the samples
(:func:`_learn_rim`): the grey rim is a ramp from the subject's colour to the
floor's, so the area grown rises steadily with the level; a contact shadow
lying on the floor beside the subject is a plateau, lighter than the rim,
and is only reached after a gap where raising the level adds no pixels. The
level stops at that gap, so the shadow stays in the shadow matte. The rim is
grown at most a fixed fraction of the subject's size from its core, so a grey
patch beside it (a reflection on the arena's wall) is not taken whole. Measured
(``bench/bench_key.py``): a grey synthetic mouse's alpha covers 0.76 of its
true matte without the rim and 1.00 with it; the shared open-field mouse's
alpha covers 0.68 of its dark area without and 1.00 with it.
"""

import os
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import VideoSpritesError

__all__ = ["KeyModel", "fit_key", "choose_key", "apply_key", "frame_background", "green_fraction", "despill",
           "noise_level", "load_clean_plate"]

_KINDS = ("chroma", "difference", "alpha")


@dataclass
class KeyModel:
    """Everything needed to key frames of one clip.

    Attributes
    ----------
    kind : str
        ``"chroma"``, ``"difference"`` or ``"alpha"`` (image sequences that
        already carry alpha).
    key_crcb : (float, float)
        Key colour chroma (chroma key).
    inner, outer : float
        Distances (chroma units for chroma key, noise-normalised residual for
        difference key) at which alpha is 0 and 1.
    background : ndarray or None
        Background plate, float32 BGR (H, W, 3), for the shadow reference.
    noise : float
        Background noise level (grey levels), for the shadow dead zone.
    shadow_min : float
        Darkest background scaling still explained as shadow.
    local : bool
        The camera moves (the temporal median does not explain the frames):
        each frame is compared to a wide spatial median of itself instead.
    local_kernel : int
        Kernel of that median, pixels at half resolution (odd).
    key_y : float
        Luma of the key colour. Chroma is compared after scaling a pixel up
        to this luma (down to ``shadow_min`` of it), so that a shadow on the
        screen, darker but the same colour, stays background.
    rim_below : float
        Difference key: shadow-explained pixels connected to the subject's
        core whose background scaling is below this are subject (a grey
        subject's rim); 0 turns it off.
    rim_width : float
        The farthest such a rim reaches from the core, pixels (learned with
        ``rim_below`` from the subject's size).
    """

    kind: str
    key_crcb: tuple = (0.0, 0.0)
    inner: float = 0.0
    outer: float = 1.0
    background: np.ndarray = field(default=None, repr=False)
    noise: float = 2.0
    shadow_min: float = 0.5
    local: bool = False
    local_kernel: int = 0
    key_y: float = 0.0
    rim_below: float = 0.0
    rim_width: float = 0.0

    def __post_init__(self):
        self.bg_energy = None if self.background is None else _dot3(self.background, self.background)

    def downscaled(self, factor=2):
        """The same key for frames shrunk by ``factor`` (for fast detection)."""
        bg = None
        if self.background is not None:
            h, w = self.background.shape[:2]
            bg = cv2.resize(self.background, (max(w // factor, 1), max(h // factor, 1)),
                            interpolation=cv2.INTER_AREA)
        k = max((self.local_kernel // factor) | 1, 3) if self.local else 0
        return KeyModel(self.kind, self.key_crcb, self.inner, self.outer, bg, self.noise, self.shadow_min,
                        self.local, k, self.key_y, self.rim_below, self.rim_width / factor)

    def describe(self):
        """JSON-able parameters (without the background plate)."""
        d = {k: v for k, v in self.__dict__.items() if k not in ("background", "bg_energy")}
        d.update(inner=float(self.inner), outer=float(self.outer), noise=float(self.noise),
                 rim_below=float(self.rim_below), rim_width=float(self.rim_width))
        d["key_crcb"] = [float(v) for v in self.key_crcb]
        return d


def _key_distance(ycc, key_crcb, key_y, shadow_min):
    """Chroma distance of YCrCb uint8 pixels to the key, shadows forgiven.

    A pixel darker than the key by a factor ``s >= shadow_min`` has its chroma
    (relative to neutral) divided by ``s`` first: a shadow on the screen is
    the key colour scaled down, and comes out at distance ~0.
    """
    y = ycc[..., 0].astype(np.float32)
    c = ycc[..., 1:].astype(np.float32) - 128.0
    if key_y > 0:
        s = np.clip(y / key_y, shadow_min, 1.0)
        c /= s[..., None]
    c -= np.asarray(key_crcb, np.float32) - 128.0
    return cv2.magnitude(np.ascontiguousarray(c[..., 0]), np.ascontiguousarray(c[..., 1]))


def green_fraction(frames):
    """Fraction of pixels that are saturated green, over ``frames`` (list of BGR uint8)."""
    total = 0.0
    for f in frames:
        b, g, r = (f[..., c].astype(np.int16) for c in range(3))
        total += np.mean((g > r + 30) & (g > b + 30))
    return total / max(len(frames), 1)


def choose_key(samples, channels=3):
    """Pick a key from the footage itself.

    Returns ``("alpha" | "chroma" | "difference", reason)``.
    """
    if channels == 4:
        return "alpha", "frames carry an alpha channel"
    gf = green_fraction([s[..., :3] for s in samples])
    if gf > 0.4:
        return "chroma", f"{gf * 100:.0f}% of pixels are green screen"
    return "difference", f"only {gf * 100:.0f}% of pixels are green: background subtraction"


def _median_background(samples):
    stack = np.stack([s[..., :3] for s in samples])
    return np.median(stack, axis=0).astype(np.float32)


def load_clean_plate(plate, clip):
    """The clean plate ``plate`` (an image path or a frame index of ``clip``) as float32 BGR, checked.

    Parameters
    ----------
    plate : str or os.PathLike or int
    clip : core.extraction.footage.Footage
        The footage it is the background of (its size, its frames).

    Raises
    ------
    VideoSpritesError
        The file is missing or unreadable, its size is not the footage's, or
        the frame does not exist; the message names the file and the sizes.
    """
    w, h = clip.size
    if isinstance(plate, (int, np.integer)) and not isinstance(plate, bool):
        if not 0 <= int(plate) < clip.count:
            raise VideoSpritesError(f"clean plate: frame {int(plate)} is not in {clip.path} "
                                    f"(frames 0 to {clip.count - 1})", path=clip.path)
        frame = clip.read(int(plate))
        return np.ascontiguousarray(frame[..., :3]).astype(np.float32)
    path = os.path.abspath(os.fspath(plate))
    if not os.path.isfile(path):
        raise VideoSpritesError(f"clean plate {path} does not exist", path=path)
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise VideoSpritesError(f"clean plate {path} is not a readable image", path=path)
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = np.clip(img * 255.0, 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    if (img.shape[1], img.shape[0]) != (w, h):
        raise VideoSpritesError(f"clean plate {path} is {img.shape[1]}x{img.shape[0]} but the footage "
                                f"{clip.path} is {w}x{h}; give an image of the footage's size", path=path)
    return np.ascontiguousarray(img[..., :3]).astype(np.float32)


def fit_key(samples, kind, key_colour=None, shadow_min=0.5, softness=1.0, moving=None, background=None):
    """Learn a key from sampled frames.

    Parameters
    ----------
    samples : list of ndarray
        BGR(A) uint8 frames spread over the clip (20 to 60 is plenty).
    kind : {"chroma", "difference", "alpha"}
        Key to fit.
    key_colour : (int, int, int), optional
        RGB key colour for chroma key; estimated from the frames when omitted.
    shadow_min : float
        Darkest background scaling explained as shadow (difference key).
    softness : float
        Width of the soft edge relative to the default.
    moving : bool or None
        The camera is known to move (True) or to be still (False); None
        decides from how much of the samples the temporal median explains.
    background : ndarray (H, W, 3), optional
        A clean plate (the empty scene, BGR) used instead of the temporal
        median; the camera is then taken to be still.

    Returns
    -------
    KeyModel

    Raises
    ------
    VideoSpritesError
        When the samples cannot support the key (no green for chroma key, too
        few frames for a background).
    """
    if kind not in _KINDS:
        raise VideoSpritesError(f"unknown key {kind!r}; choose one of {', '.join(_KINDS)}")
    if not samples:
        raise VideoSpritesError("no frames to learn the key from")
    if kind == "alpha":
        return KeyModel("alpha")
    if background is not None:
        background = np.ascontiguousarray(np.asarray(background)[..., :3], dtype=np.float32)
        if background.shape[:2] != samples[0].shape[:2]:
            raise VideoSpritesError(f"clean plate is {background.shape[1]}x{background.shape[0]} but the frames "
                                    f"are {samples[0].shape[1]}x{samples[0].shape[0]}")
        moving = False
    else:
        background = _median_background(samples)
    if kind == "chroma":
        if key_colour is None:
            px = background.reshape(-1, 3).astype(np.uint8)
            b, g, r = (px[:, c].astype(np.int16) for c in range(3))
            green = (g > r + 30) & (g > b + 30)
            if green.mean() < 0.05:
                raise VideoSpritesError("chroma key: no green screen found (less than 5% green pixels); "
                                        "use --key difference or pick the key colour")
            ycc = cv2.cvtColor(px[green].reshape(-1, 1, 3), cv2.COLOR_BGR2YCrCb).reshape(-1, 3).astype(np.float32)
        else:
            rgb = np.array(key_colour, np.uint8)[::-1].reshape(1, 1, 3)
            ycc = cv2.cvtColor(rgb, cv2.COLOR_BGR2YCrCb).reshape(-1, 3).astype(np.float32)
        key, key_y = ycc[:, 1:], float(np.median(ycc[:, 0]))
        centre = np.median(key, axis=0)
        # Spread of the key colour on the actual screen: the 99th percentile
        # of chroma distance among screen-coloured background pixels.
        d_all = _key_distance(cv2.cvtColor(np.clip(background, 0, 255).astype(np.uint8), cv2.COLOR_BGR2YCrCb),
                              centre, key_y, shadow_min)
        near = d_all[d_all < 25]
        spread = float(np.percentile(near, 99)) if near.size > 100 else 6.0
        inner = max(spread * 1.2, 4.0)
        background = _screen_plate(background, d_all > inner)
        outer = inner + max(14.0, 2.0 * inner)
        # A pixel that is part subject, part screen lies between the two in
        # chroma; for alpha to grow in proportion, the ramp must end at the
        # subject's own distance from the key (its typical one, learned here).
        far = []
        for smp in samples[:: max(len(samples) // 10, 1)]:
            d = _key_distance(cv2.cvtColor(np.ascontiguousarray(smp[..., :3]), cv2.COLOR_BGR2YCrCb),
                              centre, key_y, shadow_min)
            far.append(d[d > outer])
        far = np.concatenate(far)
        if far.size > 50:
            outer = max(outer, 0.75 * float(np.median(far)))
        outer = inner + (outer - inner) * softness
        noise = _noise(samples, background)
        return KeyModel("chroma", tuple(float(v) for v in centre), inner, outer, background, noise, shadow_min,
                        key_y=key_y)
    if len(samples) < 5:
        raise VideoSpritesError("background subtraction needs at least 5 frames of footage")
    noise = _noise(samples, background)
    model = KeyModel("difference", (0.0, 0.0), 3.0, 3.0 + 5.0 * softness, background, noise, shadow_min)
    # A subject covers a small part of the frame. If most samples differ from
    # the temporal median over a large area, the camera (or a crop) moves.
    if moving is None:
        covered = np.median([np.mean(apply_key(model, s, alpha_only=True)[0] > 0.5)
                             for s in samples[:: max(len(samples) // 10, 1)]])
        moving = covered > 0.2
    if moving:
        h, w = samples[0].shape[:2]
        k = int(min(max(min(h, w) // 8, 5), 255)) | 1
        return KeyModel("difference", (0.0, 0.0), 3.0, 3.0 + 5.0 * softness, None,
                        _noise(samples, None, k), shadow_min, True, k)
    model.rim_below, model.rim_width = _learn_rim(model, samples)
    return model


#: levels tried for a grey rim's edge (background scaling), and the highest one taken. At 0.85 the
#: shared mouse's sprites took in its contact shadow and wall reflection (96% of its dark area, but
#: Figure 7c on it left both mice short of their targets); at 0.8 they cover 92% and 7c is met (89%
#: while the soft edge lay wholly below the level, so pixels just darker than it were half transparent).
_RIM_STEP = 0.025
_RIM_TOP = 0.8
#: a level that adds less than this fraction of the subject's core area ends the rim
_RIM_GAP = 0.004
#: soft edge of a grown rim, in background scaling
_RIM_SOFT = 0.05
#: a rim reaches at most this fraction of the subject's size (square root of its core's area) from the core
_RIM_REACH = 0.15
_K3 = np.ones((3, 3), np.uint8)


def _scaling(model, frame):
    """Per pixel: alpha without the rim, the background's scaling ``s``, how grey the pixel is, the dead zone.

    Grey: the pixel's colour off the line through black and the background
    colour (grey levels per channel), small for a grey or black subject on a
    grey floor.
    """
    f = np.ascontiguousarray(frame[..., :3]).astype(np.float32)
    bb = np.maximum(model.bg_energy, 1.0)
    fb = _dot3(f, model.background)
    ff = _dot3(f, f)
    s_c = np.clip(fb / bb, model.shadow_min, 1.0)
    resid2 = np.maximum(ff - 2.0 * s_c * fb + s_c * s_c * bb, 0.0)
    alpha = _ramp(np.sqrt(resid2) * (1.0 / (model.noise * 1.7320508)), model.inner, model.outer)
    off = np.sqrt(np.maximum(ff - fb * fb / bb, 0.0) / 3.0)
    return alpha, fb / bb, off, _darker(model, bb)


def _core(alpha):
    core = cv2.morphologyEx((alpha > 0.5).astype(np.uint8), cv2.MORPH_OPEN, _K3)
    return core > 0


def _darker(model, bb):
    """How far below 1 a pixel's background scaling must be for the noise not to explain it."""
    return 3.0 * model.noise / np.sqrt(np.maximum(bb, 1.0) / 3.0)


def _grown(core, s, level, dead, width):
    """Pixels outside ``core``, darker than ``level`` and than the noise, joined to it through such pixels.

    Grown at most ``width`` pixels (geodesic) from the core, so that a grey
    patch beside the subject (its reflection on a wall, say) is not taken
    whole.
    """
    cand = (s < level) & (1.0 - s > dead) & ~core
    if not cand.any() or not core.any():
        return np.zeros_like(core)
    allowed = (core | cand).astype(np.uint8)
    region = core.astype(np.uint8)
    for _ in range(max(int(round(width)), 1)):
        nxt = cv2.dilate(region, _K3) & allowed
        if np.array_equal(nxt, region):
            break
        region = nxt
    return (region > 0) & cand


def _learn_rim(model, samples):
    """``(level, width)``: shadow-explained pixels joined to a subject, darker than ``level``, are its rim (0: none).

    Only for subjects that are grey against the floor (their core lies on the
    floor colour's line through black): a coloured subject's rim is not
    explained by the scaled floor and needs no help. The level is raised in
    steps from ``shadow_min``; while it climbs the rim's ramp every step adds
    pixels. The first step that adds (almost) none is the gap between the rim
    and anything lighter (a contact shadow on the floor beside the subject):
    the level stops there, at most at :data:`_RIM_TOP`.
    """
    picks = samples[:: max(len(samples) // 10, 1)][:10]
    levels = np.arange(model.shadow_min + _RIM_STEP, _RIM_TOP + 1e-9, _RIM_STEP)
    grown = np.zeros(len(levels))
    core_area, grey, largest, cases = 0, [], [], []
    for smp in picks:
        alpha, s, off, dead = _scaling(model, smp)
        core = _core(alpha)
        if core.sum() < 20:
            continue
        n, _, stats, _ = cv2.connectedComponentsWithStats(core.astype(np.uint8), connectivity=8)
        largest.append(int(stats[1:, cv2.CC_STAT_AREA].max()))
        core_area += int(core.sum())
        grey.append(float(np.mean(off[core] < 4.0 * model.noise)))
        cases.append((core, s, dead))
    if not grey or np.median(grey) < 0.5:
        return 0.0, 0.0
    width = max(2.0, _RIM_REACH * float(np.sqrt(np.median(largest))))
    for core, s, dead in cases:
        for k, level in enumerate(levels):
            grown[k] += _grown(core, s, level, dead, width).sum()
    added = np.diff(np.concatenate([[0.0], grown])) / max(core_area, 1)
    for k in range(1, len(levels)):
        if added[k] < _RIM_GAP:
            return float(levels[k]), width
    return float(levels[-1]), width


def _screen_plate(background, not_screen):
    """The green screen without the subject, for the shadow reference.

    Where the temporal median still shows the subject (it stood still), the
    screen is filled in from the surrounding screen (at quarter size: the
    screen is smooth).
    """
    if not not_screen.any():
        return background
    h, w = not_screen.shape
    small = cv2.resize(background, (max(w // 4, 1), max(h // 4, 1)), interpolation=cv2.INTER_AREA)
    mask = cv2.resize(not_screen.astype(np.uint8) * 255, (small.shape[1], small.shape[0]),
                      interpolation=cv2.INTER_NEAREST)
    mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))
    filled = cv2.inpaint(np.clip(small, 0, 255).astype(np.uint8), mask, 3, cv2.INPAINT_TELEA)
    big = cv2.resize(filled, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    return np.where(not_screen[..., None], big, background).astype(np.float32)


def _local_background(bgr, k):
    h, w = bgr.shape[:2]
    small = cv2.resize(bgr, (max(w // 2, 1), max(h // 2, 1)), interpolation=cv2.INTER_AREA)
    return cv2.resize(cv2.medianBlur(small, k), (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)


def _noise(samples, background, local_kernel=0):
    """Robust noise level (grey levels) of frames around their background.

    The larger of the median absolute deviation and the 90th percentile, so
    that footage with mostly black, noiseless background still gets a level
    that its texture (a mesh floor, say) does not exceed.
    """
    devs = []
    for s in samples[:10]:
        bg = _local_background(s[..., :3], local_kernel) if local_kernel else background
        devs.append(np.abs(s[..., :3].astype(np.float32) - bg).max(axis=-1).ravel())
    return noise_level(np.concatenate(devs))


def noise_level(devs):
    """Robust noise level (grey levels) from pixels' largest channel deviation from their background.

    See :func:`_noise`; used as well for a moving camera's mosaic background.
    """
    devs = np.asarray(devs, np.float32)
    if devs.size == 0:
        return 1.0
    return max(1.4826 * float(np.median(devs)), float(np.percentile(devs, 90)) / 1.645, 1.0)


_LUM = np.array([[0.114, 0.587, 0.299]], np.float32)
_ONES = np.ones((1, 3), np.float32)


def _dot3(a, b):
    """Per-pixel dot product of two (H, W, 3) float32 images."""
    return cv2.transform(a * b, _ONES).reshape(a.shape[:2])


def _ramp(x, lo, hi):
    return np.clip((x - lo) / np.maximum(hi - lo, 1e-6), 0.0, 1.0)


def despill(bgr, alpha, key_crcb):
    """Remove the key colour's chroma from a subject's pixels.

    The chroma component along the key colour's direction (from neutral grey)
    is taken out wherever it is positive: green fringes on a green screen
    become neutral, other colours keep their hue.

    Parameters
    ----------
    bgr : ndarray (H, W, 3) uint8
    alpha : ndarray (H, W) float32
        Unused pixels (alpha 0) are left as they are.
    key_crcb : (float, float)
        Key colour chroma.

    Returns
    -------
    ndarray (H, W, 3) uint8
    """
    ycc = cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb)
    used = alpha > 0
    c = ycc[used][:, 1:].astype(np.float32) - 128.0
    k = np.asarray(key_crcb, np.float32) - 128.0
    k /= max(float(np.linalg.norm(k)), 1e-6)
    along = np.maximum(c @ k, 0.0)
    c -= along[:, None] * k
    ycc[used, 1:] = np.clip(c + 128.0, 0, 255).astype(np.uint8)
    return cv2.cvtColor(ycc, cv2.COLOR_YCrCb2BGR)


def frame_background(model, frame):
    """The background this frame is compared with (None for the alpha key).

    A fixed plate for a static camera; for a moving camera, a wide median of
    the frame itself (compute it once per frame and pass it to
    :func:`apply_key` for each window).
    """
    if model.kind == "alpha":
        return None
    if model.local:
        return _local_background(frame[..., :3], model.local_kernel)
    return model.background


def apply_key(model, frame, roi=None, background=None, alpha_only=False):
    """Key one frame.

    Parameters
    ----------
    model : KeyModel
    frame : ndarray (H, W, 3 or 4) uint8, BGR(A)
    roi : (x0, y0, x1, y1), optional
        Only key this window (returns arrays of the window's size).
    background : ndarray, optional
        The frame's full-size background from :func:`frame_background`
        (saves recomputing it for a moving camera).
    alpha_only : bool
        Skip the shadow and the despilled colour (returned as None); for
        finding subjects.

    Returns
    -------
    alpha : ndarray float32 in [0, 1]
        Subject opacity.
    shadow : ndarray float32 in [0, 1]
        Darkening of the background (0 under the subject).
    colour : ndarray uint8 BGR
        Frame colours with key spill removed.
    """
    frame_full = frame
    if roi is not None:
        x0, y0, x1, y1 = roi
        frame = frame[y0:y1, x0:x1]
    bgr = frame[..., :3]
    if model.kind == "alpha":
        alpha = frame[..., 3].astype(np.float32) / 255.0 if frame.shape[2] == 4 else np.ones(frame.shape[:2],
                                                                                              np.float32)
        return alpha, np.zeros_like(alpha), np.ascontiguousarray(bgr)
    if model.local:
        if background is None:
            background = _local_background(frame_full[..., :3], model.local_kernel)
        bg = background if roi is None else background[y0:y1, x0:x1]
        bb = None
    else:
        bg = model.background if roi is None else model.background[y0:y1, x0:x1]
        bb = model.bg_energy if roi is None else model.bg_energy[y0:y1, x0:x1]
    f = bgr.astype(np.float32)
    if model.kind == "chroma":
        dist = _key_distance(cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2YCrCb), model.key_crcb,
                             model.key_y, model.shadow_min)
        alpha = _ramp(dist, model.inner, model.outer)
        if alpha_only:
            return alpha, None, None
        colour = despill(bgr, alpha, model.key_crcb)
        lum_f = cv2.transform(f, _LUM).reshape(f.shape[:2])
        lum_b = np.maximum(cv2.transform(bg, _LUM).reshape(f.shape[:2]), 1.0)
        dark = 1.0 - lum_f / lum_b
        dead = 3.0 * model.noise / lum_b
        shadow = _ramp(dark, dead, 1.0) * (1.0 - alpha)
        return alpha, shadow.astype(np.float32), colour
    # Difference key: the best scaling s of the background explaining the
    # pixel, from dot products only (no per-pixel residual vectors).
    if bb is None:
        bb = _dot3(bg, bg)
    bb = np.maximum(bb, 1.0)
    fb = _dot3(f, bg)
    ff = _dot3(f, f)
    s_c = np.clip(fb / bb, model.shadow_min, 1.0)
    resid2 = np.maximum(ff - 2.0 * s_c * fb + s_c * s_c * bb, 0.0)
    z = np.sqrt(resid2) * (1.0 / (model.noise * 1.7320508))
    alpha = _ramp(z, model.inner, model.outer)
    if model.rim_below > 0:
        # a grey subject's rim: darker than any shadow beside it, joined to its core
        s = fb / bb
        # the soft edge straddles the level (half opaque at it), so the rim is whole up to the level
        edge = model.rim_below + 0.5 * _RIM_SOFT
        rim = _grown(_core(alpha), s, edge, _darker(model, bb), model.rim_width)
        alpha = np.where(rim, np.maximum(alpha, _ramp(edge - s, 0.0, _RIM_SOFT)), alpha)
    if alpha_only:
        return alpha.astype(np.float32), None, None
    lum_b = np.sqrt(bb / 3.0)
    dead = 3.0 * model.noise / lum_b
    shadow = _ramp(1.0 - s_c, dead, 1.0) * (1.0 - alpha)
    return alpha.astype(np.float32), shadow.astype(np.float32), np.ascontiguousarray(bgr)
