"""Find the transitions of a sprite library (Section 3): which frame may follow which.

Pipeline (:func:`find_transitions`):

1. Features per sprite (:mod:`core.transitions.features`).
2. A two-stage linear classifier, from labelled pairs or learned from the
   footage (:mod:`core.transitions.classifier`).
3. Stage 1: the stage-1 score is an L1 distance between scaled per-sprite
   vectors, so a ``scipy.spatial.cKDTree`` finds, block by block, for every
   sprite at most ``max_candidates`` nearest sprites within the stage-1
   threshold. No ``N x N`` array is ever formed; memory grows like
   ``N * max_candidates``.
4. Stage 2 on the candidate pairs only: ``D(i, j)`` is the stage-2 score; a
   pair is kept when ``D <= threshold``. ``D`` is symmetric, non-negative and
   ``D(i, i) = 0``.
5. Equation 1: ``C(i -> j) = D(i+1, j) + D(i, j-1)`` where ``i+1`` is the
   natural successor of ``i`` and ``j-1`` the natural predecessor of ``j``; the
   transition exists only if both pairs were kept (:func:`transition_costs`).
   Natural successors are always present at zero cost. A mirrored sprite is an
   ordinary frame; its natural successor is the mirror of its original's.
   A repeat ``i -> i`` is kept only for a sprite that stands still
   (:func:`drop_moving_repeats`).
6. Saved with :func:`core.io.transition_store.save_transitions` (CSR, with the
   classifier weights and thresholds), plus ``transitions/structure.png``.
"""

import os
import time

import cv2
import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..errors import VideoSpritesError
from ..io.atomic import atomic_write_bytes
from ..io.library import Library, load_library, predecessors, transitions_dir
from ..io.transition_store import save_transitions
from ..progress import check_cancel, report
from .classifier import read_labels, train_default, train_from_labels
from .features import compute_features

__all__ = ["TransitionResult", "find_transitions", "stage1_candidates", "stage2_differences",
           "transition_costs", "drop_moving_repeats", "STILL", "transition_stats", "structure_image", "write_structure_png",
           "labels_path", "predecessors", "STRUCTURE_PNG", "NO_TRANSITIONS"]

STRUCTURE_PNG = "structure.png"
NO_TRANSITIONS = "no transitions: lower strictness or add footage"


def labels_path(library_path):
    """Where a library keeps its labelled pairs: ``LIBRARY/labels.csv``."""
    return os.path.join(os.fspath(library_path), "labels.csv")


class TransitionResult:
    """What :func:`find_transitions` found.

    Attributes
    ----------
    costs : scipy.sparse.csr_matrix
        ``(N, N)`` float32, ``C[i, j]`` the cost of playing ``j`` right after
        ``i``, with explicit zeros for natural successors.
    classifier : core.transitions.classifier.TwoStageClassifier
    stats : dict
        Pairs considered, passed stage 1, kept by stage 2, transitions, mean per
        frame, frames with none, seconds per stage.
    info : dict
        What is written to ``transitions.json``.
    written : bool
        True when it was saved into the library.
    """

    def __init__(self, costs, classifier, stats, info, written):
        self.costs, self.classifier, self.stats, self.info, self.written = costs, classifier, stats, info, written

    def summary_lines(self):
        s = self.stats
        return [
            f"sprites: {s['sprites']}",
            f"pairs considered: {s['pairs_considered']}",
            f"stage 1 passed: {s['stage1_passed']} (rejected {s['stage1_rejection_ratio'] * 100:.3f}%)",
            f"stage 2 kept: {s['stage2_kept']}",
            f"transitions kept: {s['transitions']} (plus {s['natural']} natural successors)",
            f"mean per frame: {s['mean_per_frame']:.2f}",
            f"frames with none: {s['frames_with_none']}",
            "seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in s["seconds"].items()),
        ]


