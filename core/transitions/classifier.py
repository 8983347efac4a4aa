"""The two-stage linear classifier of sprite pairs (Section 3), its training and labels.

A pair ``(i, j)`` of sprites is *acceptable* when one may stand in for the
other at a cut. Each stage is a linear function of normalized difference
features (:mod:`core.transitions.features`)::

    score(f) = sum_k w_k * f_k / scale_k        accept when score <= threshold

Stage 1 uses the four cheap features, stage 2 all six. The weights are fitted
by L2-regularized logistic regression (class-balanced, SciPy L-BFGS-B) with
``w >= 0``: every feature is a difference, so more difference must never make
a pair more acceptable. With non-negative weights and non-negative features the
stage-2 score is itself non-negative and zero for identical sprites, and it is
the visual difference ``D(i, j)`` of the paper. The fitted intercept ``b`` is
the decision boundary (``P(acceptable) = 1/2`` where ``score = b``).

Thresholds:

- stage 2, with labels: ``b2 / strictness``; ``strictness`` 1 is the boundary
  learned from the labels.
- stage 2, without labels: :func:`footage_threshold` divided by
  ``strictness``: the geometric mean of ``1.25 * median D(k, k+1)`` over the
  natural successor pairs (a typical frame step) and of the 1% quantile of
  ``D`` over random pairs (how alike the library's most alike sprites are).
  A frame step alone is too loose where poses change a lot from frame to
  frame and too strict where the subject is slow; the near-duplicate level
  alone is the reverse. (The logistic boundary between successors and random
  pairs lies about three typical steps out on real footage: too loose.)
- stage 1: chosen so that stage 1 passes a fraction ``stage1_recall`` (0.99)
  of the random calibration pairs (200,000) that stage 2 accepts. Stage 1
  only saves time; it should lose almost nothing that stage 2 would keep.

Training:

- :func:`train_from_labels`: pairs labelled by a person (``i,j,acceptable`` CSV,
  :func:`read_labels`), as in the paper.
- :func:`train_default`: no labels. Natural successors (contiguous footage
  frames, the most similar quarter of them by the sum of the scaled features)
  are known-good pairs; random pairs are the other class. The fit gives the
  weights; the threshold is :func:`footage_threshold`.

Both report a stratified k-fold cross-validated accuracy.
"""

import csv
import io
import os

import numpy as np
from scipy.optimize import minimize

from ..errors import VideoSpritesError
from ..io.atomic import atomic_write_bytes
from .features import CHEAP_FEATURES, FEATURE_NAMES

__all__ = ["LinearStage", "TwoStageClassifier", "fit_logistic", "cross_validate", "sample_default_pairs",
           "footage_threshold", "REFERENCE_STEPS", "REFERENCE_QUANTILE", "train_default", "train_from_labels", "read_labels", "write_labels", "LABELS_HEADER"]

LABELS_HEADER = ("i", "j", "acceptable")
_TRUE = {"1", "true", "yes", "y", "accept", "accepted", "acceptable"}
_FALSE = {"0", "false", "no", "n", "reject", "rejected", "unacceptable"}


