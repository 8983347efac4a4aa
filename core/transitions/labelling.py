"""Labelling sprite pairs for the transition classifier (active learning).

A person judges one pair ``(a, b)`` at a time: may ``b`` stand in for ``a`` at
a cut? The pair is shown as it plays across the cut it enables,
``a -> b+1``, i.e. the four frames ``i, i+1 | j-1, j`` with ``i = a`` and
``j = b + 1`` (:func:`cut_strip`). The next pair offered is the one the
current classifier is least sure of: ``|D(a, b) - threshold|`` smallest among
stage-1 candidates of a random sample of sprites (:func:`least_certain_pairs`).

:class:`LabelSession` keeps the features, the classifier and the labels of one
library in memory; the Blender operators are thin wrappers around it. Labels
are saved as ``LIBRARY/labels.csv`` (:func:`core.transitions.classifier.write_labels`),
where ``find_transitions`` and the ``transitions`` command pick them up.
"""

import os

import numpy as np
from scipy.spatial import cKDTree

from ..errors import VideoSpritesError
from ..io.library import Library, load_library
from .classifier import read_labels, train_default, train_from_labels, write_labels
from .features import compute_features
from .find import labels_path, predecessors

__all__ = ["least_certain_pairs", "cut_strip", "set_label", "LabelSession"]


def least_certain_pairs(features, classifier, successor, labelled=None, count=1, sample=2048,
                        neighbours=32, seed=0):
    """Pairs whose stage-2 score lies closest to the stage-2 threshold.

    Candidates are the ``neighbours`` nearest sprites (stage-1 metric) of
    ``sample`` randomly chosen sprites, so the
    cost does not grow with the library. Pairs of a sprite with itself or with
    its natural neighbours, and pairs already labelled, are skipped.

    Parameters
    ----------
    features : core.transitions.features.SpriteFeatures
    classifier : core.transitions.classifier.TwoStageClassifier
    successor : ndarray (N,)
    labelled : ndarray (L, 2) or (L, 3), optional
        Pairs already labelled (or otherwise not to offer).
    count : int or None
        How many pairs to return (None: all candidates).
    sample, neighbours : int
        Sprites sampled and neighbours examined per sprite.
    seed : int

    Returns
    -------
    pairs : ndarray (M, 2) int64
        At most ``count`` pairs, least certain first.
    margin : ndarray (M,)
        ``D - threshold`` for each (negative: currently accepted).
    """
    n = len(features)
    succ = np.asarray(successor, np.int64)
    rng = np.random.default_rng(seed)
    src = np.sort(rng.choice(n, min(sample, n), replace=False))
    vec = features.cheap_vectors(classifier.stage1.scaled_weights)
    k = int(min(neighbours, n - 1))
    if k < 1:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    # No radius: the nearest sprites straddle the threshold however strict it is
    # (within twice the stage-1 threshold, a walk cycle offered only matching
    # poses once the default threshold fitted the footage, issue 13).
    dist, idx = cKDTree(vec).query(vec[src], k=k + 1, p=1)
    a = np.broadcast_to(src[:, None], idx.shape)
    ok = (idx < n) & (idx != a)
    a, b = a[ok], idx[ok]
    a, b = np.minimum(a, b), np.maximum(a, b)
    keys = np.unique(a * n + b)
    a, b = keys // n, keys % n
    skip = (succ[a] == b) | (succ[b] == a)
    if labelled is not None and len(labelled):
        lab = np.asarray(labelled, np.int64)
        done = np.minimum(lab[:, 0], lab[:, 1]) * n + np.maximum(lab[:, 0], lab[:, 1])
        skip |= np.isin(keys, done)
    a, b = a[~skip], b[~skip]
    if len(a) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    margin = classifier.difference(features.pair_features(a, b)) - classifier.stage2.threshold
    order = np.argsort(np.abs(margin), kind="stable")[:count]
    return np.stack([a[order], b[order]], axis=1), margin[order]


def cut_strip(library, a, b, gap=6, background=(96, 96, 96)):
    """The four frames ``a, a+1 | b, b+1``: the pair ``(a, b)`` across the cut ``a -> b+1``.

    Missing natural successors are drawn as empty (background) tiles.

    Parameters
    ----------
    library : core.io.library.Library
    a, b : int
        The pair.
    gap : int
        Pixels between the two halves (a white bar).
    background : tuple of int
        RGB behind the sprites.

    Returns
    -------
    ndarray (H, 4 * W + gap, 4) uint8
        Opaque RGBA, top row first.
    """
    n = len(library)
    if not (0 <= a < n and 0 <= b < n):
        raise VideoSpritesError(f"pair {a},{b} names a sprite outside 0..{n - 1}")
    succ = np.asarray(library.successor)
    h, w = int(library.raster["height"]), int(library.raster["width"])
    bg = np.asarray(background, np.float32)

    def tile(k):
        out = np.empty((h, w, 4), np.uint8)
        out[..., 3] = 255
        if k < 0:
            out[..., :3] = bg.astype(np.uint8)
            return out
        rgba = np.asarray(library.rgba[k], np.float32)
        alpha = rgba[..., 3:] / 255.0
        out[..., :3] = np.round(rgba[..., :3] * alpha + bg * (1 - alpha)).astype(np.uint8)
        return out

    bar = np.full((h, gap, 4), 255, np.uint8)
    return np.concatenate([tile(a), tile(int(succ[a])), bar, tile(b), tile(int(succ[b]))], axis=1)


