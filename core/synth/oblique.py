"""Oblique synthetic footage: a creature walking toward, away from and across an elevated, tilted camera.

:func:`render_oblique` walks the synthetic creature (:mod:`.creature`) round
a closed loop on the floor seen by the synthetic camera
(:func:`.scene.synth_camera`: 2.3 m up, looking down at about 34 degrees), so
that it is near the camera (low in the picture, large) and far from it (high
in the picture, small) as well as crossing it: the elevated street camera of
issue 22, which an uncalibrated reading of the silhouettes alone took for a
view from above. For the tests and benchmarks of telling camera models apart
(:func:`core.extraction.view.choose_view`).
"""

import math

import numpy as np

from .clip import SynthScene, _clip, _r, _validate
from .creature import FootPlanter, gait_parameters, pose
from .scene import NoiseBank

__all__ = ["render_oblique", "LOOP"]

#: the default loop, ground metres: an ellipse centre ``(x, y)`` and semi-axes ``(a, b)``; its near side
#: (y = -0.4) is 3.1 m from the camera along its axis, its far side (y = 3.0) 5.9 m, so the creature's
#: picture size nearly halves between them
LOOP = ((0.0, 1.3), (0.85, 1.7))


def render_oblique(frames=150, size=(320, 240), loop=LOOP, speed=0.6, background="plate", fps=30.0, seed=0):
    """One creature walking an elliptical loop under the synthetic oblique camera: frames and truth in memory.

    Parameters
    ----------
    frames : int
    size : (int, int)
        Width and height, even.
    loop : ((float, float), (float, float))
        Ellipse centre and semi-axes on the ground, metres (see :data:`LOOP`);
        the creature starts at its near side walking to the right.
    speed : float
        Walking speed, metres per second.
    background : {"green", "plate"}
        Green paper or the tiled floor (background subtraction).
    fps : float
    seed : int
        Background and sensor noise.

    Returns
    -------
    iterator of (bgr, row)
        ``bgr`` (H, W, 3) uint8; ``row`` with ``index``, ``ground`` (metres),
        ``heading``, ``ground_px`` (the ground point's pixel), ``depth``
        (metres along the optical axis), ``bbox`` (visible silhouette, or
        None) and ``inside``. The camera is ``SynthScene(size).camera``.
    """
    frames, seed, size, background, fps = _validate(frames, seed, size, background, fps)
    if not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"speed must be a positive number of metres per second, got {speed!r}")
    scene = SynthScene(size, seed, background, fps)
    return _frames(scene, frames, loop, float(speed))


def _frames(scene, frames, loop, speed):
    (cx, cy), (a, b) = (np.asarray(v, float) for v in loop)
    w, h = scene.size
    rast = scene._rast
    noise = NoiseBank(scene.size, np.random.default_rng(scene._noise_seed))
    planter = FootPlanter()
    dt = 1.0 / scene.fps
    # arc length along the ellipse, tabulated, so the creature walks at a steady speed
    s = np.linspace(-0.5 * np.pi, 1.5 * np.pi, 4097)
    pts = np.stack([cx + a * np.cos(s), cy + b * np.sin(s)], axis=1)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    gait = gait_parameters(speed)
    phase = 0.0
    for index in range(int(frames)):
        d = (speed * index * dt) % arc[-1]
        th = float(np.interp(d, arc, s))
        x, y = cx + a * math.cos(th), cy + b * math.sin(th)
        heading = math.atan2(b * math.cos(th), -a * math.sin(th))  # the tangent, counter-clockwise
        m = {"x": x, "y": y, "heading": heading, "speed": speed, "omega": speed / max(a, b), "phase": phase,
             "time": index * dt, "state": "walk", "gait": gait}
        phase = (phase + gait["frequency"] * dt) % 1.0
        p = pose(m, planter)
        layer, lorig = rast.creature_layer(p)
        shade, sorig = rast.shadow_layer(p, (x, y), heading)
        frame = scene.plate.copy()
        cut = _clip(sorig, shade.shape, w, h)
        if cut is not None:
            fs, ls = cut
            region = frame[fs].astype(np.uint16)
            frame[fs] = (region * (255 - shade[ls][..., None].astype(np.uint16)) + 127) // 255
        bbox, inside = None, False
        cut = _clip(lorig, layer.shape, w, h)
        if cut is not None:
            fs, ls = cut
            lay = layer[ls]
            al = lay[..., 3]
            region = frame[fs].astype(np.uint16)
            under = (region * (255 - al[..., None].astype(np.uint16)) + 127) // 255
            frame[fs] = np.minimum(under + lay[..., :3], 255)
            ys, xs = np.nonzero(al)
            if len(ys):
                bbox = [int(fs[1].start + xs.min()), int(fs[0].start + ys.min()),
                        int(fs[1].start + xs.max() + 1), int(fs[0].start + ys.max() + 1)]
                full_y, full_x = np.nonzero(layer[..., 3])
                x0, y0 = lorig
                inside = bool(x0 + full_x.min() >= 1 and y0 + full_y.min() >= 1 and x0 + full_x.max() + 1 <= w - 1
                              and y0 + full_y.max() + 1 <= h - 1)
        noise.apply(frame)
        g3 = np.array([x, y, 0.0])
        gpx = rast.project(g3)
        yield frame, {"index": index, "ground": [_r(x), _r(y)], "heading": _r(heading),
                      "ground_px": [_r(gpx[0], 4), _r(gpx[1], 4)], "depth": _r(rast.depth(g3)),
                      "bbox": bbox, "inside": inside}
