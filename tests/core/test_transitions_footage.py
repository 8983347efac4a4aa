"""The default transition rule on real footage: a fast-changing walk cycle and a slow mouse.

The same rule, untuned, must hold on both (issue 13): on footage whose poses
change a lot from one frame to the next (the Kenney walk cycle with every
second pose dropped, holds and turns) a frame step is as large as a change of
pose; on a slow animal (``openfield_mouse.mp4``, 30 fps) it is tiny. The
clips live in ``../shared/footage``; these tests skip without them.
``bench/bench_transitions_footage.py`` prints the same figures on the whole
clips.
"""

import os

import cv2
import numpy as np
import pytest

from core.io.library import load_library
from core.io.library_writer import LibraryWriter
from core.transitions.find import find_transitions

FOOTAGE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage"))
RASTER = {"width": 96, "height": 128, "metres_per_pixel": 0.015, "ground_row": 127}

pytestmark = pytest.mark.footage


def clip(name):
    path = os.path.join(FOOTAGE, name)
    if not os.path.exists(path):
        pytest.skip(f"{path} not present (the shared footage folder is optional)")
    return path


def write_fast_walk(dest, frames=600, seed=0, noise=2.0):
    """The Kenney walk cycle with every second pose dropped, played as footage, mirrored.

    Poses ``walk0, walk2, walk4, walk6`` in segments that start at a random
    phase; a quarter of the poses are held for two frames; at the start of
    about a third of the segments the walker turns (the picture flips and the
    walk reverses). Returns ``(pose, facing)`` per sprite (originals, then
    mirrors): the good transitions ``i -> j`` are those where ``j`` shows the
    pose and facing of ``i``'s natural successor.
    """
    folder = clip("kenney_female_person")
    rng = np.random.default_rng(seed)
    imgs = []
    for k in range(0, 8, 2):
        im = cv2.imread(os.path.join(folder, f"femalePerson_walk{k}.png"), cv2.IMREAD_UNCHANGED)
        assert im is not None and im.shape == (128, 96, 4)
        imgs.append(cv2.cvtColor(im, cv2.COLOR_BGRA2RGBA))
    poses, facing, face = [], [], 1
    while len(poses) < frames:
        start, length = rng.integers(0, 4), rng.integers(6, 20)
        if rng.random() < 0.3:
            face = -face
        for s in range(length):
            hold = 2 if rng.random() < 0.25 else 1
            poses += [(start + s) % 4] * hold
            facing += [face] * hold
    poses, facing = np.array(poses[:frames]), np.array(facing[:frames])
    x = 0.0
    with LibraryWriter(dest, RASTER, 24.0, {"path": "kenney walk, every second pose"}, {}, overwrite=True) as w:
        for t, (p, f) in enumerate(zip(poses, facing)):
            im = (imgs[p] if f > 0 else imgs[p][:, ::-1]).astype(np.float32)
            im[..., :3] += rng.normal(0, noise, im[..., :3].shape)
            x += f * (0.06 + rng.normal(0, 0.004))
            w.add(np.clip(im, 0, 255).astype(np.uint8), np.zeros((128, 96), np.uint8), (x, 0.0), (0.6, 1.7), t)
        w.finish(mirror=True)
    return np.r_[poses, poses], np.r_[facing, -facing]


def non_natural(costs, successor):
    c = costs.tocoo()
    keep = np.asarray(successor)[c.row] != c.col
    return c.row[keep], c.col[keep], c.data[keep]


def walk_figures(lib, costs, pose, facing):
    """Precision of the kept non-natural transitions and the share of sprites with a right one."""
    succ = np.asarray(lib.successor, np.int64)
    i, j, _ = non_natural(costs, succ)
    right = (pose[j] == pose[succ[i]]) & (facing[j] == facing[succ[i]])
    has = np.zeros(len(lib), bool)
    has[i[right]] = True
    return float(right.mean()), float(has[succ >= 0].mean())


def slow_figures(lib, costs):
    """Share of sprites with no transition but their natural successor, and repeats of moving sprites."""
    succ = np.asarray(lib.successor, np.int64)
    i, j, _ = non_natural(costs, succ)
    count = np.bincount(i, minlength=len(lib))
    speed = np.linalg.norm(np.asarray(lib.displacement, np.float64), axis=1)
    return float(np.mean(count == 0)), int(np.sum((i == j) & (speed[i] >= 1e-4)))


def test_fast_walk_cycle_keeps_the_right_poses(tmp_path):
    # Before issue 13: 72 transitions per sprite, 25% to the right pose and facing
    # (D had learned velocity only). Now: precision 1.000, 97% of sprites keep one.
    dest = str(tmp_path / "walk")
    pose, facing = write_fast_walk(dest, frames=300)
    lib = load_library(dest)
    res = find_transitions(lib, write=False)
    precision, with_right = walk_figures(lib, res.costs, pose, facing)
    assert precision >= 0.95, precision
    assert with_right >= 0.7, with_right
    # the rule is the same for all footage: nothing but the footage sets it
    assert res.classifier.info["threshold_rule"].startswith("geometric mean")


@pytest.mark.slow
def test_slow_mouse_keeps_transitions_without_sliding_freezes(tmp_path):
    # The first 600 frames of the mouse, mirrored. Before issue 13: 35% of the
    # sprites had no transition and 12% of those kept were moving repeats.
    from core.extraction.extract import ExtractOptions, extract
    res = extract(clip("openfield_mouse.mp4"), str(tmp_path / "mouse"),
                  options=ExtractOptions(stop=600, mirror=True, turns=1))
    lib = load_library(res.libraries[0])
    found = find_transitions(lib, write=False)
    none, moving_repeats = slow_figures(lib, found.costs)
    assert none <= 0.15, none
    assert moving_repeats == 0
    assert found.stats["mean_per_frame"] >= 3