def set_label(labels, a, b, acceptable):
    """``labels`` with the pair ``(a, b)`` (either order) set to ``acceptable``."""
    labels = np.asarray(labels, np.int64).reshape(-1, 3)
    same = ((labels[:, 0] == a) & (labels[:, 1] == b)) | ((labels[:, 0] == b) & (labels[:, 1] == a))
    return np.concatenate([labels[~same], [[int(a), int(b), 1 if acceptable else 0]]])


class LabelSession:
    """One library's labelling state: features, classifier, labels, the pair on show.

    Parameters
    ----------
    library : str or core.io.library.Library
    strictness : float
    seed : int
    progress, cancel : callable, optional
        For computing the features (see :mod:`core.progress`).
    """

    def __init__(self, library, strictness=1.0, seed=0, progress=None, cancel=None):
        self.library = library if isinstance(library, Library) else load_library(library)
        self.strictness = float(strictness)
        self.seed = int(seed)
        self.successor = np.asarray(self.library.successor, np.int64)
        self.predecessor = predecessors(self.successor)
        # Compare sprites exactly as Find Transitions does.
        self.features = compute_features(self.library, align="vertical", progress=progress, cancel=cancel)
        self.path = labels_path(self.library.path)
        n = len(self.library)
        self.labels = read_labels(self.path, n) if os.path.isfile(self.path) else np.zeros((0, 3), np.int64)
        self.current = None
        self.margin = None
        self.skipped = np.zeros((0, 2), np.int64)
        self._round = 0
        self.retrain()

    @property
    def counts(self):
        """(acceptable, unacceptable) labels so far."""
        y = self.labels[:, 2].astype(bool)
        return int(y.sum()), int((~y).sum())

    @property
    def trained_on_labels(self):
        """True once there are at least 2 labels of each class (else the default classifier is used)."""
        acc, rej = self.counts
        return acc >= 2 and rej >= 2

    def retrain(self, cv=False):
        """Fit the classifier to the labels (the default classifier while a class has < 2).

        ``cv`` also reports the cross-validated accuracy (slower).
        """
        # a lighter stage-1 calibration than find_transitions': here the
        # classifier only ranks pairs to show
        if self.trained_on_labels:
            self.classifier = train_from_labels(self.features, self.labels, self.successor, self.strictness,
                                                self.seed, source=self.path, cv=cv, calibration_pairs=20000)
        else:
            self.classifier = train_default(self.features, self.successor, self.strictness, self.seed, cv=cv,
                                            calibration_pairs=20000)
        return self.classifier

    def next_pair(self):
        """Choose the next unlabelled pair to show; returns ``(a, b)`` or None.

        Normally the least certain pair. Until both classes have two labels
        (a classifier needs both), every other pair is the most clearly
        acceptable or unacceptable candidate of the class still missing.
        """
        self._round += 1
        seen = np.concatenate([self.labels[:, :2], self.skipped])
        pairs, margin = least_certain_pairs(self.features, self.classifier, self.successor, seen,
                                            count=None if not self.trained_on_labels else 1,
                                            seed=self.seed + self._round)
        if len(pairs) == 0:
            self.current, self.margin = None, None
            return None
        pick = 0
        acc, rej = self.counts
        if not self.trained_on_labels and self._round % 2 == 0:
            pick = int(np.argmin(margin)) if acc < 2 else int(np.argmax(margin))
        self.current, self.margin = (int(pairs[pick, 0]), int(pairs[pick, 1])), float(margin[pick])
        return self.current

    def strip(self):
        """:func:`cut_strip` of the current pair."""
        if self.current is None:
            raise VideoSpritesError("no pair to show; choose the next pair first")
        return cut_strip(self.library, *self.current)

    def label(self, acceptable, save=True):
        """Label the current pair, save, and move to the next one; returns the next pair."""
        if self.current is None:
            raise VideoSpritesError("no pair is on show to label")
        self.labels = set_label(self.labels, *self.current, acceptable)
        if save:
            self.save()
        return self.next_pair()

    def skip(self):
        """Show another pair; the current one is not offered again this session."""
        if self.current is not None:
            self.skipped = np.concatenate([self.skipped, [self.current]])
        return self.next_pair()

    def save(self):
        """Write ``LIBRARY/labels.csv`` atomically; returns its path."""
        write_labels(self.path, self.labels)
        return self.path