def stage1_candidates(features, stage1, max_candidates=200, block=4096, workers=-1, progress=None, cancel=None):
    """Unordered sprite pairs that pass stage 1, at most ``max_candidates`` per sprite.

    Parameters
    ----------
    features : core.transitions.features.SpriteFeatures
    stage1 : core.transitions.classifier.LinearStage
        Its score is the L1 distance between :meth:`SpriteFeatures.cheap_vectors`.
    max_candidates : int
        Nearest sprites (by stage-1 score) examined per sprite.
    block : int
        Query sprites per k-d tree call.
    workers : int
        Threads for the k-d tree queries (-1: all).

    Returns
    -------
    a, b : ndarray (P,) int64
        Pairs with ``a < b``, sorted.
    capped : int
        Sprites that had ``max_candidates`` candidates or more (more may have
        passed stage 1 but were not examined).
    """
    n = len(features)
    k = int(min(max_candidates, n - 1))
    if k < 1:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), 0
    vec = features.cheap_vectors(stage1.scaled_weights)
    tree = cKDTree(vec)
    radius = stage1.threshold
    if radius < 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), 0
    # The tree's bound is strict (<); nudge it so that score == threshold passes.
    bound = np.nextafter(radius * (1 + 1e-12) + 1e-300, np.inf)
    keys, capped = [], 0
    for start in range(0, n, block):
        check_cancel(cancel)
        stop = min(start + block, n)
        dist, idx = tree.query(vec[start:stop], k=k + 1, p=1, distance_upper_bound=bound, workers=workers)
        capped += int(np.isfinite(dist[:, -1]).sum())
        src = np.broadcast_to(np.arange(start, stop)[:, None], idx.shape)
        ok = (idx < n) & (idx != src) & (dist <= radius)
        i, j = src[ok], idx[ok]
        keys.append(np.minimum(i, j) * n + np.maximum(i, j))
        report(progress, stop / n, f"stage 1 {stop}/{n}")
    keys = np.unique(np.concatenate(keys))
    return keys // n, keys % n, capped


def stage2_differences(features, classifier, a, b, block=32768, progress=None, cancel=None):
    """Visual differences ``D`` of pairs ``(a, b)`` and whether stage 2 keeps them.

    Returns
    -------
    d : ndarray (P,) float64
    kept : ndarray (P,) bool
    """
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    d = np.empty(len(a), np.float64)
    for start in range(0, len(a), block):
        check_cancel(cancel)
        stop = min(start + block, len(a))
        d[start:stop] = classifier.difference(features.pair_features(a[start:stop], b[start:stop]))
        report(progress, stop / max(len(a), 1), f"stage 2 {stop}/{len(a)}")
    return d, d <= classifier.stage2.threshold


def transition_costs(successor, a, b, d):
    """Transition costs by equation 1 from the kept pairs.

    ``C(i -> j) = D(i+1, j) + D(i, j-1)``, defined only where both pairs are
    kept. Every sprite is kept with itself at ``D = 0``. Natural successors are
    always present at cost 0.

    Parameters
    ----------
    successor : ndarray (N,)
        Natural successor per sprite, -1 at the end of a run.
    a, b : ndarray (P,) int
        Kept unordered pairs, ``a != b``, each listed once.
    d : ndarray (P,) float
        Their visual differences ``D(a, b) = D(b, a) >= 0``.

    Returns
    -------
    scipy.sparse.csr_matrix
        ``(N, N)`` float32 with explicit zeros.
    """
    succ = np.asarray(successor, np.int64)
    n = len(succ)
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    d = np.asarray(d, np.float64)
    if not (a.shape == b.shape == d.shape):
        raise ValueError("a, b and d must have the same length")
    if a.size and (np.any(a == b) or np.any(d < 0) or not np.all(np.isfinite(d))):
        raise ValueError("pairs must join distinct sprites with finite non-negative differences")
    pred = predecessors(succ)
    diag = np.arange(n, dtype=np.int64)
    pa = np.concatenate([a, b, diag])
    pb = np.concatenate([b, a, diag])
    pd = np.concatenate([d, d, np.zeros(n)])
    # D(i+1, j): the kept pair (pa, pb) = (i+1, j), so i = pred(pa), j = pb
    m1 = pred[pa] >= 0
    k1 = pred[pa[m1]] * n + pb[m1]
    v1 = pd[m1]
    # D(i, j-1): the kept pair (pa, pb) = (i, j-1), so i = pa, j = succ(pb)
    m2 = succ[pb] >= 0
    k2 = pa[m2] * n + succ[pb[m2]]
    v2 = pd[m2]
    keys, i1, i2 = np.intersect1d(k1, k2, assume_unique=True, return_indices=True)
    cost = v1[i1] + v2[i2]
    src = np.nonzero(succ >= 0)[0]
    natural = src * n + succ[src]
    cost[np.isin(keys, natural, assume_unique=True)] = 0.0
    missing = np.setdiff1d(natural, keys, assume_unique=True)
    if missing.size:
        keys = np.concatenate([keys, missing])
        cost = np.concatenate([cost, np.zeros(missing.size)])
        order = np.argsort(keys, kind="stable")
        keys, cost = keys[order], cost[order]
    rows, cols = keys // n, keys % n
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return sp.csr_matrix((cost.astype(np.float32), cols.astype(np.int32), indptr), shape=(n, n))


