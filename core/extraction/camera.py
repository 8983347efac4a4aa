"""A camera calibrated to the ground plane (paper Section 2.1).

World coordinates are metres with the ground plane at ``z = 0`` and ``z`` up.
The camera follows OpenCV's convention (x right, y down, z forward): a world
point ``X`` maps to ``x_cam = R @ X + t`` and then through ``K`` and the
distortion coefficients to pixels.

Three models:

* ``pinhole``: intrinsics ``K``, distortion ``dist``, pose ``R``, ``t``.
* ``topdown``: no calibration; the image is a map of the ground with one scale
  (``metres_per_pixel``), image x along world x and image y along world -y.
  World ``(0, 0)`` is at pixel ``origin`` (default: the image centre).
* ``side``: no calibration; a level camera looking across a floor, far enough
  away that one scale holds (``metres_per_pixel``). Image x is world x, image
  up is world z, and the floor is the pixel row ``origin[1]``: every ground
  point lies on ``y = 0`` (motion across the picture only).
* ``oblique``: no calibration; an elevated, tilted camera whose scale is not
  known (it changes with the distance). The ground is the picture of the
  floor at one scale, like ``topdown`` (image x along world x, image y along
  world -y; a subject's ground point is its lowest point, as for ``side``),
  and heights go up the picture at that scale: world ``(x, y, z)`` is the
  pixel ``origin + (x, -(y + z)) / metres_per_pixel``. So a billboard stands
  where the subject's feet are in the picture and is the subject's picture,
  at a size and speed that are the picture's, not the world's.

For a camera that moves (:class:`FrameRegistrar`), ``origin`` is where the
world origin is in the first frame; :meth:`Camera.shifted` gives the camera of
a later frame whose content moved by an offset.

The JSON form (written by :meth:`Camera.to_json`, read by :func:`load_camera`)::

    {"format": "video-sprites-camera", "version": 1, "model": "pinhole",
     "image_size": [w, h], "K": [[...], [...], [...]], "dist": [k1, k2, p1, p2, k3],
     "R": [[...], [...], [...]], "t": [tx, ty, tz]}
    {"format": "video-sprites-camera", "version": 1, "model": "topdown",
     "image_size": [w, h], "metres_per_pixel": 0.002}
    {"format": "video-sprites-camera", "version": 1, "model": "side",
     "image_size": [w, h], "metres_per_pixel": 0.003, "origin": [u0, v0]}

(``origin`` is optional for ``topdown`` and ``oblique``, whose JSON is the
top-down one with ``"model": "oblique"``.)
"""


import cv2
import numpy as np

from ..errors import VideoSpritesError
from ..io.atomic import atomic_write_json
from ..io.json_files import read_json

__all__ = ["Camera", "FrameRegistrar", "load_camera", "look_at", "UNCALIBRATED"]

