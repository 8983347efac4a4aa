"""Transitions (Section 3): equation 1, the pipeline, storage, bad input, labelling."""

import json
import os

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from core.errors import Cancelled, VideoSpritesError
from core.transitions.labelling import LabelSession, cut_strip, least_certain_pairs
from core.io.library import load_library
from core.io.library_writer import LibraryWriter
from core.io.transition_store import load_transitions

from motion_library import write_tiny_library

from core.transitions.find import (NO_TRANSITIONS, find_transitions, predecessors, structure_image,
                              transition_costs)

FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage", "kenney_female_person")
RASTER = {"width": 96, "height": 128, "metres_per_pixel": 0.015, "ground_row": 127}


# -- helpers -----------------------------------------------------------------

def walk_images():
    if not os.path.isdir(FOOTAGE):
        pytest.skip(f"third-party footage not found at {os.path.abspath(FOOTAGE)}")
    out = []
    for k in range(8):
        im = cv2.imread(os.path.join(FOOTAGE, f"femalePerson_walk{k}.png"), cv2.IMREAD_UNCHANGED)
        assert im is not None and im.shape == (128, 96, 4)
        out.append(cv2.cvtColor(im, cv2.COLOR_BGRA2RGBA))
    return out


def write_walk_footage(dest, seed=0, frames=54, noise=2.0):
    """The walk cycle played as footage, mirrored.

    Segments of the cycle start at random phases (the footage cuts between
    them, so not every pair of contiguous frames is a pose step k -> k+1), some
    poses are held for two frames, pixels carry sensor noise and the walking
    speed jitters. Returns the pose of every sprite (originals, then mirrors).
    """
    rng = np.random.default_rng(seed)
    imgs = walk_images()
    poses = []
    while len(poses) < frames:
        start, length = rng.integers(0, 8), rng.integers(6, 14)
        for s in range(length):
            poses += [(start + s) % 8] * (2 if rng.random() < 0.4 else 1)
    poses = np.array(poses[:frames])
    x = 0.0
    with LibraryWriter(dest, RASTER, 24.0, {"path": "kenney walk cycle"}, {}) as w:
        for t, p in enumerate(poses):
            im = imgs[p].astype(np.float32)
            im[..., :3] += rng.normal(0, noise, im[..., :3].shape)
            x += 0.03 + rng.normal(0, 0.002)
            w.add(np.clip(im, 0, 255).astype(np.uint8), np.zeros((128, 96), np.uint8), (x, 0.0), (0.6, 1.7), t)
        w.finish(mirror=True)
    return np.r_[poses, poses]


def pose_truth(lib, poses):
    """Per-transition ground truth from the poses.

    ``ideal``: the cross-segment walk steps ``walk_k -> walk_(k+1)`` whose cut
    frames match exactly (pose(i+1) == pose(j), pose(i) == pose(j-1)).
    ``good(i, j)``: both cut comparisons see the same pose (eq. 1 with pose
    identity as similarity); ``twin``: poses 1/5, 2/6, 3/7 share a silhouette
    (the legs swap), which the features can barely tell apart.
    """
    succ = np.asarray(lib.successor, np.int64)
    pred = predecessors(succ)
    mir = np.asarray(lib.mirrored)
    n = len(poses)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    i, j = i.ravel(), j.ravel()
    ok = (succ[i] >= 0) & (pred[j] >= 0) & (mir[i] == mir[j]) & (j != succ[i])
    i, j = i[ok], j[ok]
    match = (poses[succ[i]] == poses[j]) & (poses[pred[j]] == poses[i])
    ideal = set(zip(i[match & (poses[j] == (poses[i] + 1) % 8)].tolist(),
                    j[match & (poses[j] == (poses[i] + 1) % 8)].tolist()))

    def classify(ti, tj):
        a1, b1 = poses[succ[ti]], poses[tj]
        a2, b2 = poses[ti], poses[pred[tj]]
        same = (a1 == b1) & (a2 == b2) & (mir[ti] == mir[tj])
        twin = ((a1 % 4 == b1 % 4) & (a1 % 4 != 0) | (a1 == b1)) & ((a2 % 4 == b2 % 4) & (a2 % 4 != 0) | (a2 == b2))
        return same, twin & (mir[ti] == mir[tj])

    return ideal, classify


