"""Per-sprite features and pair differences for transitions."""

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from core.transitions.features import FEATURE_NAMES, SpriteFeatures, compute_features, small_raster_shape, smoothed_velocity
from core.io.library import load_library
from core.io.library_writer import LibraryWriter

RASTER = {"width": 40, "height": 60, "metres_per_pixel": 0.02, "ground_row": 58}


def sprite(kind, colour=(200, 100, 50)):
    img = np.zeros((60, 40, 4), np.uint8)
    if kind == "disc":
        cv2.circle(img, (20, 30), 12, colour + (255,), -1)
    elif kind == "bar":
        cv2.rectangle(img, (18, 5), (21, 54), colour + (255,), -1)
    elif kind == "half":
        img[:, :, :3] = colour
        img[:, :, 3] = 128
    return img


@pytest.fixture
def lib(tmp_path):
    with LibraryWriter(str(tmp_path / "lib"), RASTER, 30.0, {"path": "t"}, {}) as w:
        for t, kind in enumerate(["disc", "bar", "half", "disc"]):
            w.add(sprite(kind), np.zeros((60, 40), np.uint8), (0.05 * t * t, 0.0), (0.3, 0.5), t)
        w.add(np.zeros((60, 40, 4), np.uint8), np.zeros((60, 40), np.uint8), (0, 0), (0, 0), 10)
        w.finish(mirror=False)
    return load_library(str(tmp_path / "lib"))


def test_per_sprite_features(lib):
    f = compute_features(lib, small=12, align=False)
    assert f.small_shape == small_raster_shape(60, 40, 12) == (12, 8)
    assert_allclose(f.cheap[:, :2], smoothed_velocity(lib.displacement, lib.successor, 5))
    assert_allclose(compute_features(lib, velocity_window=1).cheap[:, :2], np.asarray(lib.displacement))
    # alpha-weighted mean colour; a half-transparent sprite has the same colour
    assert_allclose(f.cheap[0, 2:5], np.array([200, 100, 50]) / 255, atol=1e-6)
    assert_allclose(f.cheap[2, 2:5], np.array([200, 100, 50]) / 255, atol=1e-6)
    # area: alpha sum in square metres
    alpha = np.asarray(lib.rgba[:, :, :, 3], np.float64)
    assert_allclose(f.cheap[:, 5], alpha.sum(axis=(1, 2)) / 255 * 0.02 ** 2)
    assert f.cheap[2, 5] == pytest.approx(60 * 40 * 128 / 255 * 0.02 ** 2)
    # eccentricity of the second moments: a disc ~0, a long bar ~1, empty 0
    assert f.cheap[0, 6] < 0.2 and f.cheap[1, 6] > 0.99 and f.cheap[4, 6] == 0
    # premultiplied small raster: half alpha halves the colour
    assert_allclose(f.small[2, 0], 128, atol=1)
    assert_allclose(f.small[2, 1], round(200 * 128 / 255), atol=1)


def test_pair_differences(lib):
    f = compute_features(lib, small=12, align=False)
    i, j = np.array([0, 0, 1, 2, 4]), np.array([3, 1, 0, 4, 4])
    x = f.pair_features(i, j)
    assert x.shape == (5, len(FEATURE_NAMES))
    assert np.all(x >= 0)
    assert_allclose(x, f.pair_features(j, i))  # symmetric
    assert_array_equal(x[[0, 4], 2:], 0)  # identical images
    assert x[1, 4] > 0 and x[1, 5] > 0
    # an opaque-everywhere vs empty raster differs by 1 in alpha
    full = SpriteFeatures(np.zeros((2, 7)), np.stack([np.full((4, 6), 255, np.uint8), np.zeros((4, 6), np.uint8)]),
                          (2, 3))
    assert_allclose(full.pixel_differences([0], [1]), [[1.0, 1.0]])
    # the half-transparent sprite against empty: 0.5 alpha
    assert x[3, 4] == pytest.approx(128 / 255, abs=1e-6)


def test_cheap_vectors_give_weighted_l1_distances(lib):
    f = compute_features(lib, small=12)
    w = np.array([2.0, 0.5, 3.0, 1.5])
    v = f.cheap_vectors(w)
    i, j = np.meshgrid(np.arange(5), np.arange(5))
    i, j = i.ravel(), j.ravel()
    assert_allclose(np.abs(v[i] - v[j]).sum(axis=1), f.cheap_differences(i, j) @ w)
    with pytest.raises(ValueError):
        f.cheap_vectors([1, -1, 0, 0])


def test_blocked_pixel_differences_match_unblocked(lib):
    f = compute_features(lib, small=12)
    rng = np.random.default_rng(0)
    i, j = rng.integers(0, 5, 1000), rng.integers(0, 5, 1000)
    assert_allclose(f.pixel_differences(i, j, block=7), f.pixel_differences(i, j, block=4096))
    with pytest.raises(IndexError):
        f.pixel_differences([0], [5])


def test_smoothed_velocity_stays_within_runs():
    d = np.array([[1, 0], [3, 0], [5, 0], [7, 0], [100, 0], [200, 0]], float)
    succ = np.array([1, 2, 3, -1, 5, -1])  # runs 0-3 and 4-5
    v = smoothed_velocity(d, succ, 3)
    assert_allclose(v[:, 0], [(1 + 1 + 3) / 3, 3, 5, (5 + 7 + 7) / 3, (100 + 100 + 200) / 3, (100 + 200 + 200) / 3])
    assert_allclose(smoothed_velocity(d, succ, 1), d)
    with pytest.raises(ValueError):
        smoothed_velocity(d, succ, 4)


def test_alignment_compares_shapes_not_places(tmp_path):
    with LibraryWriter(str(tmp_path / "lib"), RASTER, 30.0, {"path": "t"}, {}) as w:
        for t, dx in enumerate((0, 6)):
            img = np.zeros((60, 40, 4), np.uint8)
            cv2.circle(img, (16 + dx, 30), 8, (200, 100, 50, 255), -1)
            w.add(img, np.zeros((60, 40), np.uint8), (0, 0), (0.3, 0.5), t)
        w.finish()
    lib = load_library(str(tmp_path / "lib"))
    moved = compute_features(lib, small=20, align=False).pixel_differences([0], [1])
    aligned = compute_features(lib, small=20).pixel_differences([0], [1])
    assert moved[0, 0] > 0.05
    assert aligned[0, 0] < 0.1 * moved[0, 0]
