"""Per-sprite features and pair difference features for transitions (Section 3).

Six difference features compare two sprites ``i`` and ``j``. The first four are
*cheap*: they come from a few numbers per sprite and can be compared for every
pair in bulk (stage 1). The last two need the sprite images (stage 2):

=================  ===========================================================
``velocity``       L1 distance of the ground velocities (displacement averaged
                   over a few frames of the run), metres per frame
``colour``         L1 distance of the alpha-weighted mean RGB (0..1 per channel)
``area``           absolute difference of the alpha sum, square metres
``eccentricity``   absolute difference of the eccentricity of the alpha's
                   second image moments (0 = disc, towards 1 = a line)
``alpha_pixels``   mean absolute alpha difference (0..1) on a small raster
``colour_pixels``  mean absolute difference of premultiplied RGB (0..1) on the
                   same raster
=================  ===========================================================

All six are symmetric, non-negative and zero for identical sprites. The cheap
ones are L1 norms, so a weighted sum of them is an L1 distance between scaled
per-sprite vectors (:meth:`SpriteFeatures.cheap_vectors`), which lets stage 1
use a k-d tree instead of comparing all pairs.

The library's sprites are already perspective-corrected billboards on one
raster (:mod:`core.io.library`); the small raster is that billboard shrunk with
``cv2.INTER_AREA``, kept in memory as planar ``uint8`` (alpha, then R, G, B
premultiplied by alpha): ``4 * h * w`` bytes per sprite.
"""

import cv2
import numpy as np

from ..errors import VideoSpritesError
from ..progress import check_cancel, report

__all__ = ["FEATURE_NAMES", "CHEAP_FEATURES", "SpriteFeatures", "compute_features", "smoothed_velocity",
           "small_raster_shape"]

FEATURE_NAMES = ("velocity", "colour", "area", "eccentricity", "alpha_pixels", "colour_pixels")
#: number of cheap (stage-1) features, the first of :data:`FEATURE_NAMES`
CHEAP_FEATURES = 4

# Columns of the per-sprite cheap vector, by feature.
_CHEAP_COLUMNS = ((0, 2), (2, 5), (5, 6), (6, 7))


def small_raster_shape(height, width, longest=16):
    """The ``(h, w)`` of the stage-2 raster: longest side ``longest``, aspect kept."""
    longest = int(longest)
    if longest < 4:
        raise ValueError(f"stage-2 raster must be at least 4 pixels, got {longest}")
    if height >= width:
        return longest, max(2, int(round(longest * width / height)))
    return max(2, int(round(longest * height / width))), longest