class LinearStage:
    """One linear stage: ``score = (features / scale) @ weights``, accept if ``<= threshold``.

    Parameters
    ----------
    weights, scale : array_like (k,)
        Non-negative weights; positive feature scales.
    threshold : float
        Acceptance threshold on the score.
    bias : float
        The fitted logistic intercept (the learned boundary before strictness).
    """

    def __init__(self, weights, scale, threshold, bias):
        self.weights = np.asarray(weights, np.float64).ravel()
        self.scale = np.asarray(scale, np.float64).ravel()
        self.threshold = float(threshold)
        self.bias = float(bias)
        if self.weights.shape != self.scale.shape:
            raise ValueError("weights and scale differ in length")
        if np.any(self.weights < 0) or np.any(self.scale <= 0):
            raise ValueError("weights must be non-negative and scales positive")

    @property
    def scaled_weights(self):
        """``weights / scale``: the weights on raw (unnormalized) features."""
        return self.weights / self.scale

    def score(self, features):
        """Scores of raw difference features ``(P, k)``."""
        return np.einsum("pk,k->p", np.asarray(features, np.float64), self.scaled_weights)

    def accept(self, features):
        """Boolean acceptance of raw difference features ``(P, k)``."""
        return self.score(features) <= self.threshold

    def probability(self, features):
        """Logistic probability that the pairs are acceptable."""
        return 1.0 / (1.0 + np.exp(np.clip(self.score(features) - self.bias, -60, 60)))

    def to_json(self):
        return {"weights": self.weights.tolist(), "scale": self.scale.tolist(),
                "threshold": self.threshold, "bias": self.bias}

    @classmethod
    def from_json(cls, d):
        return cls(d["weights"], d["scale"], d["threshold"], d["bias"])


class TwoStageClassifier:
    """Stage 1 on the cheap features, stage 2 on all six; see the module docstring.

    Attributes
    ----------
    stage1, stage2 : LinearStage
    strictness : float
    info : dict
        How it was trained: ``source`` ("labels" or "default"), counts,
        cross-validated accuracy, stage-1 recall.
    """

    def __init__(self, stage1, stage2, strictness, info=None):
        if len(stage1.weights) != CHEAP_FEATURES or len(stage2.weights) != len(FEATURE_NAMES):
            raise ValueError("stage 1 takes 4 features and stage 2 takes 6")
        self.stage1, self.stage2 = stage1, stage2
        self.strictness = float(strictness)
        self.info = dict(info or {})

    def difference(self, features):
        """Visual difference ``D`` (the stage-2 score) of raw six-feature rows."""
        return self.stage2.score(features)

    def accept(self, features):
        """Both stages accept, for raw six-feature rows ``(P, 6)``."""
        features = np.asarray(features, np.float64)
        return self.stage1.accept(features[:, :CHEAP_FEATURES]) & self.stage2.accept(features)

    def to_json(self):
        return {"features": list(FEATURE_NAMES), "strictness": self.strictness,
                "stage1": self.stage1.to_json(), "stage2": self.stage2.to_json(), "training": self.info}

    @classmethod
    def from_json(cls, d):
        return cls(LinearStage.from_json(d["stage1"]), LinearStage.from_json(d["stage2"]),
                   d["strictness"], d.get("training"))


