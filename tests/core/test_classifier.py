"""The two-stage linear classifier: fitting, thresholds, cross-validation, labels CSV."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from core.transitions.classifier import (LinearStage, TwoStageClassifier, cross_validate, fit_logistic, read_labels,
                             sample_default_pairs, write_labels)
from core.errors import VideoSpritesError


def separable(n=400, seed=0):
    rng = np.random.default_rng(seed)
    y = np.arange(n) < n // 2
    x = np.abs(rng.normal(size=(n, 3)))
    x[y] *= 0.2
    x[:, 2] = rng.random(n)  # carries no information
    return x, y


def test_fit_logistic_separates_with_non_negative_weights():
    x, y = separable()
    w, b = fit_logistic(x, y, l2=1e-3)
    assert np.all(w >= 0)
    assert w[2] < 0.2 * min(w[0], w[1])
    acc = np.mean((x @ w <= b) == y)
    assert acc > 0.9
    # a feature that makes pairs *more* different never makes them acceptable
    x2 = x.copy()
    x2[:, 1] = np.where(y, 5.0, 0.0)
    w2, _ = fit_logistic(x2, y)
    assert w2[1] == 0


def test_fit_needs_both_classes():
    x, y = separable()
    with pytest.raises(ValueError):
        fit_logistic(x, np.ones(len(y), bool))


def test_cross_validation():
    x, y = separable()
    assert cross_validate(x, y, seed=1) > 0.85
    rng = np.random.default_rng(0)
    noise = cross_validate(rng.random((400, 3)), rng.random(400) < 0.5, seed=1)
    assert 0.3 < noise < 0.7
    assert cross_validate(x[:6], y[:6]) is None  # one class only
    assert cross_validate(np.r_[x[:3], x[-3:]], np.r_[y[:3], y[-3:]]) is not None  # 3 folds


def test_stage_json_round_trip_and_thresholds():
    s1 = LinearStage([1, 2, 0, 1], [1, 1, 2, 4], 0.5, 0.9)
    s2 = LinearStage([1, 2, 0, 1, 3, 1], [1, 1, 2, 4, 1, 1], 0.4, 0.8)
    clf = TwoStageClassifier(s1, s2, 2.0, {"source": "test"})
    back = TwoStageClassifier.from_json(clf.to_json())
    x = np.abs(np.random.default_rng(0).normal(size=(50, 6))) * 0.1
    assert_allclose(back.difference(x), clf.difference(x))
    assert_array_equal(back.accept(x), clf.accept(x))
    assert_allclose(clf.difference(x), x @ (np.array([1, 2, 0, 1, 3, 1]) / [1, 1, 2, 4, 1, 1]))
    assert_array_equal(clf.accept(x), (x[:, :4] @ s1.scaled_weights <= 0.5) & (clf.difference(x) <= 0.4))
    with pytest.raises(ValueError):
        LinearStage([-1, 0], [1, 1], 0, 0)


def test_default_pairs():
    succ = np.array([1, 2, 3, -1, 5, 6, -1, 8, -1, -1])
    good, rand = sample_default_pairs(succ, n_pairs=100, seed=0)
    assert_array_equal(good[:, 1], succ[good[:, 0]])
    assert len(good) == 6
    assert np.all(rand[:, 0] != rand[:, 1])
    assert not np.any(succ[rand[:, 0]] == rand[:, 1]) and not np.any(succ[rand[:, 1]] == rand[:, 0])
    g2, r2 = sample_default_pairs(succ, n_pairs=100, seed=0)
    assert_array_equal(r2, rand)


def test_labels_csv_round_trip(tmp_path):
    path = str(tmp_path / "labels.csv")
    labels = np.array([[0, 5, 1], [7, 2, 0], [3, 4, 1]])
    write_labels(path, labels)
    assert open(path).readline().strip() == "i,j,acceptable"
    assert_array_equal(read_labels(path, 8), labels)
    # words, comments, blank lines, and a pair given twice (the last wins, either order)
    (tmp_path / "w.csv").write_text("# made by hand\n0,1,yes\n\n2,3,reject\n1,0,no\n")
    assert_array_equal(read_labels(str(tmp_path / "w.csv"), 4), [[1, 0, 0], [2, 3, 0]])


@pytest.mark.parametrize("text, match", [
    ("0,9,1\n", r"line 1: frame 9 is not in the library \(sprites 0\.\.7\)"),
    ("i,j,acceptable\n0,1\n", "line 2: expected 'i,j,acceptable'"),
    ("0,x,1\n", "line 1: sprite indices must be integers"),
    ("0,1,maybe\n", "line 1: acceptable must be 1 or 0"),
    ("-1,1,1\n", "frame -1 is not in the library"),
])
def test_bad_labels(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(VideoSpritesError, match=match) as err:
        read_labels(str(path), 8)
    assert str(path) in str(err.value)


def test_missing_labels_file(tmp_path):
    with pytest.raises(VideoSpritesError, match="does not exist"):
        read_labels(str(tmp_path / "none.csv"), 8)