class SpriteFeatures:
    """Features of every sprite of a library, in memory.

    Parameters
    ----------
    cheap : ndarray (N, 7) float64
        ``vx, vy`` (metres per frame), mean ``r, g, b`` (0..1), area (m^2),
        eccentricity (0..1).
    small : ndarray (N, 4, h * w) uint8
        Planar small raster: alpha, premultiplied R, G, B.
    small_shape : (int, int)
        ``(h, w)`` of the small raster.
    """

    def __init__(self, cheap, small, small_shape):
        self.cheap = np.asarray(cheap, np.float64)
        self.small = np.ascontiguousarray(small, np.uint8)
        self.small_shape = tuple(int(s) for s in small_shape)
        if self.cheap.ndim != 2 or self.cheap.shape[1] != 7:
            raise ValueError(f"cheap features must be (N, 7), got {self.cheap.shape}")
        if self.small.shape != (len(self.cheap), 4, self.small_shape[0] * self.small_shape[1]):
            raise ValueError(f"small raster of shape {self.small.shape} does not match "
                             f"{len(self.cheap)} sprites at {self.small_shape}")

    def __len__(self):
        return len(self.cheap)

    def _pairs(self, i, j):
        i = np.asarray(i, np.int64).ravel()
        j = np.asarray(j, np.int64).ravel()
        if i.shape != j.shape:
            raise ValueError("i and j must have the same length")
        n = len(self)
        if i.size and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n):
            raise IndexError(f"sprite index outside 0..{n - 1}")
        return i, j

    def cheap_differences(self, i, j):
        """The four cheap difference features of pairs ``(i[k], j[k])``, shape ``(P, 4)``."""
        i, j = self._pairs(i, j)
        diff = np.abs(self.cheap[i] - self.cheap[j])
        return np.stack([diff[:, a:b].sum(axis=1) for a, b in _CHEAP_COLUMNS], axis=1)

    def cheap_vectors(self, weights):
        """Per-sprite vectors whose L1 distances are ``cheap_differences @ weights``.

        Parameters
        ----------
        weights : array_like (4,)
            Non-negative weight of each cheap feature.

        Returns
        -------
        ndarray (N, 7) float64
        """
        weights = np.asarray(weights, np.float64)
        if weights.shape != (CHEAP_FEATURES,) or np.any(weights < 0):
            raise ValueError("cheap weights must be 4 non-negative numbers")
        col = np.empty(7)
        for w, (a, b) in zip(weights, _CHEAP_COLUMNS):
            col[a:b] = w
        return self.cheap * col

    def pixel_differences(self, i, j, block=4096):
        """The two stage-2 features of pairs ``(i[k], j[k])``, shape ``(P, 2)``.

        Work goes in blocks of ``block`` pairs so that temporary memory stays
        at ``block * 4 * h * w`` bytes whatever the number of pairs.
        """
        i, j = self._pairs(i, j)
        s = self.small.shape[2]
        # A plane's sum of byte differences fits uint16 up to 257 pixels; uint16
        # sums are markedly faster than wider ones.
        acc = np.uint16 if s * 255 <= np.iinfo(np.uint16).max else np.uint32
        out = np.empty((len(i), 2), np.float64)
        for start in range(0, len(i), block):
            a = np.take(self.small, i[start:start + block], axis=0)
            b = np.take(self.small, j[start:start + block], axis=0)
            d = cv2.absdiff(a.reshape(len(a), -1), b.reshape(len(b), -1)).reshape(a.shape)
            sums = d.sum(axis=2, dtype=acc).astype(np.float64)
            out[start:start + block, 0] = sums[:, 0]
            out[start:start + block, 1] = sums[:, 1:].sum(axis=1) / 3.0
        out /= 255.0 * s
        return out

    def pair_features(self, i, j):
        """All six difference features (:data:`FEATURE_NAMES`), shape ``(P, 6)``."""
        return np.concatenate([self.cheap_differences(i, j), self.pixel_differences(i, j)], axis=1)


def _eccentricity(m):
    if m["m00"] <= 0:
        return 0.0
    a, b, c = m["mu20"] / m["m00"], m["mu11"] / m["m00"], m["mu02"] / m["m00"]
    half_sum, root = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    big, small = half_sum + root, max(half_sum - root, 0.0)
    return float(np.sqrt(1.0 - small / big)) if big > 0 else 0.0