def fit_logistic(x, y, l2=0.03):
    """Class-balanced logistic regression ``P(y=1) = sigmoid(b - x @ w)`` with ``w >= 0``.

    Parameters
    ----------
    x : ndarray (P, k)
        Normalized non-negative features.
    y : ndarray (P,) bool
        True for acceptable pairs.
    l2 : float
        L2 penalty on ``w``.

    Returns
    -------
    w : ndarray (k,)
    b : float
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, bool)
    if x.ndim != 2 or len(x) != len(y):
        raise ValueError("x must be (P, k) and y (P,)")
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        raise ValueError("need both acceptable and unacceptable pairs")
    weight = np.where(y, 0.5 / n_pos, 0.5 / n_neg)
    sign = np.where(y, 1.0, -1.0)
    k = x.shape[1]

    # einsum rather than BLAS: for these skinny products a threaded BLAS costs
    # more in start-up than the arithmetic (10x slower on a busy machine).
    def loss(theta):
        w, b = theta[:k], theta[k]
        margin = sign * (b - np.einsum("pk,k->p", x, w))
        # log(1 + exp(-m)) and its derivative, stable for large |m|
        lo = np.logaddexp(0.0, -margin)
        g = -weight * sign / (1.0 + np.exp(np.clip(margin, -60, 60)))
        grad_w = -np.einsum("pk,p->k", x, g) + l2 * w
        return float(np.sum(weight * lo) + 0.5 * l2 * np.sum(w * w)), np.append(grad_w, g.sum())

    theta0 = np.append(np.full(k, 1.0 / k), 1.0)
    bounds = [(0.0, None)] * k + [(None, None)]
    res = minimize(loss, theta0, jac=True, method="L-BFGS-B", bounds=bounds,
                   options={"maxiter": 300})
    return np.maximum(res.x[:k], 0.0), float(res.x[k])


def cross_validate(x, y, folds=5, seed=0, l2=0.03, max_rows=4000):
    """Stratified ``folds``-fold accuracy of :func:`fit_logistic` at its own boundary.

    At most ``max_rows`` rows (a seeded random subset) take part.

    Returns
    -------
    float or None
        Mean accuracy over folds (fewer folds when a class has fewer than
        ``folds`` rows; None when it has fewer than 2).
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, bool)
    rng = np.random.default_rng(seed)
    if len(y) > max_rows:
        pick = np.sort(rng.choice(len(y), max_rows, replace=False))
        x, y = x[pick], y[pick]
    # few labels: as many folds as the smaller class allows
    folds = int(min(folds, y.sum(), (~y).sum()))
    if folds < 2:
        return None
    fold = np.empty(len(y), np.int64)
    for cls in (True, False):
        idx = np.nonzero(y == cls)[0]
        fold[rng.permutation(idx)] = np.arange(len(idx)) % folds
    correct = 0
    for f in range(folds):
        test = fold == f
        w, b = fit_logistic(x[~test], y[~test], l2)
        correct += int(np.sum((np.einsum("pk,k->p", x[test], w) <= b) == y[test]))
    return correct / len(y)


def _scale(features):
    """Per-feature scale: the mean difference over random pairs (1 where that is 0)."""
    s = np.asarray(features, np.float64).mean(axis=0)
    return np.where(s > 1e-12, s, 1.0)


def sample_default_pairs(successor, n_pairs=5000, seed=0):
    """Known-good pairs (natural successors) and random pairs for default training.

    Parameters
    ----------
    successor : ndarray (N,)
        Natural successor per sprite, -1 at the end of a run.
    n_pairs : int
        At most this many of each kind.
    seed : int

    Returns
    -------
    good : ndarray (P, 2) int64
    random : ndarray (Q, 2) int64
        Distinct sprites, neither the same nor natural neighbours.
    """
    successor = np.asarray(successor, np.int64)
    n = len(successor)
    rng = np.random.default_rng(seed)
    src = np.nonzero(successor >= 0)[0]
    if len(src) > n_pairs:
        src = np.sort(rng.choice(src, n_pairs, replace=False))
    good = np.stack([src, successor[src]], axis=1)
    if n < 2:
        return good, np.zeros((0, 2), np.int64)
    i = rng.integers(0, n, size=2 * n_pairs)
    j = rng.integers(0, n, size=2 * n_pairs)
    ok = (i != j) & (successor[i] != j) & (successor[j] != i)
    rand = np.stack([i[ok], j[ok]], axis=1)[:n_pairs]
    return good, rand


def _stage1_threshold(s1_scores, accepted2, recall, fallback):
    if accepted2.sum() == 0:
        return fallback
    return float(np.quantile(s1_scores[accepted2], recall))


def _calibration_features(features, successor, n_pairs, seed):
    """Features of random pairs: an unbiased sample of what stage 1 must pass."""
    _, rand = sample_default_pairs(successor, n_pairs, seed + 7919)
    return features.pair_features(rand[:, 0], rand[:, 1])


#: Without labels, the frame-step scale: this many typical frame-to-frame steps (at strictness 1).
REFERENCE_STEPS = 1.25
#: Without labels, the near-duplicate scale: this quantile of the differences of random pairs.
REFERENCE_QUANTILE = 0.01