#: Metres per frame below which a sprite stands still (as in :mod:`core.costs`: 3 mm/s at 30 fps).
STILL = 1e-4


def drop_moving_repeats(costs, displacement, still=STILL):
    """Remove the repeats ``i -> i`` of sprites that move.

    Playing a moving sprite twice moves the actor twice by the same step
    while the picture stands: a freeze that slides. A repeat is kept only
    where the pose holds still (displacement under ``still`` metres per frame).

    Parameters
    ----------
    costs : scipy.sparse.csr_matrix
        ``(N, N)`` transition costs.
    displacement : array_like (N, 2)
        Ground displacement of each sprite, metres per frame.
    still : float

    Returns
    -------
    costs : scipy.sparse.csr_matrix
        The same matrix without those repeats (explicit zeros kept).
    dropped : int
    """
    disp = np.asarray(displacement, np.float64).reshape(-1, 2)
    if disp.shape[0] != costs.shape[0]:
        raise ValueError(f"{disp.shape[0]} displacements for {costs.shape[0]} sprites")
    rows = np.repeat(np.arange(costs.shape[0]), np.diff(costs.indptr))
    moving = np.hypot(disp[:, 0], disp[:, 1]) >= still
    drop = (rows == costs.indices) & moving[rows]
    if not drop.any():
        return costs, 0
    keep = ~drop
    indptr = np.zeros(costs.shape[0] + 1, np.int64)
    np.cumsum(np.bincount(rows[keep], minlength=costs.shape[0]), out=indptr[1:])
    out = sp.csr_matrix((costs.data[keep], costs.indices[keep], indptr), shape=costs.shape)
    return out, int(drop.sum())


def _natural_mask(costs, successor):
    succ = np.asarray(successor, np.int64)
    rows = np.repeat(np.arange(costs.shape[0]), np.diff(costs.indptr))
    return succ[rows] == costs.indices


def transition_stats(costs, successor):
    """Counts of a transition matrix; natural successors are counted apart.

    Returns
    -------
    dict
        ``transitions`` (not natural), ``natural``, ``mean_per_frame``
        (transitions / N), ``frames_with_none`` (frames with no transition but
        their natural successor), ``self_transitions``.
    """
    n = costs.shape[0]
    natural = _natural_mask(costs, successor)
    rows = np.repeat(np.arange(n), np.diff(costs.indptr))
    other = np.bincount(rows[~natural], minlength=n)
    return {"transitions": int((~natural).sum()), "natural": int(natural.sum()),
            "mean_per_frame": float((~natural).sum() / max(n, 1)),
            "frames_with_none": int((other == 0).sum()),
            "self_transitions": int(np.sum(rows[~natural] == costs.indices[~natural]))}


