"""A camera calibrated to the ground plane (paper Section 2.1).

World coordinates are metres with the ground plane at ``z = 0`` and ``z`` up.
The camera follows OpenCV's convention (x right, y down, z forward): a world
point ``X`` maps to ``x_cam = R @ X + t`` and then through ``K`` and the
distortion coefficients to pixels.

Two models:

* ``pinhole``: intrinsics ``K``, distortion ``dist``, pose ``R``, ``t``.
* ``topdown``: no calibration; the image is a map of the ground with one scale
  (``metres_per_pixel``), image x along world x and image y along world -y.

The JSON form (written by :meth:`Camera.to_json`, read by :func:`load_camera`)::

    {"format": "video-sprites-camera", "version": 1, "model": "pinhole",
     "image_size": [w, h], "K": [[...], [...], [...]], "dist": [k1, k2, p1, p2, k3],
     "R": [[...], [...], [...]], "t": [tx, ty, tz]}
    {"format": "video-sprites-camera", "version": 1, "model": "topdown",
     "image_size": [w, h], "metres_per_pixel": 0.002}
"""

import json

import cv2
import numpy as np

from .atomic import atomic_write_json
from .errors import VideoSpritesError

__all__ = ["Camera", "load_camera", "look_at"]

CAMERA_FORMAT = "video-sprites-camera"


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """Rotation ``R`` and translation ``t`` of a camera at ``eye`` looking at ``target``.

    Returns OpenCV-convention extrinsics (world to camera).
    """
    eye = np.asarray(eye, float)
    fwd = np.asarray(target, float) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(up, float))
    if np.linalg.norm(right) < 1e-9:  # looking straight down: pick world x as image right
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd])
    return R, -R @ eye