def footage_threshold(steps, random, strictness=1.0):
    """The default stage-2 threshold from the footage's own differences.

    The geometric mean of two scales of the footage, divided by ``strictness``:
    ``REFERENCE_STEPS`` (1.25) times the median difference of one frame to the
    next (``steps``), and the ``REFERENCE_QUANTILE`` (1%) quantile of the
    differences of random pairs (``random``: how alike the most alike sprites
    of the library are). Either alone fails on one kind of footage: where poses
    change a lot from one frame to the next (a walk cycle with every second
    pose dropped) a frame step is as large as a change of pose, and let wrong
    poses in (precision 0.75); where the animal is slow (a mouse, 30 fps) a
    frame step is tiny and left 36% of the sprites without a transition. The
    geometric mean is scale-free and lies between them on both (see
    ``docs/transitions.md``).

    Parameters
    ----------
    steps : array_like
        ``D`` of natural successor pairs.
    random : array_like
        ``D`` of random pairs.
    strictness : float

    Returns
    -------
    threshold : float
    info : dict
        Both scales, recorded with the classifier.
    """
    strictness = _check_strictness(strictness)
    steps = np.asarray(steps, np.float64)
    random = np.asarray(random, np.float64)
    if steps.size == 0:
        raise ValueError("need the differences of some natural successor pairs")
    step = REFERENCE_STEPS * float(np.median(steps))
    near = float(np.quantile(random, REFERENCE_QUANTILE)) if random.size else step
    threshold = float(np.sqrt(max(step, 0.0) * max(near, 0.0))) / float(strictness)
    return threshold, {"threshold_rule": "geometric mean of frame-step and near-duplicate scales",
                       "frame_step_scale": step, "near_duplicate_scale": near,
                       "near_duplicate_quantile": REFERENCE_QUANTILE}


def _build(x_train, y_train, x_calib, scale, strictness, recall, l2, info, seed, cv=True, reference=None,
           x_extra=None):
    xn = x_train / scale
    w2, b2 = fit_logistic(xn, y_train, l2)
    w1, b1 = fit_logistic(xn[:, :CHEAP_FEATURES], y_train, l2)
    stage2 = LinearStage(w2, scale, b2 / strictness, b2)
    extra = {}
    if reference is not None:
        stage2.threshold, extra = footage_threshold(stage2.score(reference), stage2.score(x_calib), strictness)
    stage1 = LinearStage(w1, scale[:CHEAP_FEATURES], b1 / strictness, b1)
    # Random pairs stage 2 accepts are the pairs the search must find; while
    # too few of them are accepted, the training pairs stand in.
    if x_extra is not None and stage2.accept(x_calib).sum() < 20:
        x_calib = np.concatenate([x_calib, x_extra])
    accepted2 = stage2.accept(x_calib)
    s1 = stage1.score(x_calib[:, :CHEAP_FEATURES])
    stage1.threshold = _stage1_threshold(s1, accepted2, recall, stage1.threshold)
    info = dict(info)
    info.update(extra)
    info.update(
        cv_accuracy=cross_validate(xn, y_train, seed=seed, l2=l2) if cv else None,
        cv_accuracy_stage1=cross_validate(xn[:, :CHEAP_FEATURES], y_train, seed=seed, l2=l2) if cv else None,
        calibration_pairs=int(len(x_calib)), calibration_accepted=int(accepted2.sum()),
        stage1_recall=float(np.mean(s1[accepted2] <= stage1.threshold)) if accepted2.any() else None,
        stage1_recall_target=float(recall), l2=float(l2))
    return TwoStageClassifier(stage1, stage2, strictness, info)


def _check_strictness(strictness):
    strictness = float(strictness)
    if not np.isfinite(strictness) or strictness <= 0:
        raise VideoSpritesError(f"strictness must be a positive number, got {strictness}")
    return strictness


