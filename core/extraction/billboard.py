"""Perspective correction (paper Section 2.1): sprites onto ground-standing billboards.

The subject is taken to be a plane standing vertically on the ground, facing
the camera. Its ground position is where the ray through its lowest point
meets the ground (for a top-down camera, simply its centroid). The image is
resampled onto that plane at a fixed metric raster, so a sprite's size in the
library no longer depends on how far from the camera it was filmed.

Raster layout: ``width x height`` pixels of ``metres_per_pixel``; the ground
point sits at column ``width / 2``, row ``ground_row``. Rows below the ground
row show the ground in front of the subject (where its contact shadow falls).
For top-down footage the "billboard" is the ground itself, centred on the
centroid (``ground_row = height / 2``).
"""

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Raster", "ground_point", "lowest_point", "billboard_homography", "warp_to_billboard"]


@dataclass(frozen=True)
class Raster:
    """The fixed metric raster of a library's sprites."""

    width: int
    height: int
    metres_per_pixel: float
    ground_row: int

    def as_dict(self):
        return {"width": self.width, "height": self.height, "metres_per_pixel": self.metres_per_pixel,
                "ground_row": self.ground_row}


def ground_point(camera, mask, origin, centroid):
    """The pixel whose ray meets the ground at the subject, and that ground point.

    Parameters
    ----------
    camera : core.extraction.camera.Camera
    mask : ndarray (h, w) uint8
        The subject's filled component (nonzero inside), in a window of the frame.
    origin : (int, int)
        Frame coordinates of the window's top-left pixel.
    centroid : (float, float)
        Subject centroid in frame pixels.

    Returns
    -------
    uv : ndarray (2,)
        The pixel: the lowest point of the silhouette (:func:`lowest_point`),
        or its centroid for a top-down camera.
    ground : ndarray (2,)
        Ground position in metres.
    """
    if camera.model == "topdown":
        uv = np.asarray(centroid, float)
    else:
        uv = lowest_point(mask, origin)
    return uv, camera.pixel_to_ground(uv)


def lowest_point(mask, origin, band=0.15):
    """The bottom edge of a silhouette, at the centre of its lowest part.

    The row is the bottom edge of the lowest pixel row. The column is the mean
    column of the silhouette's bottom ``band`` (a fraction of its height): the
    feet, on average, rather than the single lowest foot or the centroid (which
    drifts sideways off-centre, where the image's verticals lean).
    """
    rows = np.nonzero(mask.any(axis=1))[0]
    top, bottom = rows.min(), rows.max()
    start = int(bottom - max(band * (bottom - top + 1), 1) + 1)
    ys, xs = np.nonzero(mask[start:bottom + 1])
    return np.array([origin[0] + xs.mean(), origin[1] + bottom + 0.5])


def billboard_homography(camera, ground, raster):
    """3x3 homography from raster pixels to frame pixels for a billboard at ``ground``."""
    W, H, mpp, gr = raster.width, raster.height, raster.metres_per_pixel, raster.ground_row
    dst = np.array([[0, 0], [W - 1, 0], [W - 1, H - 1], [0, H - 1]], np.float64)
    if camera.model == "topdown":
        s = mpp / camera.metres_per_pixel
        c = camera.project(np.array([ground[0], ground[1], 0.0]))
        src = c + (dst + 0.5 - np.array([W / 2.0, gr])) * s
        return cv2.getPerspectiveTransform(dst.astype(np.float32), src.astype(np.float32))
    g = np.array([ground[0], ground[1], 0.0])
    right = np.append(camera.right_on_ground(g[:2]), 0.0)
    up = np.array([0.0, 0.0, 1.0])
    world = (g + ((dst[:, :1] + 0.5 - W / 2.0) * mpp) * right + ((gr - dst[:, 1:] - 0.5) * mpp) * up)
    src = camera.project(world)
    return cv2.getPerspectiveTransform(dst.astype(np.float32), src.astype(np.float32))


def warp_to_billboard(camera, ground, raster, window, origin, border=0):
    """Resample a window of the frame onto the billboard raster.

    Parameters
    ----------
    camera : core.extraction.camera.Camera
    ground : (float, float)
        Ground position, metres.
    raster : Raster
    window : ndarray (h, w, C) uint8 or float32
        Part of the frame (C up to 4).
    origin : (int, int)
        Frame coordinates of the window's top-left pixel.

    Returns
    -------
    ndarray (raster.height, raster.width, C)
    """
    Hm = billboard_homography(camera, ground, raster)
    shift = np.array([[1, 0, -origin[0]], [0, 1, -origin[1]], [0, 0, 1]], np.float64)
    Hm = shift @ Hm
    if camera.model == "pinhole" and np.any(camera.dist != 0):
        # Lens distortion: the plane-to-image map is no longer a homography.
        ys, xs = np.mgrid[0:raster.height, 0:raster.width].astype(np.float64)
        W, mpp, gr = raster.width, raster.metres_per_pixel, raster.ground_row
        g = np.array([ground[0], ground[1], 0.0])
        right = np.append(camera.right_on_ground(g[:2]), 0.0)
        world = (g + ((xs + 0.5 - W / 2.0) * mpp)[..., None] * right
                 + ((gr - ys - 0.5) * mpp)[..., None] * np.array([0.0, 0.0, 1.0]))
        uv = camera.project(world).astype(np.float32) - np.asarray(origin, np.float32)
        return cv2.remap(window, uv[..., 0], uv[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                         borderValue=border)
    return cv2.warpPerspective(window, Hm, (raster.width, raster.height),
                               flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=border)