def smoothed_velocity(displacement, successor, window=5):
    """Ground displacement averaged over ``window`` frames along each run.

    Extracted ground positions jitter by a pixel or so from frame to frame,
    which at walking speed is as large as the motion itself; the mean over a
    few natural neighbours (clamped at the ends of a run) is the velocity the
    viewer sees.

    Parameters
    ----------
    displacement : ndarray (N, 2)
        Metres per frame to the natural successor.
    successor : ndarray (N,)
        Natural successor, -1 at the end of a run.
    window : int
        Odd number of frames (1: no smoothing).

    Returns
    -------
    ndarray (N, 2) float64
    """
    d = np.asarray(displacement, np.float64)
    succ = np.asarray(successor, np.int64)
    n = len(succ)
    if int(window) < 1 or int(window) % 2 == 0:
        raise ValueError(f"velocity window must be a positive odd number, got {window}")
    here = np.arange(n)
    nxt = np.where(succ >= 0, succ, here)
    prv = here.copy()
    prv[succ[succ >= 0]] = here[succ >= 0]
    total = d.copy()
    fwd, back = here, here
    for _ in range(int(window) // 2):
        fwd, back = nxt[fwd], prv[back]
        total += d[fwd] + d[back]
    return total / int(window)


def compute_features(library, small=16, velocity_window=5, align=True, block=256, progress=None, cancel=None):
    """Compute :class:`SpriteFeatures` for every sprite of ``library``.

    Parameters
    ----------
    library : core.io.library.Library
        Loaded library (memory-mapped arrays are read block by block).
    small : int
        Longest side of the stage-2 raster, pixels.
    velocity_window : int
        Frames over which the velocity feature is averaged (see
        :func:`smoothed_velocity`).
    align : bool or "vertical"
        True: centre each sprite's alpha centroid before shrinking it to the
        stage-2 raster, so that pixel differences compare shapes, not places.
        ``"vertical"``: move it only up or down to the centre row; sideways the
        sprite stays where its ground point put it (where the body sits over
        the feet is part of the pose). False: no shift.
    block : int
        Sprites read at a time.
    progress, cancel : callable, optional
        See :mod:`core.progress`.

    Returns
    -------
    SpriteFeatures

    Raises
    ------
    VideoSpritesError
        When the library holds no sprites.
    """
    if align not in (True, False, "vertical"):
        raise ValueError(f"align must be True, False or 'vertical', got {align!r}")
    n = len(library)
    if n == 0:
        raise VideoSpritesError(f"sprite library {library.path} holds no sprites")
    h, w = int(library.raster["height"]), int(library.raster["width"])
    mpp = float(library.raster["metres_per_pixel"])
    sh, sw = small_raster_shape(h, w, small)
    cheap = np.zeros((n, 7), np.float64)
    cheap[:, 0:2] = smoothed_velocity(library.displacement, library.successor, velocity_window)
    planes = np.empty((n, sh * sw, 4), np.uint8)
    fx, fy = sw / w, sh / h
    for start in range(0, n, block):
        check_cancel(cancel)
        rgba = np.asarray(library.rgba[start:start + block])
        stop = start + len(rgba)
        a16 = rgba[..., 3].astype(np.uint16)
        product = rgba[..., :3] * a16[..., None]  # uint16: 255 * 255 fits
        premult = rgba.copy()
        premult[..., :3] = (product + 127) // 255
        weight = a16.reshape(len(rgba), -1).sum(axis=1, dtype=np.uint64).astype(np.float64)
        safe = np.where(weight > 0, weight, 1.0)
        colour = np.einsum("bpc->bc", product.reshape(len(rgba), -1, 3).astype(np.float32))
        cheap[start:stop, 2:5] = colour / (255.0 * safe[:, None])
        cheap[start:stop, 5] = weight / 255.0 * mpp * mpp
        for k in range(len(rgba)):
            m = cv2.moments(rgba[k, :, :, 3])
            cheap[start + k, 6] = _eccentricity(m)
            tiny = cv2.resize(premult[k], (sw, sh), interpolation=cv2.INTER_AREA)
            if align and m["m00"] > 0:
                # The extracted ground point jitters with the legs by a pixel or
                # two; compare shapes with their alpha centroids aligned (the
                # sub-pixel shift is applied on the small raster). Sideways,
                # the centroid's offset from the feet changes with the gait
                # phase, so "vertical" keeps it.
                dx = (w / 2 - m["m10"] / m["m00"]) * fx if align is True else 0.0
                dy = (h / 2 - m["m01"] / m["m00"]) * fy
                tiny = cv2.warpAffine(tiny, np.float32([[1, 0, dx], [0, 1, dy]]), (sw, sh),
                                      flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            planes[start + k] = tiny.reshape(-1, 4)
        report(progress, stop / n, f"features {stop}/{n}")
    # RGBA per pixel -> planar alpha, R, G, B
    planes = np.ascontiguousarray(planes[:, :, (3, 0, 1, 2)].transpose(0, 2, 1))
    return SpriteFeatures(cheap, planes, (sh, sw))