def train_default(features, successor, strictness=1.0, seed=0, n_pairs=5000, stage1_recall=0.99, l2=0.03,
                  good_quantile=0.25, cv=True, calibration_pairs=200000):
    """Learn a classifier from the footage itself, without labels.

    Parameters
    ----------
    features : core.transitions.features.SpriteFeatures
    successor : ndarray (N,)
        Natural successors of the library.
    strictness : float
        Higher keeps fewer pairs (stage-2 threshold: :func:`footage_threshold`
        divided by ``strictness``).
    seed : int
        Seeds the random pairs and the cross-validation folds.
    n_pairs : int
        Pairs of each class used.
    stage1_recall : float
        Fraction of stage-2-accepted calibration pairs stage 1 must pass.
    l2 : float
        L2 penalty of the logistic regressions.
    good_quantile : float
        Fraction of natural successor pairs, the most similar ones (by the
        sum of the scaled features), taken as known-good.
    cv : bool
        Report 5-fold cross-validated accuracy (``info["cv_accuracy"]``).
    calibration_pairs : int
        Random pairs on which the stage-1 threshold is calibrated.

    Returns
    -------
    TwoStageClassifier

    Raises
    ------
    VideoSpritesError
        When the library has too few natural successors to learn from.
    """
    strictness = _check_strictness(strictness)
    good, rand = sample_default_pairs(successor, n_pairs, seed)
    if len(good) < 10 or len(rand) < 10:
        raise VideoSpritesError(f"only {len(good)} natural successor pairs and {len(rand)} random pairs: "
                                "too few to learn transitions from; add footage or give labelled pairs")
    x = features.pair_features(np.r_[good[:, 0], rand[:, 0]], np.r_[good[:, 1], rand[:, 1]])
    y = np.r_[np.ones(len(good), bool), np.zeros(len(rand), bool)]
    scale = _scale(x[~y])
    # Footage has jerky moments too (fast motion, extraction glitches, cuts):
    # learn a first direction from all successors, then keep the smoother
    # ``good_quantile`` of them as the known-good class.
    #
    # The first direction weighs every (scaled) feature alike. A fitted one
    # may rest on one feature that tells successors from random pairs on its
    # own (velocity, where the subject walks both ways), and the smoother half
    # by that feature says nothing of the pose: on a walk cycle with turns it
    # gave D = velocity only, and the cheapest transition of a sprite led to
    # the right pose 28% of the time (99.7% with equal first weights and the
    # smoothest quarter).
    score = np.einsum("pk->p", x[y] / scale)
    smooth = score <= np.quantile(score, good_quantile)
    keep = np.r_[smooth, np.ones(len(rand), bool)]
    info = {"source": "default", "good_pairs": int(smooth.sum()), "successor_pairs": int(len(good)),
            "good_quantile": float(good_quantile), "random_pairs": int(len(rand)), "seed": int(seed)}
    calib = _calibration_features(features, successor, calibration_pairs, seed)
    return _build(x[keep], y[keep], calib, scale, strictness, stage1_recall, l2, info, seed, cv, reference=x[y],
                  x_extra=x)


