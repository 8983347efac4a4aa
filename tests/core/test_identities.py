"""One subject per library: identities kept through crossings (paper Section 2, several subjects).

Synthetic creatures that cross (:func:`core.synth.crowd.render_crowd`) give the
truth of who is where in every frame; each kept sprite is matched, by its
source frame and ground position, to the nearest true creature, and each
library must hold (almost) only one.
"""

import os

import cv2
import numpy as np
import pytest

from core.extraction.extract import ExtractOptions, extract
from core.extraction.sprites import Track, assign
from core.extraction.subjects import Subject
from core.io.library import load_library
from core.synth.crowd import CROSSING, render_crowd
from core.synth.scene import synth_camera

SIZE = (480, 360)


def crowd_clip(folder, frames=180, walks=CROSSING, size=SIZE):
    """Render a crowd clip to PNG frames in ``folder``; returns the per-frame truth rows.

    Each row gets ``touching``: for every creature, whether its silhouette
    comes within 3 pixels of another's in that frame (their blobs merge).
    """
    os.makedirs(folder, exist_ok=True)
    rows = []
    grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    for bgr, row, alphas in render_crowd(frames=frames, size=size, walks=walks, masks=True):
        cv2.imwrite(os.path.join(folder, f"f_{row['index']:04d}.png"), bgr)
        solid = [a > 127 for a in alphas]
        near = [cv2.dilate(s.astype(np.uint8), grow) > 0 for s in solid]
        row["touching"] = [any((near[k] & solid[j]).any() for j in range(len(solid)) if j != k)
                           for k in range(len(solid))]
        rows.append(row)
    return rows


def identities(result, rows):
    """For each library, the true creature (index into ``walks``) of every kept sprite."""
    truth = [np.array([c["ground"] for c in r["creatures"]]) for r in rows]
    out = []
    for path in result.libraries:
        lib = load_library(path)
        who = [int(np.argmin(np.linalg.norm(truth[f] - g, axis=1))) for f, g in zip(lib.source_frame, lib.ground)]
        out.append(np.array(who, int))
    return out


def purity(who):
    """Share of a library's sprites that come from its most frequent creature."""
    if len(who) == 0:
        return 1.0
    return float(np.bincount(who).max() / len(who))


def extract_crowd(folder, dest, subjects, size=SIZE):
    return extract(folder, dest, camera=synth_camera(size), options=ExtractOptions(subjects=subjects, fps=30.0))


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("crowd") / "frames")
    rows = crowd_clip(folder)
    res = extract_crowd(folder, str(tmp_path_factory.mktemp("libs") / "crowd"), 3)
    return res, rows


def _sub(x, y, area=400):
    r = int(np.sqrt(area) / 2)
    return Subject((x - r, y - r, x + r, y + r), area, (float(x), float(y)), False, None)


def test_assign_follows_predicted_motion_through_a_crossing():
    # two subjects walking toward each other along one row: after they pass,
    # the nearest-centroid match would swap them; the velocity keeps them apart
    tracks = [Track(), Track()]
    for t, xs in enumerate([(100, 200), (110, 190), (120, 180), (130, 170)]):
        out = assign(tracks, [_sub(xs[0], 50), _sub(xs[1], 50)], max_jump=100, index=t)
        for tr, s in zip(tracks, out):
            tr.update(s, t)
    # after the crossing: positions 160 and 140 (the first moved right by 30 in 3 frames)
    out = assign(tracks, [_sub(140, 50), _sub(160, 50)], max_jump=100, index=6)
    assert out[0].centroid[0] == 160 and out[1].centroid[0] == 140


def test_assign_uses_appearance_when_positions_are_ambiguous():
    red, blue = np.zeros(8, np.float32), np.zeros(8, np.float32)
    red[0], blue[7] = 1, 1
    tracks = [Track(), Track()]
    tracks[0].update(_sub(100, 50), 0, colour=red)
    tracks[1].update(_sub(110, 50), 0, colour=blue)
    out = assign(tracks, [_sub(100, 50), _sub(110, 50)], max_jump=100, index=1, colours=[blue, red])
    assert out[0].centroid[0] == 110 and out[1].centroid[0] == 100


@pytest.mark.slow
def test_crossing_creatures_each_stay_in_one_library(crossing):
    res, rows = crossing
    who = identities(res, rows)
    for path, w in zip(res.libraries, who):
        assert len(w) >= 20, f"{path}: only {len(w)} sprites"
        assert purity(w) >= 0.99, f"{path}: {purity(w):.3f} of its sprites from one creature ({np.bincount(w)})"
    # three libraries, three different creatures
    assert len({int(np.bincount(w).argmax()) for w in who}) == 3


@pytest.mark.slow
def test_merged_frames_dropped_and_counted(crossing):
    res, rows = crossing
    merged = [d["merged"] for d in res.dropped]
    assert all(m > 0 for m in merged), merged
    for path, kept, dropped in zip(res.libraries, res.kept, res.dropped):
        assert kept + sum(dropped.values()) == len(rows)
        lib = load_library(path)
        assert lib.manifest["extraction"]["dropped"] == dropped
        assert set(dropped) == set(res.dropped[0])
    assert any("merged" in line for line in res.summary())
    # hardly a kept sprite of a frame where its creature touches another (a ghost)
    for path, who in zip(res.libraries, identities(res, rows)):
        lib = load_library(path)
        ghosts = [f for f, k in zip(lib.source_frame, who) if rows[f]["touching"][k]]
        assert len(ghosts) <= 0.01 * len(lib), (path, ghosts)


# A leaves the view at the right; well over a second later C enters where A
# left: C must not continue A's library. B stands still on the left.
EXIT_ENTER = (((0.2, 0.9), (2.8, 0.9), 0.8, (1.0, 1.0, 1.0)),
              ((-0.8, 1.6), (-0.8, 1.6), 0.0, (2.2, 1.0, 0.55)),
              ((4.9, 1.0), (0.9, 1.0), 0.6, (1.8, 1.15, 0.8)))


@pytest.mark.slow
def test_a_subject_that_enters_does_not_continue_one_that_left(tmp_path):
    folder = str(tmp_path / "frames")
    rows = crowd_clip(folder, frames=220, walks=EXIT_ENTER)
    res = extract(folder, str(tmp_path / "ee"), camera=synth_camera(SIZE),
                  options=ExtractOptions(subjects=2, fps=30.0))
    who = identities(res, rows)
    for path, w in zip(res.libraries, who):
        assert purity(w) >= 0.99, f"{path}: {np.bincount(w)}"
    assert sum(d["identity"] for d in res.dropped) > 0