def non_natural(costs, successor):
    c = costs.tocoo()
    keep = np.asarray(successor)[c.row] != c.col
    return c.row[keep], c.col[keep], c.data[keep]


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    dest = str(tmp_path_factory.mktemp("walk") / "lib")
    poses = write_walk_footage(dest)
    return dest, poses


# -- equation 1 ----------------------------------------------------------------

def test_equation_1_on_a_hand_made_case():
    # two runs: 0 -> 1 -> 2 and 3 -> 4 -> 5
    succ = np.array([1, 2, -1, 4, 5, -1])
    a = np.array([1, 0, 2, 1])
    b = np.array([4, 3, 5, 3])
    d = np.array([0.5, 0.25, 1.0, 2.0])
    c = transition_costs(succ, a, b, d)
    # explicit zeros count: read the stored structure, not nonzero()
    coo = c.tocoo()
    got = {(int(i), int(j)): float(v) for i, j, v in zip(coo.row, coo.col, coo.data)}
    D = {(1, 4): 0.5, (0, 3): 0.25, (2, 5): 1.0, (1, 3): 2.0}
    D.update({(j, i): v for (i, j), v in list(D.items())})
    D.update({(k, k): 0.0 for k in range(6)})
    pred = {1: 0, 2: 1, 4: 3, 5: 4}
    want = {}
    for i in range(6):
        for j in range(6):
            if succ[i] < 0 or j not in pred:
                continue
            if (succ[i], j) in D and (i, pred[j]) in D:
                want[(i, j)] = D[(succ[i], j)] + D[(i, pred[j])]
    assert want == {(0, 1): 0.0, (1, 2): 0.0, (3, 4): 0.0, (4, 5): 0.0,
                    (0, 4): 0.75, (1, 5): 1.5, (3, 1): 0.75, (4, 2): 1.5}
    assert got == pytest.approx(want, abs=0)
    assert c.nnz == 8  # the four natural successors are explicit zeros
    assert c.dtype == np.float32


def test_equation_1_needs_both_pairs():
    succ = np.array([1, -1, 3, -1])
    # D(1, 3) kept but not D(0, 2): 0 -> 3 needs both
    c = transition_costs(succ, np.array([1]), np.array([3]), np.array([0.5]))
    coo = c.tocoo()
    assert (0, 3) not in set(zip(coo.row.tolist(), coo.col.tolist()))
    c = transition_costs(succ, np.array([1, 0]), np.array([3, 2]), np.array([0.5, 0.25]))
    assert c[0, 3] == pytest.approx(0.75)
    assert c[2, 1] == pytest.approx(0.75)


def test_mirrored_natural_successors_come_from_the_library(tmp_path):
    lib = load_library(write_tiny_library(str(tmp_path / "lib"), n=20))
    succ = np.asarray(lib.successor)
    assert succ[20] == 21 and succ[19] == -1 and succ[39] == -1
    c = transition_costs(succ, np.zeros(0, int), np.zeros(0, int), np.zeros(0))
    coo = c.tocoo()
    assert_array_equal(coo.col, succ[coo.row])
    assert c.nnz == 38 and np.all(c.data == 0)


# -- the walk cycle -------------------------------------------------------------

@pytest.mark.footage
def test_walk_cycle_default_classifier(walk):
    """Strictness 1 keeps the walk steps and little else.

    Every frame step of an 8-frame cycle is a large change. Before issue 13 the
    threshold was 1.25 frame steps, which kept every walk step and many wrong
    poses besides; the footage's own near-duplicate scale now keeps it near
    the poses that match (252 of the 260 walk steps, every kept transition
    showing the right poses).
    """
    dest, poses = walk
    lib = load_library(dest)
    res = find_transitions(lib, write=False)
    ideal, classify = pose_truth(lib, poses)
    i, j, c = non_natural(res.costs, lib.successor)
    found = dict(zip(zip(i.tolist(), j.tolist()), c.tolist()))
    assert len(ideal) > 100
    # nearly every cross-segment step walk_k -> walk_(k+1) is found
    assert len(ideal & set(found)) >= 0.95 * len(ideal)
    same, twin = classify(i, j)
    assert same.mean() >= 0.95
    # ... and costs less than any transition whose cut shows other poses
    wrong = c[~same & ~twin]
    if wrong.size:
        assert max(found[t] for t in ideal & set(found)) < wrong.min()
    # mirrored sprites walk the other way: no transition crosses over
    mir = np.asarray(lib.mirrored)
    assert not np.any(mir[i] != mir[j])
    assert res.stats["stage1_rejection_ratio"] > 0.5