def train_from_labels(features, labels, successor, strictness=1.0, seed=0, n_pairs=5000,
                      stage1_recall=0.99, l2=0.03, source=None, cv=True, calibration_pairs=200000):
    """Learn a classifier from labelled pairs.

    Parameters
    ----------
    features : core.transitions.features.SpriteFeatures
    labels : ndarray (L, 3) int
        Rows ``i, j, acceptable`` (see :func:`read_labels`).
    successor : ndarray (N,)
        Natural successors; with random pairs they set the feature scales and
        calibrate stage 1.
    strictness, seed, n_pairs, stage1_recall, l2
        As in :func:`train_default`.
    source : str, optional
        Where the labels came from (recorded).
    cv : bool
        Report 5-fold cross-validated accuracy on the labels.
    calibration_pairs : int
        Random pairs on which the stage-1 threshold is calibrated.

    Returns
    -------
    TwoStageClassifier

    Raises
    ------
    VideoSpritesError
        When the labels lack one of the two classes or name unknown sprites.
    """
    strictness = _check_strictness(strictness)
    labels = np.asarray(labels, np.int64).reshape(-1, 3)
    n = len(features)
    bad = (labels[:, :2] < 0) | (labels[:, :2] >= n)
    if bad.any():
        row = int(np.nonzero(bad.any(axis=1))[0][0])
        raise VideoSpritesError(f"labelled pair {labels[row, 0]},{labels[row, 1]} names a sprite outside "
                                f"0..{n - 1}" + (f" ({source})" if source else ""))
    y = labels[:, 2].astype(bool)
    if y.sum() < 2 or (~y).sum() < 2:
        raise VideoSpritesError(f"labels{' in ' + source if source else ''} need at least 2 acceptable and "
                                f"2 unacceptable pairs (have {int(y.sum())} and {int((~y).sum())})")
    x = features.pair_features(labels[:, 0], labels[:, 1])
    good, rand = sample_default_pairs(successor, n_pairs, seed)
    calib = features.pair_features(np.r_[good[:, 0], rand[:, 0]], np.r_[good[:, 1], rand[:, 1]])
    scale = _scale(calib[len(good):]) if len(rand) else _scale(x)
    info = {"source": "labels", "labels": source, "acceptable": int(y.sum()),
            "unacceptable": int((~y).sum()), "seed": int(seed)}
    pool = _calibration_features(features, successor, calibration_pairs, seed)
    return _build(x, y, pool, scale, strictness, stage1_recall, l2, info, seed, cv,
                  x_extra=np.concatenate([calib, x]))


def read_labels(path, n_sprites):
    """Read a labels CSV: rows ``i,j,acceptable`` with an optional header.

    ``acceptable`` is 1/0 (or true/false, yes/no, accept/reject). A pair listed
    twice keeps its last label.

    Parameters
    ----------
    path : str
    n_sprites : int
        Sprites in the library; indices must lie in ``0..n_sprites-1``.

    Returns
    -------
    ndarray (L, 3) int64

    Raises
    ------
    VideoSpritesError
        Missing or unreadable file, a malformed row, or a sprite index outside
        the library (the message names the file and line).
    """
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise VideoSpritesError(f"labels file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise VideoSpritesError(f"labels file {path} is unreadable: {err}") from None
    found = {}
    for line, row in enumerate(rows, 1):
        cells = [c.strip() for c in row]
        if not cells or all(not c for c in cells) or cells[0].startswith("#"):
            continue
        if line == 1 and [c.lower() for c in cells[:3]] == list(LABELS_HEADER):
            continue
        if len(cells) != 3:
            raise VideoSpritesError(f"{path} line {line}: expected 'i,j,acceptable', got {','.join(cells)!r}")
        try:
            i, j = int(cells[0]), int(cells[1])
        except ValueError:
            raise VideoSpritesError(f"{path} line {line}: sprite indices must be integers, "
                                    f"got {cells[0]!r}, {cells[1]!r}") from None
        flag = cells[2].lower()
        if flag not in _TRUE | _FALSE:
            raise VideoSpritesError(f"{path} line {line}: acceptable must be 1 or 0, got {cells[2]!r}")
        for k in (i, j):
            if not 0 <= k < n_sprites:
                raise VideoSpritesError(f"{path} line {line}: frame {k} is not in the library "
                                        f"(sprites 0..{n_sprites - 1})")
        found[(min(i, j), max(i, j))] = (i, j, 1 if flag in _TRUE else 0)
    return np.array(list(found.values()), np.int64).reshape(-1, 3)


def write_labels(path, labels):
    """Write labelled pairs as CSV (``i,j,acceptable`` header), atomically.

    Parameters
    ----------
    path : str
    labels : array_like (L, 3) int
    """
    labels = np.asarray(labels, np.int64).reshape(-1, 3)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(LABELS_HEADER)
    for i, j, a in labels:
        writer.writerow((int(i), int(j), 1 if a else 0))
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise VideoSpritesError(f"cannot write {path}: folder {folder} does not exist")
    atomic_write_bytes(path, buf.getvalue().encode("utf-8"))
