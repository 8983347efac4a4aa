"""Sprite libraries through the real pipeline, for the scene tests and benchmarks.

``synth`` footage of the procedural creature, extracted with the scene's own
camera and mirrored, its standing frames tagged ``"standing"`` from the truth
(what an artist does by hand with real footage), then ``transitions``.
"""

import json
import os
import time

import numpy as np

from core.extraction.camera import Camera
from core.extraction.extract import ExtractOptions, extract
from core.io.library import load_library, save_tags
from core.synth.clip import synthesize
from core.transitions.find import find_transitions

__all__ = ["make_footage_library", "footage_library"]


def make_footage_library(folder, frames, seed=0, size=(320, 240), log=None):
    """Build ``folder/lib`` from ``frames`` frames of synthetic footage; returns the library.

    ``log``, if given, is called with one line per pipeline step and its time.
    """
    os.makedirs(folder, exist_ok=True)
    clip = os.path.join(folder, "clip.mp4")
    dest = os.path.join(folder, "lib")
    steps = []

    def step(name, fn):
        t = time.perf_counter()
        out = fn()
        steps.append(f"{name} {time.perf_counter() - t:.1f} s")
        if log is not None:
            log(steps[-1])
        return out

    truth = step(f"synth {frames} frames", lambda: synthesize(clip, frames=frames, seed=seed, size=size))
    step("extract", lambda: extract(clip, dest, camera=Camera.from_json(truth["camera"]),
                                    options=ExtractOptions(mirror=True), overwrite=True))
    lib = load_library(dest)
    state = np.array([f["state"] for f in truth["frames"]])
    save_tags(dest, {"standing": np.flatnonzero(state[np.asarray(lib.source_frame)] == "stop")})
    step("transitions", lambda: find_transitions(dest))
    return load_library(dest)


def footage_library(folder, frames, seed=0, size=(320, 240), log=None):
    """:func:`make_footage_library`, reusing ``folder/lib`` when it was built with the same settings."""
    stamp = os.path.join(folder, "built.json")
    want = {"frames": int(frames), "seed": int(seed), "size": list(size)}
    if os.path.isfile(stamp):
        with open(stamp, encoding="utf-8") as fh:
            if json.load(fh) == want:
                return load_library(os.path.join(folder, "lib"))
    lib = make_footage_library(folder, frames, seed, size, log)
    with open(stamp, "w", encoding="utf-8") as fh:
        json.dump(want, fh)
    return lib


def footage_scene_a(frames=300, radius=0.7):
    """(a) for extracted footage: a circle of ``radius`` walked in about ``frames`` frames.

    The synthetic creature walks at 0.45 m/s, so 0.7 m is about 300 frames
    once round. Its extracted displacements jitter and its runs seldom turn
    that tightly for long, so the path is held harder than on the procedural
    library (distance 5000, remaining 3000 per metre) and the length may vary
    by a fifth either way.
    """
    from motion_library import circle
    pts = circle(radius)
    spec = {"actors": [{"name": "creature", "start": pts[0].tolist(), "length": frames,
                        "min_length": int(0.8 * frames), "max_length": int(1.2 * frames)}],
            "constraints": [{"type": "path", "actor": "creature", "points": pts.tolist(), "angle_strength": 1.0,
                             "distance_strength": 5000.0, "remaining_strength": 3000.0,
                             "tolerance": 0.05 * radius}]}
    return spec, radius