@pytest.mark.footage
def test_walk_cycle_strictness_rejects_the_bad_ones(walk):
    dest, poses = walk
    lib = load_library(dest)
    loose = find_transitions(lib, strictness=1.0, write=False)
    strict = find_transitions(lib, strictness=3.0, write=False)
    ideal, classify = pose_truth(lib, poses)
    i, j, _ = non_natural(strict.costs, lib.successor)
    same, _ = classify(i, j)
    # precision against the poses (silhouette twins count as wrong)
    assert same.mean() >= 0.95
    assert len(ideal & set(zip(i.tolist(), j.tolist()))) >= 0.9 * len(ideal)
    assert not np.any(np.asarray(lib.mirrored)[i] != np.asarray(lib.mirrored)[j])
    # The default already keeps only matching poses here (issue 13), so strictness 3
    # keeps as many; a lower strictness keeps more.
    assert strict.stats["transitions"] <= loose.stats["transitions"]
    looser = find_transitions(lib, strictness=0.05, write=False)
    assert looser.stats["transitions"] > loose.stats["transitions"]
    assert strict.classifier.stage2.threshold == pytest.approx(loose.classifier.stage2.threshold / 3)


@pytest.mark.footage
def test_walk_cycle_labelled_by_active_learning(walk, tmp_path):
    """A simulated person labels the pairs the classifier is least sure of."""
    dest, poses = walk
    lib = load_library(dest)
    mir = np.asarray(lib.mirrored)
    session = LabelSession(lib)
    session.path = str(tmp_path / "labels.csv")  # leave the shared library alone
    for k in range(30):
        pair = session.next_pair()
        assert pair is not None
        a, b = pair
        session.labels = np.concatenate([session.labels, [[a, b, int(poses[a] == poses[b] and mir[a] == mir[b])]]])
        if k % 3 == 2:  # the person presses Retrain now and then
            session.retrain()
    session.save()
    assert session.counts[0] >= 2 and session.counts[1] >= 2
    res = find_transitions(lib, labels=session.path, write=False)
    assert res.classifier.info["source"] == "labels"
    assert res.classifier.info["cv_accuracy"] >= 0.9
    ideal, classify = pose_truth(lib, poses)
    i, j, _ = non_natural(res.costs, lib.successor)
    same, _ = classify(i, j)
    assert same.mean() >= 0.95
    assert len(ideal & set(zip(i.tolist(), j.tolist()))) >= 0.9 * len(ideal)


# -- the pipeline ---------------------------------------------------------------

