"""The convergence plot image and its PNG."""

import os

import cv2
import numpy as np
import pytest
from numpy.testing import assert_array_equal

from core.errors import VideoSpritesError
from core.pictures.plot import _CURVE, convergence_plot, write_png


def _curve(img):
    """Pixels drawn in the curve's colour (antialiased edges left out)."""
    return np.all(np.abs(img[..., :3].astype(int) - np.array(_CURVE[:3])) < 40, axis=-1)


def _rows_at(img, x):
    rows = np.nonzero(_curve(img)[:, x])[0]
    assert rows.size, f"no curve in column {x}"
    return float(rows.mean())


def test_shape_dtype_and_opaque():
    rng = np.random.default_rng(0)
    costs = np.sort(rng.uniform(10, 100, 12))[::-1]
    hist = [(0.1 * k, 3 * k, c) for k, c in enumerate(costs)]
    for w, h in ((400, 160), (256, 96)):
        img = convergence_plot(hist, width=w, height=h)
        assert img.shape == (h, w, 4) and img.dtype == np.uint8
        assert np.all(img[..., 3] == 255)
        assert _curve(img).sum() > w  # a curve across the plot


def test_curve_falls_from_left_to_right_and_follows_the_history():
    falling = [(0.0, 0, 100.0), (1.0, 5, 80.0), (2.0, 9, 60.0)]
    img = convergence_plot(falling)
    assert _rows_at(img, 80) < _rows_at(img, 330)  # high cost at the start: nearer the top
    other = convergence_plot([(0.0, 0, 100.0), (0.2, 5, 61.0), (2.0, 9, 60.0)])
    assert not np.array_equal(_curve(img), _curve(other))
    assert _rows_at(other, 200) > _rows_at(img, 200) + 20  # dropped earlier: lower in the middle


def test_wide_range_gets_a_log_axis():
    img = convergence_plot([(0.0, 0, 1000.0), (1.0, 1, 100.0), (2.0, 2, 10.0), (2.0, 3, 10.0)])
    top, mid, low = _rows_at(img, 100), _rows_at(img, 250), _rows_at(img, 385)
    # 1000 -> 100 -> 10 are evenly spaced on a log axis (on a linear one 100 would sit near 10).
    assert abs((mid - top) - (low - mid)) < 3
    lin = convergence_plot([(0.0, 0, 30.0), (1.0, 1, 20.0), (2.0, 2, 10.0), (2.0, 3, 10.0)])
    top, mid, low = _rows_at(lin, 100), _rows_at(lin, 250), _rows_at(lin, 385)
    assert abs((mid - top) - (low - mid)) < 3


def test_one_point_empty_and_non_finite_histories():
    one = convergence_plot([(0.0, 0, 5.0)])
    assert one.shape == (160, 400, 4) and _curve(one).sum() > 200
    empty = convergence_plot([])
    assert empty.shape == (160, 400, 4) and _curve(empty).sum() == 0
    assert_array_equal(convergence_plot(None), empty)
    # null (non-finite) costs are skipped, as the solution JSON stores them
    assert_array_equal(convergence_plot([(0.0, 0, None), (0.5, 1, float("inf")), (1.0, 2, 5.0)]),
                       convergence_plot([(1.0, 2, 5.0)]))
    with pytest.raises(VideoSpritesError, match="plot width must be an integer of at least 160"):
        convergence_plot([], width=20)
    with pytest.raises(VideoSpritesError, match="history entry 0"):
        convergence_plot([(1.0, 2.0)])


def test_write_png_round_trips_and_checks(tmp_path):
    img = convergence_plot([(0.0, 0, 9.0), (1.0, 1, 3.0)])
    img[0, 0] = (1, 2, 3, 4)
    path = tmp_path / "plot.png"
    write_png(str(path), img)
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert_array_equal(cv2.cvtColor(back, cv2.COLOR_BGRA2RGBA), img)
    assert os.listdir(tmp_path) == ["plot.png"]  # no temp file left
    with pytest.raises(VideoSpritesError, match="does not exist"):
        write_png(str(tmp_path / "no" / "plot.png"), img)
    with pytest.raises(VideoSpritesError, match=r"need an \(h, w, 4\) uint8 RGBA image"):
        write_png(str(tmp_path / "x.png"), img[..., :3])
