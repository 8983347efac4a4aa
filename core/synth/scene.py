"""Camera, backgrounds and rasterisation for :mod:`core.synth.clip`.

Everything the creature is drawn with is a convex polygon filled by OpenCV
with ``LINE_AA`` into a small premultiplied BGRA layer that covers only the
creature's bounding box, so the cost per frame hardly depends on the image
size. Ellipsoids are projected exactly (their outline is the conic ``C* = P Q*
P^T`` of the dual quadric), legs are tapered capsules. OpenCV's anti-aliased
fill grows shapes by about 0.6 px, so outlines are inset by :data:`AA_INSET`
to keep the alpha's area equal to the true projected area.
"""

import math

import cv2
import numpy as np

from ..extraction.camera import Camera, look_at
from .creature import LEG_FAR, LEG_NEAR, LEG_RADII, PART_COLOURS, PART_HIGHLIGHT, PART_NAMES

__all__ = ["synth_camera", "projection_matrix", "green_background", "plate_background",
           "NoiseBank", "CreatureRasteriser", "EYE", "TARGET", "HFOV_DEG"]

#: camera centre and look-at point in world metres (ground z = 0): 2.3 m up,
#: looking down at about 34 degrees
EYE = (0.0, -2.6, 2.3)
TARGET = (0.0, 0.8, 0.0)
HFOV_DEG = 55.0
AA_INSET = 0.6  # px, measured: area of LINE_AA fills of inset ellipses matches pi*a*b
SHIFT = 4  # fractional bits for OpenCV drawing
_ELLIPSE_VERTS = 48
_CIRCLE = np.stack([np.cos(np.linspace(0, 2 * np.pi, _ELLIPSE_VERTS, endpoint=False)),
                    np.sin(np.linspace(0, 2 * np.pi, _ELLIPSE_VERTS, endpoint=False))], axis=1)
_CAP = _CIRCLE[::3]  # 16 points per capsule end


def synth_camera(size):
    """The fixed synthetic camera for an image ``size`` ``(W, H)``.

    The focal length scales with the width, so every size sees the same scene.
    """
    w, h = int(size[0]), int(size[1])
    f = (w / 2) / math.tan(math.radians(HFOV_DEG) / 2)
    K = [[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]]
    R, t = look_at(EYE, TARGET)
    return Camera((w, h), K=K, dist=np.zeros(5), R=R, t=t)


def projection_matrix(camera):
    """``3 x 4`` matrix ``K [R | t]`` of an undistorted pinhole camera."""
    return camera.K @ np.concatenate([camera.R, camera.t[:, None]], axis=1)


def _vignette(w, h):
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((x - (w - 1) / 2) / (w / 2)) ** 2 + ((y - (h - 1) / 2) / (h / 2)) ** 2
    return 1.0 - 0.11 * r2  # 0.78 in the corners


def _low_frequency(rng, w, h, cells, amplitude):
    grid = rng.standard_normal((cells[1], cells[0], 3)).astype(np.float32)
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC) * amplitude


def green_background(size, rng):
    """Green paper: an even green with slight unevenness and vignetting (BGR uint8)."""
    w, h = size
    base = np.array([58, 158, 66], np.float32)
    uneven = 1.0 + _low_frequency(rng, w, h, (7, 5), 0.025)
    y = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None, None]
    light = 0.95 + 0.05 * y  # lamps above the near half
    img = base * uneven * light * _vignette(w, h)[..., None]
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