def test_written_transitions_reload_with_classifier_and_picture(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"))
    res = find_transitions(dest, seed=3)
    lib = load_library(dest)
    costs, info = load_transitions(lib)
    assert_array_equal(costs.indptr, res.costs.indptr)
    assert_array_equal(costs.indices, res.costs.indices)
    assert_allclose(costs.data, res.costs.data)
    succ = np.asarray(lib.successor)
    has = np.nonzero(succ >= 0)[0]
    assert_array_equal(np.asarray(costs[has, succ[has]]).ravel(), 0)
    assert costs[has, succ[has]].shape[1] == len(has) and costs.nnz == res.costs.nnz
    assert info["stats"]["transitions"] == res.stats["transitions"] > 0
    for stage in ("stage1", "stage2"):
        assert len(info["classifier"][stage]["weights"]) == (4 if stage == "stage1" else 6)
        assert "threshold" in info["classifier"][stage]
    assert info["params"]["seed"] == 3
    png = cv2.imread(os.path.join(dest, "transitions", "structure.png"))
    assert png is not None and png.shape[1] == 512


def test_costs_are_equation_1_of_the_stage_2_differences(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"), n=30)
    lib = load_library(dest)
    res = find_transitions(lib, write=False)
    from core.transitions.features import compute_features
    feats = compute_features(lib, align=res.info["params"]["align"])
    succ = np.asarray(lib.successor)
    pred = predecessors(succ)
    i, j, c = non_natural(res.costs, succ)
    d1 = res.classifier.difference(feats.pair_features(succ[i], j))
    d2 = res.classifier.difference(feats.pair_features(i, pred[j]))
    assert_allclose(c, d1 + d2, rtol=1e-5, atol=1e-6)
    thr = res.classifier.stage2.threshold
    assert np.all(d1 <= thr + 1e-9) and np.all(d2 <= thr + 1e-9)


def test_same_seed_same_result(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"))
    r1 = find_transitions(dest, seed=5, write=False)
    r2 = find_transitions(dest, seed=5, write=False)
    assert_array_equal(r1.costs.indices, r2.costs.indices)
    assert_array_equal(r1.costs.data, r2.costs.data)
    assert r1.classifier.to_json() == r2.classifier.to_json()


@pytest.mark.slow
def test_memory_grows_like_n_k_not_n_squared(tmp_path):
    import tracemalloc
    peaks, sizes = [], []
    for originals in (1000, 2000):
        lib = load_library(write_tiny_library(str(tmp_path / f"lib{originals}"), n=originals))
        tracemalloc.start()
        try:
            res = find_transitions(lib, max_candidates=20, write=False)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert res.costs.nnz <= len(lib) * (2 * 20 + 2)
        peaks.append(peak)
        sizes.append(len(lib))
    # doubling N adds 48 MB to a single dense float32 N x N; block buffers are
    # fixed, and what grows like N * k here is a few MB
    dense_growth = (sizes[1] ** 2 - sizes[0] ** 2) * 4
    assert peaks[1] - peaks[0] < dense_growth / 4, (peaks, dense_growth)


def test_cancel_writes_nothing(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"))
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(Cancelled):
        find_transitions(dest, cancel=cancel)
    assert not os.path.exists(os.path.join(dest, "transitions"))


def test_structure_picture_counts():
    succ = np.array([1, 2, -1, 4, 5, -1])
    c = transition_costs(succ, np.array([1, 0]), np.array([4, 3]), np.array([0.5, 0.25]))
    img = structure_image(c, succ)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[1] == 512
    # the header is white with black text; the matrix is below it
    assert (img[:20] == 255).mean() > 0.8


# -- bad input -----------------------------------------------------------------

def test_missing_library(tmp_path):
    with pytest.raises(VideoSpritesError, match="no such folder"):
        find_transitions(str(tmp_path / "nope"))


def test_corrupt_and_old_libraries(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"))
    mpath = os.path.join(dest, "manifest.json")
    manifest = json.load(open(mpath))
    manifest["version"] = 0
    json.dump(manifest, open(mpath, "w"))
    with pytest.raises(VideoSpritesError, match="version 0 is not supported"):
        find_transitions(dest)
    open(mpath, "w").write("{not json")
    with pytest.raises(VideoSpritesError, match="manifest.json: does not parse as JSON"):
        find_transitions(dest)
    assert not os.path.exists(os.path.join(dest, "transitions"))


def test_labels_naming_unknown_frames(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"))
    labels = tmp_path / "labels.csv"
    labels.write_text("i,j,acceptable\n0,1,1\n3,500,0\n")
    with pytest.raises(VideoSpritesError, match=r"line 3: frame 500 is not in the library \(sprites 0\.\.79\)"):
        find_transitions(dest, labels=str(labels))
    with pytest.raises(VideoSpritesError, match="does not exist"):
        find_transitions(dest, labels=str(tmp_path / "missing.csv"))
    assert not os.path.exists(os.path.join(dest, "transitions"))


def test_no_transitions_is_an_error_and_keeps_what_was_there(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"))
    find_transitions(dest)
    folder = os.path.join(dest, "transitions")
    before = {f: open(os.path.join(folder, f), "rb").read() for f in sorted(os.listdir(folder))}
    with pytest.raises(VideoSpritesError, match=NO_TRANSITIONS):
        find_transitions(dest, strictness=1e9)
    after = {f: open(os.path.join(folder, f), "rb").read() for f in sorted(os.listdir(folder))}
    assert before == after


def test_bad_strictness(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"))
    for bad in (0, -1, float("nan")):
        with pytest.raises(VideoSpritesError, match="strictness"):
            find_transitions(dest, strictness=bad)


# -- labelling helpers ----------------------------------------------------------

def test_cut_strip_shows_the_pair_across_its_cut(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"), n=20)
    lib = load_library(dest)
    strip = cut_strip(lib, 3, 12, gap=4)
    assert strip.shape == (32, 4 * 32 + 4, 4) and np.all(strip[..., 3] == 255)
    rgba = np.asarray(lib.rgba)
    for slot, k in enumerate((3, 4)):
        tile = strip[:, 32 * slot:32 * slot + 32]
        inside = rgba[k][..., 3] == 255
        assert_array_equal(tile[inside][:, :3], rgba[k][inside][:, :3])
    tail = cut_strip(lib, 19, 5)  # 19 ends its run: an empty tile follows it
    assert np.all(tail[:, 32:64, :3] == 96)


def test_least_certain_pairs_straddle_the_threshold(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"), n=40)
    lib = load_library(dest)
    session = LabelSession(lib)
    pairs, margin = least_certain_pairs(session.features, session.classifier, lib.successor, count=50)
    assert len(pairs) > 5
    assert np.all(np.diff(np.abs(margin)) >= 0)
    succ = np.asarray(lib.successor)
    assert not np.any(succ[pairs[:, 0]] == pairs[:, 1]) and not np.any(pairs[:, 0] == pairs[:, 1])
    # labelled pairs are not offered again
    first = pairs[0]
    again, _ = least_certain_pairs(session.features, session.classifier, lib.successor,
                                   labelled=np.array([[first[1], first[0], 1]]), count=50)
    assert not any((p == first).all() for p in again)


def test_label_session_saves_labels_with_the_library(tmp_path):
    dest = write_tiny_library(str(tmp_path / "lib"), n=40)
    session = LabelSession(dest)
    assert session.next_pair() is not None
    for k in range(6):
        session.label(k % 2 == 0)
    assert session.counts == (3, 3)
    path = os.path.join(dest, "labels.csv")
    assert os.path.isfile(path)
    again = LabelSession(dest)
    assert_array_equal(np.sort(again.labels, axis=0), np.sort(session.labels, axis=0))
    assert again.classifier.info["source"] == "labels"


# -- command line ----------------------------------------------------------------

def test_cli_transitions(tmp_path, capsys):
    from video_sprites.cli import main
    dest = write_tiny_library(str(tmp_path / "lib"))
    assert main(["transitions", dest, "--quiet", "--strictness", "1.5"]) == 0
    out = capsys.readouterr().out
    assert "transitions kept:" in out and "learned from the footage" in out
    _, info = load_transitions(load_library(dest))
    assert info["params"]["strictness"] == 1.5
    # labels saved with the library are used by default
    with open(os.path.join(dest, "labels.csv"), "w") as fh:
        fh.write("i,j,acceptable\n0,10,1\n1,11,1\n0,5,0\n2,7,0\n")
    assert main(["transitions", dest, "--quiet", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["classifier"]["training"]["source"] == "labels"
    # too few saved labels (a labelling session just begun): a note, not a failure
    with open(os.path.join(dest, "labels.csv"), "w") as fh:
        fh.write("i,j,acceptable\n0,10,1\n")
    assert main(["transitions", dest, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "note:" in out and "2 of each needed" in out and "learned from the footage" in out
    # ... but asked for by name they must do
    assert main(["transitions", dest, "--quiet", "--labels", os.path.join(dest, "labels.csv")]) == 1
    assert "need at least 2 acceptable" in capsys.readouterr().err


def test_cli_bad_input_is_one_line_and_exit_1(tmp_path, capsys):
    from video_sprites.cli import main
    dest = write_tiny_library(str(tmp_path / "lib"))
    assert main(["transitions", str(tmp_path / "missing"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such folder" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("0,1,1\n0,999,0\n")
    assert main(["transitions", dest, "--labels", str(bad), "--quiet"]) == 1
    assert "frame 999 is not in the library" in capsys.readouterr().err
    assert main(["transitions", dest, "--strictness", "1e9", "--quiet"]) == 1
    assert NO_TRANSITIONS in capsys.readouterr().err
    assert not os.path.exists(os.path.join(dest, "transitions"))


# -- synthetic footage with gait-phase truth ------------------------------------------

@pytest.mark.slow
def test_synthetic_footage_precision_and_recall(tmp_path):
    """Accepted transitions join frames of matching gait phase and heading.

    Truth per cut comparison (frame i+1 against j, and i against j-1):
    *matching*: gait phase within 1/8 stride and heading within 20 degrees;
    *near-perfect*: phase within 0.03 stride, heading within 0.1 rad and speed
    within 0.1 m/s. Measured with the default classifier (seeds 1, 2, 3):
    precision 0.934, 0.926, 0.963; recall of near-perfect cuts 0.63, 0.74,
    0.69 (the issue's target: precision 0.9 at recall 0.5). Seed 1 is checked
    here.
    """
    from core.extraction.camera import Camera
    from core.extraction.extract import extract
    from core.synth.clip import load_truth, synthesize, truth_arrays
    video = str(tmp_path / "walk.mp4")
    synthesize(video, frames=600, seed=1)
    truth = load_truth(str(tmp_path / "walk.json"))
    dest = str(tmp_path / "lib")
    extract(video, dest, camera=Camera.from_json(truth["camera"]))
    t = truth_arrays(truth)
    lib = load_library(dest)
    f = np.asarray(lib.source_frame)
    phase, heading, speed = t["phase"][f], t["heading"][f], t["speed"][f]
    succ = np.asarray(lib.successor, np.int64)
    pred = predecessors(succ)

    def cyc(a, b, period):
        d = np.abs(a - b) % period
        return np.minimum(d, period - d)

    def agree(a, b, dp, dh, ds):
        return (cyc(phase[a], phase[b], 1.0) < dp) & (cyc(heading[a], heading[b], 2 * np.pi) < dh) & \
            (np.abs(speed[a] - speed[b]) < ds)

    n = len(lib)
    i, j = (g.ravel() for g in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
    ok = (succ[i] >= 0) & (pred[j] >= 0) & (j != succ[i])
    i, j = i[ok], j[ok]
    matching = agree(succ[i], j, 0.125, np.radians(20), np.inf) & agree(i, pred[j], 0.125, np.radians(20), np.inf)
    perfect = agree(succ[i], j, 0.03, 0.1, 0.1) & agree(i, pred[j], 0.03, 0.1, 0.1)
    assert perfect.sum() > 500

    def accepted(strictness):
        ti, tj, _ = non_natural(find_transitions(lib, strictness=strictness, write=False).costs, succ)
        return np.isin(i * n + j, ti * n + tj)

    default, loose = accepted(1.0), accepted(0.7)
    precision = (default & matching).sum() / default.sum()
    recall = (default & perfect).sum() / perfect.sum()
    assert precision >= 0.9, precision
    assert recall >= 0.5, recall
    # a lower strictness trades precision for recall
    assert (loose & perfect).sum() / perfect.sum() > recall + 0.1
    assert (loose & matching).sum() / loose.sum() < precision


# -- the footage threshold and moving repeats (issue 13) ---------------------------

def test_footage_threshold_is_the_geometric_mean_of_both_scales():
    from core.transitions.classifier import footage_threshold
    steps = np.array([1.0, 2.0, 3.0])            # median 2 -> frame-step scale 2.5
    random = np.linspace(0.0, 100.0, 10001)      # 1% quantile 1.0
    thr, info = footage_threshold(steps, random)
    assert info["frame_step_scale"] == pytest.approx(2.5)
    assert info["near_duplicate_scale"] == pytest.approx(1.0)
    assert thr == pytest.approx(np.sqrt(2.5))
    # scale-free: the same footage at 10x the differences, a 10x threshold
    assert footage_threshold(10 * steps, 10 * random)[0] == pytest.approx(10 * thr)
    assert footage_threshold(steps, random, strictness=2.0)[0] == pytest.approx(thr / 2)
    with pytest.raises(VideoSpritesError):
        footage_threshold(steps, random, strictness=0)
    with pytest.raises(ValueError):
        footage_threshold([], random)


def test_repeats_are_kept_only_for_still_sprites():
    from core.transitions.find import drop_moving_repeats
    succ = np.array([1, 2, -1])
    # D(0, 1) and D(1, 2) kept: the repeat 1 -> 1 exists, C = D(2, 1) + D(1, 0)
    costs = transition_costs(succ, np.array([0, 1]), np.array([1, 2]), np.array([0.1, 0.1]))
    assert costs[1, 1] == pytest.approx(0.2)
    moving = np.array([[0.0, 0.0], [0.01, 0.0], [0.0, 0.0]])
    out, dropped = drop_moving_repeats(costs, moving)
    assert dropped == 1 and 1 not in out[1].indices
    # nothing else changes, natural successors (explicit zeros) included
    expect = costs.toarray()
    expect[1, 1] = 0
    assert_allclose(out.toarray(), expect)
    assert out.nnz == costs.nnz - 1
    still, dropped = drop_moving_repeats(costs, np.zeros((3, 2)))
    assert dropped == 0 and still[1, 1] == pytest.approx(0.2)
    with pytest.raises(ValueError):
        drop_moving_repeats(costs, moving[:2])
