"""The paper's Figure 7a-c placed in the open field of ``openfield_mouse.mp4`` (issue 13).

The arena is the box of the footage's ground positions (originals). Lengths
are in the scene's own units: the circle's radius is 0.3 of the arena's
smaller extent, tolerances are 5% of the radius (a) or a fifth of the
distance to cover (b, c); strengths are those of the procedural scenes scaled
by the square of the scene's size (a location cost is per square metre; the
path's remaining length and the collision, per metre, by the size: the
collision too by its square, since its unmet rule has no tolerance and a
tenth of a millimetre inside ``d_min`` must not be cheap), so that the same
spec shape asks the same of a small arena as of a large one.
"""

import os

import numpy as np

from motion_library import circle

__all__ = ["FOOTAGE", "arena", "mouse_scene_a", "mouse_scene_b", "mouse_scene_c"]

FOOTAGE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage"))


def arena(lib):
    """``(lo, hi)``: the box of the footage's ground positions, metres (turned and mirrored copies left out)."""
    n = int(lib.manifest.get("count_original", len(lib)))
    g = np.asarray(lib.ground, np.float64)[:n]  # the sprites as recorded come first
    return g.min(axis=0), g.max(axis=0)


def mouse_scene_a(lib, seconds=5.0, max_seconds=30.0, fraction=0.3):
    """(a) A circle about the arena's centre, radius ``fraction`` of its smaller extent.

    The sequence starts ``seconds`` long and may grow to ``max_seconds``: a
    slow animal needs more frames than the start gives.
    """
    lo, hi = arena(lib)
    centre = (lo + hi) / 2
    radius = fraction * float(np.min(hi - lo))
    pts = circle(radius, centre=centre)
    scale = 0.7 / radius  # the synthetic footage's circle (footage_scene_a) has radius 0.7 m
    fps = lib.fps
    spec = {"actors": [{"name": "mouse", "start": pts[0].tolist(), "length": int(round(seconds * fps)),
                        "min_length": int(round(seconds * fps)), "max_length": int(round(max_seconds * fps))}],
            "constraints": [{"type": "path", "actor": "mouse", "points": pts.tolist(), "angle_strength": 1.0,
                             "distance_strength": 5000.0 * scale ** 2, "remaining_strength": 3000.0 * scale,
                             "tolerance": 0.05 * radius}]}
    return spec, {"radius": radius, "centre": centre}


def mouse_scene_b(lib, seconds=6.0, impact=4.0):
    """(b) Loiter near the centre, then be at the far corner from ``impact`` on."""
    lo, hi = arena(lib)
    centre = (lo + hi) / 2
    corner = hi - 0.15 * (hi - lo)
    reach = float(np.linalg.norm(corner - centre))
    scale = (1.55 / reach) ** 2  # the procedural scene's corner is 1.55 m away
    return {"time_unit": "seconds",
            "actors": [{"name": "mouse", "start": centre.tolist(), "length": seconds}],
            "constraints": [
                {"type": "location", "actor": "mouse", "target": centre.tolist(), "window": [0, impact],
                 "strength": 0.5 * scale, "tolerance": reach},
                {"type": "location", "actor": "mouse", "target": corner.tolist(), "window": [impact, seconds],
                 "strength": 50.0 * scale, "tolerance": 0.2 * reach}]}, {"corner": corner}


def mouse_scene_c(lib, seconds=6.0, d_min=0.08):
    """(c) Two mice cross each other's path along the arena's long axis, at least ``d_min`` apart."""
    lo, hi = arena(lib)
    centre = (lo + hi) / 2
    half = 0.3 * float((hi - lo)[0])
    left, right = centre - [half, 0.0], centre + [half, 0.0]
    scale = (0.9 / half) ** 2  # the procedural scene's half-width is 0.9 m
    return {"time_unit": "seconds",
            "actors": [{"name": "left", "start": left.tolist(), "length": seconds},
                       {"name": "right", "start": right.tolist(), "length": seconds}],
            "constraints": [
                {"type": "location", "actor": "left", "target": right.tolist(), "window": [seconds - 1, seconds],
                 "strength": 20.0 * scale, "tolerance": 0.2 * half},
                {"type": "location", "actor": "right", "target": left.tolist(), "window": [seconds - 1, seconds],
                 "strength": 20.0 * scale, "tolerance": 0.2 * half},
                {"type": "collision", "actors": ["left", "right"], "d_min": d_min,
                 "strength": 200.0 * scale}]}, {"d_min": d_min}