CAMERA_FORMAT = "video-sprites-camera"
#: the models that need no calibration: one scale, no perspective
UNCALIBRATED = ("topdown", "side", "oblique")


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
        Scale of an uncalibrated camera (give this instead of K, R, t).
    model : {"topdown", "side", "oblique"}, optional
        Which uncalibrated model (with ``metres_per_pixel``; default topdown).
    origin : (float, float), optional
        Pixel of the world origin (uncalibrated models): the image centre by
        default; for ``side`` its row is the floor (default: the bottom row).
    """

    def __init__(self, image_size, K=None, dist=None, R=None, t=None, metres_per_pixel=None, model=None,
                 origin=None):
        self.image_size = (int(image_size[0]), int(image_size[1]))
        if metres_per_pixel is not None:
            self.model = model or "topdown"
            if self.model not in UNCALIBRATED:
                raise VideoSpritesError(f"camera: unknown uncalibrated model {self.model!r}; "
                                        f"choose {' or '.join(UNCALIBRATED)}")
            self.metres_per_pixel = float(metres_per_pixel)
            if not (self.metres_per_pixel > 0 and np.isfinite(self.metres_per_pixel)):
                raise VideoSpritesError("camera: metres_per_pixel must be positive")
            if origin is None:
                origin = (self.image_size[0] / 2, float(self.image_size[1]) if self.model == "side"
                          else self.image_size[1] / 2)
            self.origin = np.asarray(origin, float).reshape(2)
            if not np.all(np.isfinite(self.origin)):
                raise VideoSpritesError("camera: origin must be two finite pixel coordinates")
            return
        if model not in (None, "pinhole"):
            raise VideoSpritesError(f"camera: model {model!r} needs metres_per_pixel")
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
            uv += self.origin
        elif self.model == "side":
            uv = np.stack([pts[:, 0] / self.metres_per_pixel, -pts[:, 2] / self.metres_per_pixel], axis=1)
            uv += self.origin
        elif self.model == "oblique":
            uv = np.stack([pts[:, 0], -(pts[:, 1] + pts[:, 2])], axis=1) / self.metres_per_pixel
            uv += self.origin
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
        if self.model in ("topdown", "oblique"):
            c = uv - self.origin
            return np.stack([c[..., 0], -c[..., 1]], axis=-1) * self.metres_per_pixel
        if self.model == "side":
            c = uv - self.origin
            return np.stack([c[..., 0], np.zeros_like(c[..., 0])], axis=-1) * self.metres_per_pixel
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
        if self.model in UNCALIBRATED:
            return np.broadcast_to(np.array([1.0, 0.0]), g.shape).copy()
        view = g - self.centre[:2]
        right = np.stack([view[..., 1], -view[..., 0]], axis=-1)
        return right / np.linalg.norm(right, axis=-1, keepdims=True)

    def metres_per_pixel_at(self, ground_xy):
        """Size in metres of one pixel on a camera-facing billboard standing at ``ground_xy``."""
        g = np.asarray(ground_xy, float)
        if self.model in UNCALIBRATED:
            return np.full(g.shape[:-1], self.metres_per_pixel)
        p = np.concatenate([g, np.zeros(g.shape[:-1] + (1,))], axis=-1)
        return self.depth(p) / self.K[0, 0]

    def shifted(self, offset):
        """The camera of a frame whose content moved by ``offset`` pixels from the first frame's.

        ``offset`` is a point's position in this frame minus its position in
        the first frame (what :class:`FrameRegistrar` measures). Only the
        uncalibrated models can be shifted.
        """
        if self.model not in UNCALIBRATED:
            raise VideoSpritesError("camera: a calibrated camera is fixed to the floor; it cannot follow a "
                                    "camera that moves")
        return Camera(self.image_size, metres_per_pixel=self.metres_per_pixel, model=self.model,
                      origin=self.origin + np.asarray(offset, float).reshape(2))

    # -- serialisation ----------------------------------------------------
    def to_json(self):
        """Plain dict in the camera JSON format."""
        out = {"format": CAMERA_FORMAT, "version": 1, "model": self.model, "image_size": list(self.image_size)}
        if self.model in UNCALIBRATED:
            out["metres_per_pixel"] = self.metres_per_pixel
            if self.model == "side" or not np.allclose(self.origin, np.array(self.image_size, float) / 2):
                out["origin"] = [float(v) for v in self.origin]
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
            if d.get("model", "pinhole") in UNCALIBRATED:
                return cls(size, metres_per_pixel=d["metres_per_pixel"], model=d["model"], origin=d.get("origin"))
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
    return Camera.from_json(read_json(path, "camera file"), source=str(path))


_EDGE = 18  # pixels: three times the high-pass filter's sigma


class FrameRegistrar:
    """Follow a camera that moves by registering every frame to the background.

    The camera is taken to translate in the image (a pan, a tilt, a crop that
    follows the subject). Each frame is compared with a key frame: the
    subjects are masked out, the rest is high-passed (the background's
    texture) and ``cv2.phaseCorrelate`` gives the shift, which
    ``cv2.findTransformECC`` (translation, with the subjects masked) refines
    to a fraction of a pixel. When the shift from the key frame grows past a
    quarter of the picture, or the match with it weakens (correlation below
    0.5), the current frame becomes the key frame, so errors add up once per
    key frame, not once per frame.

    Parameters
    ----------
    source : str
        Names the footage in errors.
    downscale : int
        Frames are registered at this fraction of their size (offsets are
        returned in full-size pixels).
    min_correlation : float
        Lowest ECC correlation coefficient (after alignment, on the
        background's texture) accepted as a registration. Measured: about
        0.24 at the lowest on the fly clip's faint mesh floor; below 0.08 on
        a flat screen with sensor noise (where ECC often does not converge).

    Attributes
    ----------
    offsets : dict
        Frame index -> offset (a background point's position in that frame
        minus its position in the first frame registered), full-size pixels.
    correlations : list of float
        ECC correlation of each registration (the first frame has none).
    """

    def __init__(self, source="footage", downscale=1, min_correlation=0.2):
        if int(downscale) < 1:
            raise VideoSpritesError("registration: downscale must be at least 1")
        if not 0.0 < min_correlation < 1.0:
            raise VideoSpritesError("registration: min_correlation must be between 0 and 1")
        self.source = str(source)
        self.downscale = int(downscale)
        self.min_correlation = float(min_correlation)
        self.offsets = {}
        self.correlations = []
        self.key_frames = 0
        self._key = None  # (texture, valid mask, offset) of the key frame
        self._last = None  # offset of the previous frame relative to the key frame (small px)
        self._prev = None  # (texture, valid mask, offset) of the previous frame
        self._velocity = None  # the last frame's step (small px)
        self._window = None

    def _texture(self, frame, subject_mask):
        bgr = frame[..., :3]
        grey = cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2GRAY)
        h, w = grey.shape
        s = self.downscale
        small = cv2.resize(grey, (max(w // s, 8), max(h // s, 8)), interpolation=cv2.INTER_AREA).astype(np.float32)
        hp = small - cv2.GaussianBlur(small, (0, 0), 6.0)
        hp = cv2.GaussianBlur(hp, (0, 0), 1.2)
        valid = np.ones(small.shape, np.uint8)
        # near the edges the filters see a reflected picture, which does not move with the
        # background: it would pull every shift toward zero
        b = min(_EDGE, small.shape[0] // 4, small.shape[1] // 4)
        for band in (np.s_[:b], np.s_[-b:]):
            hp[band] = 0.0
            hp[:, band] = 0.0
            valid[band] = 0
            valid[:, band] = 0
        if subject_mask is not None and np.any(subject_mask):
            m = cv2.resize(np.asarray(subject_mask, np.uint8) * 255, (small.shape[1], small.shape[0]),
                           interpolation=cv2.INTER_AREA) > 0
            m = cv2.dilate(m.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
            valid[m] = 0
            hp[m] = 0.0
        return hp, valid

    def update(self, frame, index, subject_mask=None):
        """Register one frame; returns its offset ``(dx, dy)`` in full-size pixels.

        Parameters
        ----------
        frame : ndarray (H, W, 3 or 4) uint8
            BGR(A) frame, in clip order.
        index : int
            Its frame number (named in errors).
        subject_mask : ndarray (H, W) bool, optional
            Pixels of the subjects (and anything else that moves on its own),
            left out of the registration.

        Raises
        ------
        VideoSpritesError
            When the background has too little texture for the frame to be
            registered (naming the footage and the frame).
        """
        hp, valid = self._texture(frame, subject_mask)
        if self._key is None:
            self._key = (hp, valid, np.zeros(2))
            self._prev = self._key
            self._last = np.zeros(2)
            self._window = cv2.createHanningWindow((hp.shape[1], hp.shape[0]), cv2.CV_32F)
            self.key_frames = 1
            self.offsets[int(index)] = np.zeros(2)
            return np.zeros(2)
        key_hp, key_valid, key_off = self._key
        rel, rho = self._register(key_hp, key_valid, hp, valid, self._last, self._velocity)
        if rho < self.min_correlation and self._prev is not None and self._prev[2] is not key_off:
            # the key frame no longer matches: register to the previous frame, which becomes the key
            prev_hp, prev_valid, prev_off = self._prev
            step, rho2 = self._register(prev_hp, prev_valid, hp, valid, np.zeros(2), self._velocity)
            if rho2 > rho:
                key_off = prev_off
                rel, rho = step, rho2
                self._key = self._prev
                self.key_frames += 1
        if rho < self.min_correlation:
            raise VideoSpritesError(
                f"{self.source}: frame {index}: the camera moves but the background has too little texture "
                f"to follow it (correlation {rho:.2f} after alignment, {self.min_correlation:.2f} needed); "
                "the camera's motion cannot be told from the subject's, so nothing was written. Film "
                "against a textured background (or with tracking marks), keep the camera still, or pass "
                "--register off to keep positions in the picture's frame", path=self.source)
        self.correlations.append(float(rho))
        self._last = rel
        off = key_off + rel * self.downscale
        self._velocity = (off - self._prev[2]) / self.downscale
        self.offsets[int(index)] = off
        self._prev = (hp, valid, off)
        if rho < 0.5 or np.max(np.abs(rel) / np.array(hp.shape[::-1], float)) > 0.25:
            self._key = (hp, valid, off)
            self._last = np.zeros(2)
            self.key_frames += 1
        return off.copy()

    def pair_shift(self, frame_a, frame_b, mask_a=None, mask_b=None):
        """Registered shift from ``frame_a`` to ``frame_b`` and how much better it explains ``frame_b``.

        Returns ``(shift, ratio)``: ``shift`` in full-size pixels (None when
        the pair cannot be registered), ``ratio`` the mean absolute texture
        difference after shifting over that without shifting (below 1 when
        the background really moved; about 1 or more for a still camera,
        whatever the registration said). Does not change the registrar.
        """
        a, va = self._texture(frame_a, mask_a)
        b, vb = self._texture(frame_b, mask_b)
        self._window = self._window if self._window is not None and self._window.shape == a.shape else \
            cv2.createHanningWindow((a.shape[1], a.shape[0]), cv2.CV_32F)
        rel, rho = self._register(a, va, b, vb, np.zeros(2))
        if rho < self.min_correlation:
            return None, 1.0
        both = (va > 0) & (vb > 0)
        moved = cv2.warpAffine(a, np.float32([[1, 0, rel[0]], [0, 1, rel[1]]]), (a.shape[1], a.shape[0]))
        inside = cv2.warpAffine(np.ones_like(a), np.float32([[1, 0, rel[0]], [0, 1, rel[1]]]),
                                (a.shape[1], a.shape[0])) > 0.99
        keep = both & inside
        if keep.sum() < 100:
            return None, 1.0
        r0 = float(np.mean(np.abs(b - a)[keep]))
        r1 = float(np.mean(np.abs(b - moved)[keep]))
        return rel * self.downscale, r1 / max(r0, 1e-9)

    def _register(self, key_hp, key_valid, hp, valid, last, velocity=None):
        """Shift of ``hp``'s content relative to ``key_hp`` (small pixels) and the correlation there.

        ECC starts from the shift predicted by the last frame's step; where
        that match is weak or the phase correlation's shift disagrees with
        it, also from the phase correlation's shift and the previous frame's.
        A texture that repeats (a mesh floor) can match about as well one
        period away: of the results within 0.05 of the best correlation, the
        one nearest the predicted shift is taken (a camera does not jump a
        period in a frame).
        """
        # copies: at sizes the DFT likes (320 x 240, say) OpenCV 4.11 applies the window to its
        # inputs in place, and the key frame faded a little more with every frame registered to it
        (dx, dy), _ = cv2.phaseCorrelate(key_hp.copy(), hp.copy(), self._window)
        pred = last + (velocity if velocity is not None else 0.0)
        phase = np.array([dx, dy])
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 60, 1e-4)
        found = []

        def ecc(g):
            warp = np.array([[1, 0, g[0]], [0, 1, g[1]]], np.float32)
            try:
                rho, warp = cv2.findTransformECC(key_hp, hp, warp, cv2.MOTION_TRANSLATION, crit, valid, 3)
            except cv2.error:
                return
            found.append((np.array([warp[0, 2], warp[1, 2]], float), float(rho)))

        ecc(pred)
        # the other starts only where the phase correlation disagrees, or the prediction failed
        if not found or found[0][1] < 0.5 or np.hypot(*(found[0][0] - phase)) > 1.5:
            for g in (phase, last):
                if all(np.hypot(*(g - h)) > 0.5 for h in (pred, phase) if h is not g):
                    ecc(g)
        if not found:
            return last.copy(), -1.0
        top = max(r for _, r in found)
        near = [f for f in found if f[1] >= top - 0.05]
        shift, _ = min(near, key=lambda f: np.hypot(*(f[0] - pred)))
        return shift, self._overlap_correlation(key_hp, key_valid, hp, valid, shift)

    @staticmethod
    def _overlap_correlation(key_hp, key_valid, hp, valid, shift):
        """Normalised correlation of the two textures where both see the background, after the shift.

        ECC's own coefficient also counts the key frame's masked and
        out-of-view parts, so it falls as the overlap shrinks although the
        match is as good: measured 0.99 down to 0.5 over a 24 px pan on
        a textured floor whose true overlap kept 0.99. Taken for the key-frame
        decision, it made a new key frame every 15 frames, and each key adds
        its error to every later frame.
        """
        h, w = hp.shape
        warp = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
        moved = cv2.warpAffine(hp, warp, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        seen = cv2.warpAffine(valid.astype(np.float32), warp, (w, h),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP) > 0.999
        both = seen & (key_valid > 0)
        if both.sum() < 100:
            return -1.0
        a = key_hp[both] - key_hp[both].mean()
        b = moved[both] - moved[both].mean()
        return float(np.dot(a, b) / max(np.sqrt(np.dot(a, a) * np.dot(b, b)), 1e-12))