def structure_image(costs, successor, n_original=None, size=512):
    """A picture of the transition matrix with its counts, BGR ``uint8``.

    Rows are "from", columns "to", binned to at most ``size`` cells a side.
    Colour is the number of transitions in a cell (log scale); natural
    successors are green; a grey line separates mirrored sprites.
    """
    n = costs.shape[0]
    stats = transition_stats(costs, successor)
    natural = _natural_mask(costs, successor)
    rows = np.repeat(np.arange(n), np.diff(costs.indptr))
    bins = int(min(n, size))
    scale = bins / max(n, 1)
    r = np.minimum((rows * scale).astype(np.int64), bins - 1)
    c = np.minimum((costs.indices * scale).astype(np.int64), bins - 1)
    count = np.bincount(r[~natural] * bins + c[~natural], minlength=bins * bins).reshape(bins, bins)
    nat = np.bincount(r[natural] * bins + c[natural], minlength=bins * bins).reshape(bins, bins) > 0
    level = np.log1p(count) / np.log1p(max(count.max(), 1))
    img = cv2.applyColorMap(np.round(level * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)
    img[count == 0] = (24, 24, 24)
    img[nat & (count == 0)] = (60, 200, 60)
    img = cv2.resize(img, (size, size), interpolation=cv2.INTER_NEAREST)
    if n_original and 0 < n_original < n:
        m = int(round(n_original / n * size))
        img[m, :] = img[:, m] = (128, 128, 128)
    lines = [f"{n} sprites   transitions kept: {stats['transitions']}   natural: {stats['natural']}",
             f"mean per frame: {stats['mean_per_frame']:.2f}   frames with none: {stats['frames_with_none']}",
             "rows: from frame i, columns: to frame j; green: natural successor"]
    header = np.full((22 * len(lines) + 8, size, 3), 255, np.uint8)
    for k, text in enumerate(lines):
        cv2.putText(header, text, (6, 20 + 22 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([header, img])


def write_structure_png(library_path, costs, successor, n_original=None, size=512):
    """Write :func:`structure_image` to ``LIBRARY/transitions/structure.png`` atomically; returns the path."""
    ok, png = cv2.imencode(".png", structure_image(costs, successor, n_original, size))
    if not ok:
        raise VideoSpritesError("could not encode the transition structure picture")
    path = os.path.join(transitions_dir(library_path), STRUCTURE_PNG)
    atomic_write_bytes(path, png.tobytes())
    return path


def _open(library):
    if isinstance(library, Library):
        return library
    return load_library(library)


def find_transitions(library, labels=None, strictness=1.0, seed=0, small=16, max_candidates=200,
                     n_train=5000, stage1_recall=0.99, write=True, labels_optional=False, align="vertical",
                     progress=None, cancel=None):
    """Find the transitions of a library and (by default) save them into it.

    Parameters
    ----------
    library : str or core.io.library.Library
        Library folder or loaded library.
    labels : str or ndarray (L, 3), optional
        Labelled pairs (a CSV path, see :func:`core.transitions.classifier.read_labels`, or
        rows ``i, j, acceptable``). Without them the classifier is learned
        from the footage (:func:`core.classifier.train_default`).
    strictness : float
        Higher keeps fewer transitions; 1 is the learned boundary.
    seed : int
        Seeds the training pairs; same inputs and seed, same result.
    small : int
        Longest side of the stage-2 raster, pixels.
    max_candidates : int
        Stage-1 candidates examined per sprite (bounds memory at ``N * k``).
    n_train : int
        Training pairs of each class for the default classifier and calibration.
    stage1_recall : float
        Fraction of stage-2 accepts that stage 1 must pass on the calibration pairs.
    write : bool
        Save into the library (``transitions/``, plus ``structure.png``).
    labels_optional : bool
        When the labels hold fewer than 2 pairs of either answer, learn from
        the footage instead of failing (for labels found beside the library
        rather than asked for).
    align : bool or "vertical"
        How sprites are aligned on the stage-2 raster (see
        :func:`core.transitions.features.compute_features`). ``"vertical"`` by default:
        the library's billboards already stand on their ground point, and
        where the body sits over the feet is part of the pose. On synthetic
        footage with gait-phase truth, full centroid alignment found 0.48 of
        the near-perfect cuts where vertical alignment finds 0.59 (seed 1, at
        the same precision); without any alignment, silhouette twins of the
        walk cycle pass at higher strictness.
    progress, cancel : callable, optional
        See :mod:`core.progress`.

    Returns
    -------
    TransitionResult

    Raises
    ------
    VideoSpritesError
        Missing, corrupt or old-version library; bad labels; or no transitions
        besides the natural successors (nothing is written then).
    Cancelled
        When ``cancel`` asked to stop (nothing is written).
    """
    if not np.isfinite(strictness) or strictness <= 0:
        raise VideoSpritesError(f"strictness must be a positive number, got {strictness}")
    if int(max_candidates) < 1:
        raise VideoSpritesError(f"max candidates must be at least 1, got {max_candidates}")
    lib = _open(library)
    n = len(lib)
    if n < 2:
        raise VideoSpritesError(f"sprite library {lib.path} holds {n} sprite(s); transitions need at least 2")
    successor = np.asarray(lib.successor, np.int64)
    labels, label_source, labels_ignored = _labels(labels, labels_optional, n)
    run = _Pipeline(progress, cancel)
    feats = run.stage("features", compute_features, lib, small=small, align=align, progress=run.bar(0.0, 0.3),
                      cancel=cancel)
    check_cancel(cancel)
    report(progress, 0.3, "training")
    if labels is None:
        clf = run.stage("training", train_default, feats, successor, strictness, seed, n_train, stage1_recall)
    else:
        clf = run.stage("training", train_from_labels, feats, labels, successor, strictness, seed, n_train,
                        stage1_recall, source=label_source or "labels")
    a, b, capped = run.stage("stage1", stage1_candidates, feats, clf.stage1, max_candidates,
                             progress=run.bar(0.35, 0.5), cancel=cancel)
    d, kept = run.stage("stage2", stage2_differences, feats, clf, a, b, progress=run.bar(0.5, 0.9), cancel=cancel)
    check_cancel(cancel)
    report(progress, 0.9, "equation 1")
    costs, dropped_repeats = run.stage("costs", lambda: drop_moving_repeats(
        transition_costs(successor, a[kept], b[kept], d[kept]), lib.displacement))
    considered = n * (n - 1) // 2
    stats = {"sprites": int(n), "pairs_considered": int(considered), "stage1_passed": int(len(a)),
             "stage1_rejection_ratio": float(1.0 - len(a) / considered),
             "stage1_capped_sprites": int(capped), "stage2_kept": int(kept.sum()),
             "moving_repeats_dropped": int(dropped_repeats)}
    stats.update(transition_stats(costs, successor))
    stats["seconds"] = {k: round(v, 4) for k, v in run.seconds.items()}
    info = {"classifier": clf.to_json(), "stats": stats,
            "params": {"strictness": float(strictness), "seed": int(seed), "small_raster": list(feats.small_shape),
                       "align": align,
                       "max_candidates": int(max_candidates), "n_train": int(n_train),
                       "stage1_recall": float(stage1_recall), "labels": label_source,
                       "labels_ignored": labels_ignored,
                       "labelled_pairs": None if labels is None else int(len(labels))},
            "library": {"path": lib.path, "source_sha256": (lib.manifest.get("source") or {}).get("sha256")}}
    if stats["transitions"] == 0:
        raise VideoSpritesError(f"{NO_TRANSITIONS} (library {lib.path}, strictness {strictness:g}; "
                                "nothing was written)")
    if write:
        check_cancel(cancel)
        report(progress, 0.95, "writing")
        save_transitions(lib.path, costs, info)
        write_structure_png(lib.path, costs, successor, len(lib) // 2 if lib.manifest.get("mirrored") else None)
    report(progress, 1.0, "done")
    return TransitionResult(costs, clf, stats, info, bool(write))


def _labels(labels, labels_optional, n):
    """``(labels or None, their file or None, why they were ignored or None)``."""
    label_source, labels_ignored = None, None
    if labels is not None and not isinstance(labels, np.ndarray):
        label_source = os.fspath(labels)
        labels = read_labels(label_source, n)
    if labels is not None and labels_optional:
        ok = np.asarray(labels, np.int64).reshape(-1, 3)[:, 2].astype(bool)
        if ok.sum() < 2 or (~ok).sum() < 2:
            labels_ignored = (f"{label_source or 'labels'}: {int(ok.sum())} acceptable and {int((~ok).sum())} "
                              "unacceptable pairs, 2 of each needed; learned from the footage instead")
            labels, label_source = None, None
    return labels, label_source, labels_ignored


class _Pipeline:
    """The stages of :func:`find_transitions`, each timed, on shares of one progress bar."""

    def __init__(self, progress, cancel):
        self.progress, self.cancel = progress, cancel
        self.seconds = {}

    def bar(self, lo, hi):
        progress = self.progress
        return None if progress is None else (lambda f, m="": progress(lo + (hi - lo) * f, m))

    def stage(self, name, fn, *args, **kwargs):
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        self.seconds[name] = time.perf_counter() - t
        return out
