"""Several synthetic creatures on one floor, whose blobs cross: identities with exact truth.

:func:`render_crowd` walks tinted creatures along straight lines (optionally
after a delay) and gives, per frame, each creature's truth: for the tests and
benchmarks of tracking several subjects (one individual per library).
"""

import math

import numpy as np

from .clip import SynthScene, _clip, _r, _validate
from .creature import FootPlanter, gait_parameters, pose
from .scene import NoiseBank

__all__ = ["CROSSING", "render_crowd"]


#: the creatures of :func:`render_crowd` by default: three whose blobs cross, each tinted
#: so that they differ in colour, as people do. A and B walk head-on, B further off so
#: that it passes behind A (their blobs merge from about frame 45 to 95 at 30 fps); C,
#: far behind, stands 2.5 s, then walks left and passes behind A (about frames 100 to
#: 135). Each is ``(start ground xy, end ground xy, speed m/s, BGR tint[, delay s])``;
#: they walk straight, starting after the delay.
CROSSING = (((-1.4, 0.9), (1.4, 0.9), 0.6, (1.0, 1.0, 1.0)),
            ((1.4, 1.3), (-1.4, 1.3), 0.6, (2.2, 1.0, 0.55)),
            ((2.0, 2.1), (-1.8, 2.1), 0.6, (1.8, 1.15, 0.8), 2.5))


def render_crowd(frames=150, size=(480, 360), walks=CROSSING, background="green", fps=30.0, seed=0, masks=False):
    """Several creatures walking straight lines that cross: frames and per-creature truth in memory.

    For identity tests of extraction with several subjects (paper Section 2:
    each library holds one subject). Every creature walks from its start to
    its end at its speed, then stands; shadows are drawn first, then the
    creatures far to near, so a nearer one hides a farther one where they
    overlap.

    Parameters
    ----------
    frames : int
    size : (int, int)
    walks : sequence of (start, end, speed, tint[, delay])
        Ground start and end points (metres), walking speed (m/s), a BGR
        factor applied to the creature's colours and optionally the seconds
        it stands at its start (see :data:`CROSSING`).
    background : {"green", "plate"}
    fps : float
    seed : int
        Background and noise.
    masks : bool
        Also yield each creature's own silhouette (before occlusion).

    Returns
    -------
    iterator of (bgr, row) or (bgr, row, alphas)
        ``bgr`` (H, W, 3) uint8; ``row`` has ``index`` and ``creatures``: one
        dict per walk with ``ground`` (metres), ``ground_px``, ``depth``,
        ``bbox`` (its own silhouette in the frame, or None) and ``inside``;
        with ``masks``, ``alphas`` (one (H, W) uint8 coverage per walk).
    """
    frames, seed, size, background, fps = _validate(frames, seed, size, background, fps)
    scene = SynthScene(size, seed, background, fps)
    return _crowd_frames(scene, frames, walks, masks)


def _crowd_frames(scene, frames, walks, masks=False):
    w, h = scene.size
    rast = scene._rast
    noise = NoiseBank(scene.size, np.random.default_rng(scene._noise_seed))
    planters = [FootPlanter() for _ in walks]
    phases = [0.25 * k for k in range(len(walks))]
    dt = 1.0 / scene.fps
    for index in range(int(frames)):
        t = index * dt
        drawn = []
        for k, walk in enumerate(walks):
            start, end, speed, tint = walk[:4]
            delay = walk[4] if len(walk) > 4 else 0.0
            a, b = np.asarray(start, float), np.asarray(end, float)
            length = float(np.hypot(*(b - a)))
            travelled = min(speed * max(t - delay, 0.0), length)
            moving = t >= delay and travelled < length
            xy = a + (b - a) * (travelled / max(length, 1e-9))
            v = float(speed) if moving else 0.0
            m = {"x": float(xy[0]), "y": float(xy[1]), "heading": math.atan2(b[1] - a[1], b[0] - a[0]),
                 "speed": v, "omega": 0.0, "phase": phases[k] % 1.0, "time": t,
                 "state": "walk" if moving else "stop", "gait": gait_parameters(v)}
            phases[k] += m["gait"]["frequency"] * dt
            p = pose(m, planters[k])
            layer, lorig = rast.creature_layer(p)
            f = np.asarray(tint, np.float32)
            rgb = np.minimum(layer[..., :3] * f, layer[..., 3:4].astype(np.float32))
            layer = np.dstack([np.rint(rgb).astype(np.uint8), layer[..., 3]])
            g3 = np.array([m["x"], m["y"], 0.0])
            drawn.append((rast.depth(g3), layer, lorig, rast.shadow_layer(p, (m["x"], m["y"]), m["heading"]), g3))
        frame = scene.plate.copy()
        for _d, _layer, _lorig, (shade, sorig), _g in drawn:
            cut = _clip(sorig, shade.shape, w, h)
            if cut is not None:
                fs, ls = cut
                s = shade[ls]
                region = frame[fs].astype(np.uint16)
                frame[fs] = (region * (255 - s[..., None].astype(np.uint16)) + 127) // 255
        rows = []
        for depth, layer, lorig, _shadow, g3 in drawn:
            a = layer[..., 3]
            ys, xs = np.nonzero(a)
            x0, y0 = lorig
            full = (x0 + xs.min(), y0 + ys.min(), x0 + xs.max() + 1, y0 + ys.max() + 1)
            inside = bool(full[0] >= 1 and full[1] >= 1 and full[2] <= w - 1 and full[3] <= h - 1)
            bbox = [int(max(full[0], 0)), int(max(full[1], 0)), int(min(full[2], w)), int(min(full[3], h))]
            gpx = rast.project(g3)
            rows.append({"ground": [_r(g3[0]), _r(g3[1])], "ground_px": [_r(gpx[0], 4), _r(gpx[1], 4)],
                         "depth": _r(depth), "inside": inside,
                         "bbox": bbox if bbox[2] > bbox[0] and bbox[3] > bbox[1] else None})
        for _k in sorted(range(len(drawn)), key=lambda k: -drawn[k][0]):
            _depth, layer, lorig, _shadow, _g = drawn[_k]
            cut = _clip(lorig, layer.shape, w, h)
            if cut is not None:
                fs, ls = cut
                lay = layer[ls]
                a = lay[..., 3]
                region = frame[fs].astype(np.uint16)
                under = (region * (255 - a[..., None].astype(np.uint16)) + 127) // 255
                frame[fs] = np.minimum(under + lay[..., :3], 255)
        noise.apply(frame)
        if not masks:
            yield frame, {"index": index, "creatures": rows}
            continue
        alphas = []
        for _depth, layer, lorig, _shadow, _g in drawn:
            a = np.zeros((h, w), np.uint8)
            cut = _clip(lorig, layer.shape, w, h)
            if cut is not None:
                a[cut[0]] = layer[cut[1]][..., 3]
            alphas.append(a)
        yield frame, {"index": index, "creatures": rows}, alphas