def plate_background(camera, rng, supersample=2):
    """A tiled floor seen through ``camera``: the static plate for background subtraction.

    Each (supersampled) pixel's ray is intersected with the ground and the
    floor pattern is evaluated there (grey 0.5 m tiles with grout lines,
    per-tile tone, mottling and stains), then box-filtered down, so there is
    real perspective and no aliasing at the far end.
    """
    w, h = camera.image_size
    ss = supersample
    j, i = np.mgrid[0:h * ss, 0:w * ss].astype(np.float64)
    uv1 = np.stack([(i + 0.5) / ss - 0.5, (j + 0.5) / ss - 0.5, np.ones_like(i)], axis=-1)
    d = uv1 @ np.linalg.inv(camera.K).T @ camera.R  # R.T @ K^-1 @ uv1 per pixel
    c = camera.centre
    dz = d[..., 2]
    valid = dz < -1e-6
    s = np.where(valid, -c[2] / np.where(valid, dz, -1.0), 0.0)
    gx = c[0] + s * d[..., 0]
    gy = c[1] + s * d[..., 1]
    dist = s * np.linalg.norm(d, axis=-1)

    tile = 0.5
    tx, ty = gx / tile, gy / tile
    ix, iy = np.floor(tx).astype(np.int64), np.floor(ty).astype(np.int64)
    fx, fy = tx - ix, ty - iy
    edge = np.minimum(np.minimum(fx, 1 - fx), np.minimum(fy, 1 - fy)) * tile
    tones = rng.normal(0.0, 7.0, (16, 16)).astype(np.float32)
    tone = tones[iy % 16, ix % 16]

    def texture(scale_m, n, blur):
        tex = cv2.GaussianBlur(rng.standard_normal((n, n)).astype(np.float32), (0, 0), blur)
        tex /= tex.std() + 1e-9
        mx = (gx / scale_m % n).astype(np.float32)
        my = (gy / scale_m % n).astype(np.float32)
        return cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)

    mottle = texture(0.01, 256, 1.5)
    stain = texture(0.15, 64, 2.0)
    base = np.array([150, 153, 158], np.float32)
    lum = (tone + 6.0 * mottle + 9.0 * stain)[..., None]
    img = base + lum * np.array([1.0, 1.0, 0.95], np.float32)
    grout = np.clip((0.007 - edge) / 0.003 + 0.5, 0, 1).astype(np.float32)[..., None]
    img = img * (1 - 0.38 * grout)
    fog = (1 - np.exp(-dist / 14.0)).astype(np.float32)[..., None]
    img = img * (1 - fog) + base * 0.92 * fog
    img[~valid] = (118, 124, 130)
    img = cv2.resize(img.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    img *= _vignette(w, h)[..., None] * 0.6 + 0.4
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


class NoiseBank:
    """Sensor noise for every frame from one precomputed field.

    Each frame takes a randomly offset window of a padded Gaussian field, so
    the noise changes from frame to frame at the cost of two saturating adds.
    """

    PAD = 64

    def __init__(self, size, rng, sigma=1.6):
        w, h = size
        n = np.rint(rng.normal(0.0, sigma, (h + self.PAD, w + self.PAD, 3)))
        self.pos = np.clip(n, 0, 255).astype(np.uint8)
        self.neg = np.clip(-n, 0, 255).astype(np.uint8)
        self.size = (w, h)
        self.rng = rng

    def apply(self, frame):
        """Add this frame's noise to ``frame`` in place."""
        w, h = self.size
        ox, oy = (int(v) for v in self.rng.integers(0, self.PAD, size=2))
        cv2.add(frame, self.pos[oy:oy + h, ox:ox + w], dst=frame)
        cv2.subtract(frame, self.neg[oy:oy + h, ox:ox + w], dst=frame)
        return frame


def _inv2(M):
    """Inverse of a stack of 2 x 2 matrices (closed form; np.linalg is slow on tiny stacks)."""
    a, b, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
    det = a * d - b * c
    return np.stack([np.stack([d, -b], -1), np.stack([-c, a], -1)], -2) / det[..., None, None]


def _ellipsoid_outlines(P, centres, axes_cols):
    """Projected outlines of ellipsoids as ``(n, V, 2)`` polygons, inset for LINE_AA.

    ``axes_cols[k]`` holds the semi-axis vectors of ellipsoid ``k`` as columns
    (rotation times diag(semi-axes)). All ellipsoids must lie in front of the
    camera.
    """
    n = len(centres)
    H = np.zeros((n, 4, 4))
    H[:, :3, :3] = axes_cols
    H[:, :3, 3] = centres
    H[:, 3, 3] = 1.0
    G = P @ H  # (n, 3, 4): maps the unit sphere, whose dual quadric is diag(1, 1, 1, -1)
    A, g = G[:, :, :3], G[:, :, 3]
    Cs = A @ A.transpose(0, 2, 1) - g[:, :, None] * g[:, None, :]  # dual conic
    Cs = Cs / Cs[:, 2:3, 2:3]
    x0 = Cs[:, :2, 2]
    S = x0[:, :, None] * x0[:, None, :] - Cs[:, :2, :2]  # ellipse (x-x0)^T S^-1 (x-x0) = 1
    # points x0 + L u for |u| = 1 with L L^T = S (2 x 2 Cholesky)
    l11 = np.sqrt(S[:, 0, 0])
    l21 = S[:, 1, 0] / l11
    l22 = np.sqrt(np.maximum(S[:, 1, 1] - l21 ** 2, 1e-12))
    px = x0[:, None, 0] + l11[:, None] * _CIRCLE[None, :, 0]
    py = x0[:, None, 1] + l21[:, None] * _CIRCLE[None, :, 0] + l22[:, None] * _CIRCLE[None, :, 1]
    pts = np.stack([px, py], axis=-1)
    nrm = (pts - x0[:, None, :]) @ _inv2(S)  # outward normal direction (S symmetric)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    return pts - AA_INSET * nrm


def _capsules(p0, p1, r0, r1):
    """Convex outlines of tapered capsules between image points, inset for LINE_AA.

    ``p0``, ``p1`` are (n, 2), ``r0``, ``r1`` (n,) radii in pixels. Returns a
    list of (k, 2) polygons.
    """
    r0 = np.maximum(r0 - AA_INSET, 0.3)[:, None, None]
    r1 = np.maximum(r1 - AA_INSET, 0.3)[:, None, None]
    pts = np.concatenate([p0[:, None, :] + r0 * _CAP, p1[:, None, :] + r1 * _CAP], axis=1)
    pts = pts.astype(np.float32)
    return [cv2.convexHull(q)[:, 0, :].astype(np.float64) for q in pts]


def _bbox(polys, margin):
    lo = np.min([p.min(axis=0) for p in polys], axis=0)
    hi = np.max([p.max(axis=0) for p in polys], axis=0)
    lo = np.floor(lo).astype(int) - margin
    hi = np.ceil(hi).astype(int) + margin + 1
    return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def _fill(img, poly, origin, colour):
    pts = np.rint((poly - origin) * (1 << SHIFT)).astype(np.int32)
    cv2.fillConvexPoly(img, pts, colour, cv2.LINE_AA, SHIFT)


def _highlight(c):
    return tuple(min(255, int(v * 1.25 + 12)) for v in c)


_HL = np.flatnonzero(PART_HIGHLIGHT)
_HL_COLOURS = [_highlight(PART_COLOURS[k]) for k in _HL]
#: painter's order tweaks (m added to the depth): the neck sits behind the head,
#: the saddle is a patch on the torso's back
_DEPTH_BIAS = np.array([{"neck": 0.05, "saddle": -0.3}.get(n, 0.0) for n in PART_NAMES])
_DISC = _CIRCLE[::2]


class CreatureRasteriser:
    """Draws one pose of the creature and its contact shadow.

    Parameters
    ----------
    camera : Camera
        Undistorted pinhole camera (from :func:`synth_camera`).
    """

    #: shadow opacities before blurring: under the body, under a planted paw
    BODY_SHADOW = 0.34
    PAW_SHADOW = 0.55
    #: shadow blur, metres on the ground
    SHADOW_SIGMA = 0.045

    def __init__(self, camera):
        self.camera = camera
        self.P = projection_matrix(camera)
        self.f = float(camera.K[0, 0])
        self.fwd = camera.R[2]
        self.tz = float(camera.t[2])

    def project(self, X):
        """Pixels of world points ``(..., 3)``."""
        X = np.asarray(X, float)
        x = X @ self.P[:, :3].T + self.P[:, 3]
        return x[..., :2] / x[..., 2:3]

    def depth(self, X):
        """Depth along the optical axis of world points ``(..., 3)``."""
        return np.asarray(X, float) @ self.fwd + self.tz

    def creature_layer(self, pose):
        """Premultiplied BGRA layer of the creature.

        Returns
        -------
        layer : ndarray (h, w, 4) uint8
            Premultiplied BGR and alpha; may extend past the image borders.
        origin : (int, int)
            Image position of ``layer[0, 0]``.
        """
        centres, axes = pose["centres"], pose["axes"]
        n = len(centres)
        # highlight: a smaller ellipsoid shifted up inside its parent, so it
        # never changes the silhouette
        hl_centres = centres[_HL] + 0.4 * axes[_HL][:, :, 2]
        outlines = _ellipsoid_outlines(self.P, np.concatenate([centres, hl_centres]),
                                       np.concatenate([axes, 0.55 * axes[_HL]]))
        joints = np.stack([pose["hips"], pose["knees"], pose["paws"]], axis=1)  # (4, 3, 3)
        px = self.project(joints)
        radii = np.array(LEG_RADII) * self.f / self.depth(joints)
        caps = _capsules(np.concatenate([px[:, 0], px[:, 1]]), np.concatenate([px[:, 1], px[:, 2]]),
                         np.concatenate([radii[:, 0], radii[:, 1]]),
                         np.concatenate([radii[:, 1], radii[:, 2]]))
        flat = outlines.reshape(-1, 2)
        capcat = np.concatenate(caps)
        lo = np.minimum(flat.min(axis=0), capcat.min(axis=0))
        hi = np.maximum(flat.max(axis=0), capcat.max(axis=0))
        x0, y0 = (int(v) - 2 for v in np.floor(lo))
        x1, y1 = (int(v) + 3 for v in np.ceil(hi))
        origin = np.array([x0, y0], float)
        scale = float(1 << SHIFT)
        ell = np.rint((outlines - origin) * scale).astype(np.int32)
        cap_i = np.split(np.rint((capcat - origin) * scale).astype(np.int32),
                         np.cumsum([len(c) for c in caps])[:-1])

        items = []  # (sort key: larger is drawn first, polygons, colours)
        keys = self.depth(centres) + _DEPTH_BIAS
        hl_pos = {k: j for j, k in enumerate(_HL)}
        for k in range(n):
            if k in hl_pos:
                items.append((keys[k], [ell[k], ell[n + hl_pos[k]]],
                              [PART_COLOURS[k], _HL_COLOURS[hl_pos[k]]]))
            else:
                items.append((keys[k], [ell[k]], [PART_COLOURS[k]]))
        hip_depth = self.depth(pose["hips"])
        for k in range(4):
            colour = LEG_FAR if hip_depth[k] > hip_depth[k ^ 1] else LEG_NEAR  # k ^ 1: other side
            # legs hang below the body: always behind it, far ones first
            items.append((100.0 + hip_depth[k], [cap_i[k], cap_i[4 + k]], [colour, colour]))
        items.sort(key=lambda it: -it[0])

        layer = np.zeros((y1 - y0, x1 - x0, 4), np.uint8)
        for _key, polys, colours in items:
            for poly, c in zip(polys, colours):
                cv2.fillConvexPoly(layer, poly, (c[0], c[1], c[2], 255), cv2.LINE_AA, SHIFT)
        return layer, (x0, y0)

    def shadow_layer(self, pose, ground, heading):
        """Contact-shadow opacity (uint8, 255 = black) around the creature.

        A soft ellipse under the body plus a darker blob under every paw, the
        latter fading as the paw lifts, blurred by :attr:`SHADOW_SIGMA` on the
        ground.
        """
        gx, gy = ground
        ch, sh = math.cos(heading), math.sin(heading)
        ex, ey = 0.04 + 0.40 * _CIRCLE[:, 0], 0.19 * _CIRCLE[:, 1]
        body = np.stack([gx + ch * ex - sh * ey, gy + sh * ex + ch * ey, np.zeros(len(ex))], axis=1)
        feet = pose["feet"]
        contact = np.exp(-np.maximum(feet[:, 2], 0.0) / 0.02)
        keep = contact > 0.05
        discs = np.zeros((int(keep.sum()), len(_DISC), 3))
        discs[:, :, :2] = feet[keep, None, :2] + 0.055 * _DISC
        body_px = self.project(body)
        discs_px = self.project(discs)
        sigma = self.SHADOW_SIGMA * self.f / float(self.depth(np.array([gx, gy, 0.0])))
        radius = int(math.ceil(3 * sigma))
        x0, y0, x1, y1 = _bbox([body_px] + list(discs_px), radius + 2)
        origin = np.array([x0, y0], float)
        a = np.zeros((y1 - y0, x1 - x0), np.uint8)
        _fill(a, body_px, origin, int(255 * self.BODY_SHADOW))
        if len(discs_px):
            b = np.zeros_like(a)
            for poly, c in zip(discs_px, contact[keep]):
                _fill(b, poly, origin, int(255 * self.PAW_SHADOW * c))
            cv2.max(a, b, dst=a)
        # sepFilter2D: several times faster than GaussianBlur on uint8 here
        k = cv2.getGaussianKernel(2 * radius + 1, sigma)
        a = cv2.sepFilter2D(a, -1, k, k, borderType=cv2.BORDER_CONSTANT)
        return a, (x0, y0)
