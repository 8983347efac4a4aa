"""The background of a camera that moves: registered frames stitched into one picture.

A fixed camera's background is the temporal median of its frames. When the
camera pans, the same median is taken per point of the floor instead of per
pixel of the picture: frames are shifted by their registered offsets into one
larger picture (the mosaic), the subjects left out, and each frame's
background is the mosaic shifted back. Keyed against it, a sprite's edges come
out as they do for a fixed camera; the alternative, a wide spatial median of
each frame, smears the floor's texture into the subject's outline (measured on
a synthetic top-down clip: ground error 0.108 px median against 0.085 px with
the temporal median).
"""

import warnings

import cv2
import numpy as np

from ..errors import VideoSpritesError
from .keying import noise_level

__all__ = ["BackgroundMosaic"]

#: rows of the mosaic whose median is taken at once (bounds the float copy of the stack)
_BLOCK_ROWS = 64


class BackgroundMosaic:
    """Median background of registered frames, in the first frame's picture coordinates extended.

    Parameters
    ----------
    samples : sequence of (frame, mask, offset)
        ``frame`` (H, W, 3 or 4) uint8 BGR(A); ``mask`` (H, W) bool, True on
        the subjects (left out of the median); ``offset`` (dx, dy), where a
        background point seen at ``p`` in the first frame is seen at
        ``p + offset`` in this one (as :class:`~core.extraction.camera.FrameRegistrar`
        gives it). All frames the same size.

    Attributes
    ----------
    image : ndarray (Hm, Wm, 3) float32
        The median background (0 where no sample saw the floor).
    seen : ndarray (Hm, Wm) bool
        Where at least one sample saw the floor.
    origin : ndarray (2,)
        Mosaic coordinates of the first frame's pixel (0, 0).
    noise : float
        Noise level of the frames around it (grey levels), as
        :func:`~core.extraction.keying.noise_level` measures it.
    """

    def __init__(self, samples):
        samples = list(samples)
        if not samples:
            raise VideoSpritesError("background mosaic: no frames to build it from")
        h, w = samples[0][0].shape[:2]
        offs = np.array([np.asarray(o, float).reshape(2) for _, _, o in samples])
        if not np.all(np.isfinite(offs)):
            raise VideoSpritesError("background mosaic: an offset is not finite")
        # a point at mosaic q is seen at q - origin + offset in a frame
        self.origin = offs.max(axis=0) + 1.0
        span = np.ceil(offs.max(axis=0) - offs.min(axis=0)).astype(int) + 2
        self.size = (w + int(span[0]), h + int(span[1]))
        self.frame_shape = (h, w)
        W, H = self.size
        stack = np.empty((len(samples), H, W, 3), np.uint8)
        seen = np.empty((len(samples), H, W), bool)
        for i, (frame, mask, off) in enumerate(samples):
            if frame.shape[:2] != (h, w):
                raise VideoSpritesError("background mosaic: frames differ in size")
            M = self._to_mosaic(off)
            stack[i] = cv2.warpAffine(np.ascontiguousarray(frame[..., :3]), M, (W, H), flags=cv2.INTER_CUBIC)
            floor = np.ones((h, w), np.float32) if mask is None else (~np.asarray(mask, bool)).astype(np.float32)
            # the frame's outermost pixels blend with the border in the warp
            floor[[0, -1], :] = 0.0
            floor[:, [0, -1]] = 0.0
            seen[i] = cv2.warpAffine(floor, M, (W, H), flags=cv2.INTER_LINEAR) > 0.999
        self.image = np.zeros((H, W, 3), np.float32)
        for r0 in range(0, H, _BLOCK_ROWS):
            block = stack[:, r0:r0 + _BLOCK_ROWS].astype(np.float32)
            block[~seen[:, r0:r0 + _BLOCK_ROWS]] = np.nan
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: never seen
                med = np.nanmedian(block, axis=0)
            self.image[r0:r0 + _BLOCK_ROWS] = np.nan_to_num(med, nan=0.0)
        self.seen = seen.any(axis=0)
        devs = []
        for i in np.linspace(0, len(samples) - 1, min(10, len(samples))).round().astype(int):
            floor = seen[i] & self.seen
            devs.append(np.abs(stack[i].astype(np.float32) - self.image)[floor].max(axis=-1))
        self.noise = noise_level(np.concatenate(devs))

    def _to_mosaic(self, offset):
        dx, dy = self.origin - np.asarray(offset, float).reshape(2)
        return np.float32([[1, 0, dx], [0, 1, dy]])

    def coverage(self):
        """Fraction of the mosaic where the floor was seen."""
        return float(self.seen.mean())

    def background(self, offset, fallback=None):
        """The background as the frame at ``offset`` sees it, float32 BGR (H, W, 3).

        Parameters
        ----------
        offset : (float, float)
            The frame's registered offset.
        fallback : callable, optional
            Returns a full-size float32 background for the pixels no sample
            saw (under a subject in every sample); without it they are 0.
        """
        h, w = self.frame_shape
        M = cv2.invertAffineTransform(self._to_mosaic(offset))
        bg = cv2.warpAffine(self.image, M, (w, h), flags=cv2.INTER_CUBIC)
        cover = cv2.warpAffine(self.seen.astype(np.float32), M, (w, h), flags=cv2.INTER_LINEAR) > 0.999
        if fallback is not None and not cover.all():
            bg[~cover] = fallback()[~cover]
        return bg