class Camera:
    """A ground-calibrated camera.

    Parameters
    ----------
    image_size : (int, int)
        Width and height in pixels.
    K, dist, R, t : array_like, optional
        Pinhole intrinsics, distortion, and world-to-camera pose.
    metres_per_pixel : float, optional
        Scale of a ``topdown`` camera (give this instead of K, R, t).
    """

    def __init__(self, image_size, K=None, dist=None, R=None, t=None, metres_per_pixel=None):
        self.image_size = (int(image_size[0]), int(image_size[1]))
        if metres_per_pixel is not None:
            self.model = "topdown"
            self.metres_per_pixel = float(metres_per_pixel)
            if not self.metres_per_pixel > 0:
                raise VideoSpritesError("camera: metres_per_pixel must be positive")
            return
        self.model = "pinhole"
        self.K = np.asarray(K, float).reshape(3, 3)
        self.dist = np.zeros(5) if dist is None else np.asarray(dist, float).ravel()
        self.R = np.asarray(R, float).reshape(3, 3)
        self.t = np.asarray(t, float).reshape(3)

    # -- geometry ---------------------------------------------------------
    @property
    def centre(self):
        """Camera centre in world coordinates (pinhole only)."""
        return -self.R.T @ self.t

    def project(self, points):
        """Project world points ``(..., 3)`` to pixels ``(..., 2)``."""
        pts = np.asarray(points, float)
        shape = pts.shape[:-1]
        pts = pts.reshape(-1, 3)
        if self.model == "topdown":
            uv = np.stack([pts[:, 0] / self.metres_per_pixel, -pts[:, 1] / self.metres_per_pixel], axis=1)
            uv += np.array(self.image_size, float) / 2
        else:
            rvec, _ = cv2.Rodrigues(self.R)
            uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, self.t, self.K, self.dist)
        return uv.reshape(shape + (2,))

    def depth(self, points):
        """Distance along the optical axis of world points ``(..., 3)`` (pinhole only)."""
        pts = np.asarray(points, float)
        return pts @ self.R[2] + self.t[2]

    def pixel_rays(self, uv):
        """Unit ray directions in world coordinates through pixels ``(..., 2)``."""
        uv = np.asarray(uv, float)
        shape = uv.shape[:-1]
        norm = cv2.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.dist).reshape(-1, 2)
        d_cam = np.concatenate([norm, np.ones((len(norm), 1))], axis=1)
        d = d_cam @ self.R  # R.T @ d for each row
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d.reshape(shape + (3,))

    def pixel_to_ground(self, uv):
        """Intersect rays through pixels ``(..., 2)`` with the ground; returns ``(..., 2)`` metres.

        Raises
        ------
        VideoSpritesError
            If a ray does not hit the ground in front of the camera (a pixel at
            or above the horizon).
        """
        uv = np.asarray(uv, float)
        if self.model == "topdown":
            c = uv - np.array(self.image_size, float) / 2
            return np.stack([c[..., 0], -c[..., 1]], axis=-1) * self.metres_per_pixel
        d = self.pixel_rays(uv)
        o = self.centre
        dz = d[..., 2]
        if np.any(dz >= -1e-9):
            raise VideoSpritesError("camera: a sprite's lowest point lies on or above the horizon; "
                                    "the camera does not look down at the ground there")
        s = -o[2] / dz
        return (o[:2] + s[..., None] * d[..., :2])

    def right_on_ground(self, ground_xy):
        """Unit ground vectors ``(..., 2)`` along a billboard's horizontal at ``ground_xy``.

        A billboard at a ground point faces the camera; its horizontal axis is
        perpendicular to the ground direction from the camera to the point.
        Mirroring a sprite horizontally reflects its motion across the line
        perpendicular to this vector.
        """
        g = np.asarray(ground_xy, float)
        if self.model == "topdown":
            return np.broadcast_to(np.array([1.0, 0.0]), g.shape).copy()
        view = g - self.centre[:2]
        right = np.stack([view[..., 1], -view[..., 0]], axis=-1)
        return right / np.linalg.norm(right, axis=-1, keepdims=True)

    def metres_per_pixel_at(self, ground_xy):
        """Size in metres of one pixel on a camera-facing billboard standing at ``ground_xy``."""
        g = np.asarray(ground_xy, float)
        if self.model == "topdown":
            return np.full(g.shape[:-1], self.metres_per_pixel)
        p = np.concatenate([g, np.zeros(g.shape[:-1] + (1,))], axis=-1)
        return self.depth(p) / self.K[0, 0]

    # -- serialisation ----------------------------------------------------
    def to_json(self):
        """Plain dict in the camera JSON format."""
        out = {"format": CAMERA_FORMAT, "version": 1, "model": self.model, "image_size": list(self.image_size)}
        if self.model == "topdown":
            out["metres_per_pixel"] = self.metres_per_pixel
        else:
            out.update(K=self.K.tolist(), dist=self.dist.tolist(), R=self.R.tolist(), t=self.t.tolist())
        return out

    def save(self, path):
        """Write the camera JSON atomically."""
        atomic_write_json(path, self.to_json())

    @classmethod
    def from_json(cls, d, source="camera"):
        """Build a camera from its JSON dict; ``source`` names it in errors."""
        try:
            if d.get("format") != CAMERA_FORMAT:
                raise ValueError(f"not a {CAMERA_FORMAT} file")
            if d.get("version") != 1:
                raise ValueError(f"version {d.get('version')} is not supported")
            size = d["image_size"]
            if d.get("model", "pinhole") == "topdown":
                return cls(size, metres_per_pixel=d["metres_per_pixel"])
            cam = cls(size, K=d["K"], dist=d.get("dist"), R=d["R"], t=d["t"])
        except VideoSpritesError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise VideoSpritesError(f"{source}: invalid camera: {err}") from None
        if not np.allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-5):
            raise VideoSpritesError(f"{source}: invalid camera: R is not a rotation")
        if cam.centre[2] <= 0:
            raise VideoSpritesError(f"{source}: invalid camera: it is below the ground plane")
        return cam


def load_camera(path):
    """Read a camera JSON file, with a clear error naming ``path`` if it is bad."""
    try:
        with open(path, encoding="utf-8") as fh:
            d = json.load(fh)
    except FileNotFoundError:
        raise VideoSpritesError(f"{path}: camera file not found") from None
    except (OSError, ValueError) as err:
        raise VideoSpritesError(f"{path}: camera file does not parse: {err}") from None
    if not isinstance(d, dict):
        raise VideoSpritesError(f"{path}: camera file does not parse: not a JSON object")
    return Camera.from_json(d, source=str(path))
