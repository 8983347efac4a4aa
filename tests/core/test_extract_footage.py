"""Extraction on real third-party clips in ../shared/footage (skipped when absent)."""

import os

import numpy as np
import pytest

from core.extraction.extract import ExtractOptions, extract
from core.io.library import load_library

FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage")

pytestmark = pytest.mark.footage


def clip(name):
    path = os.path.abspath(os.path.join(FOOTAGE, name))
    if not os.path.exists(path):
        pytest.skip(f"{path} not present (the shared footage folder is optional)")
    return path


@pytest.mark.slow
def test_green_screen_keys_clean_with_soft_edge(tmp_path):
    res = extract(clip("greenscreen_axe_man.mp4"), str(tmp_path / "axe"))
    assert res.key == "chroma"
    lib = load_library(tmp_path / "axe")
    assert len(lib) >= 0.9 * 139
    rgba = np.asarray(lib.rgba).astype(np.int16)
    inside = rgba[..., 3] > 127
    r, g, b = rgba[..., 0], rgba[..., 1], rgba[..., 2]
    green = (g > r + 20) & (g > b + 20) & inside
    assert green.sum() / inside.sum() < 0.01
    soft = (rgba[..., 3] > 10) & (rgba[..., 3] < 245)
    assert soft.sum() / inside.sum() > 0.02, "alpha is binary"


@pytest.mark.slow
def test_mouse_by_background_subtraction(tmp_path):
    res = extract(clip("openfield_mouse.mp4"), str(tmp_path / "mouse"), options=ExtractOptions(stop=300, turns=1))
    assert res.key == "difference"
    lib = load_library(tmp_path / "mouse")
    # the mouse is visible in every frame of this range: one sprite each
    assert len(lib) == 300
    np.testing.assert_array_equal(lib.source_frame, np.arange(300))
    area = (np.asarray(lib.rgba[..., 3]) > 127).sum(axis=(1, 2))
    assert np.percentile(area, 5) > 0.5 * np.median(area), "some sprites lost most of the mouse"
    assert lib.shadow.max() > 0


@pytest.mark.slow
def test_two_flies_tracked_into_two_libraries(tmp_path):
    res = extract(clip("fly_pair.mp4"), str(tmp_path / "fly"), options=ExtractOptions(subjects=2, stop=300, turns=1))
    assert res.key == "difference"
    libs = [load_library(p) for p in res.libraries]
    assert [os.path.basename(p) for p in res.libraries] == ["fly_1", "fly_2"]
    for lib, dropped in zip(libs, res.dropped):
        # one sprite per frame where that fly is visible on its own
        assert len(lib) + sum(dropped.values()) == 300
        assert len(lib) >= 0.6 * 300
        assert len(np.unique(lib.source_frame)) == len(lib)
        # tracking stays on one fly: consecutive sprites hardly ever jump
        steps = np.linalg.norm(lib.displacement[lib.successor >= 0], axis=1)
        assert np.mean(steps > 0.02) < 0.02
    both = np.intersect1d(libs[0].source_frame, libs[1].source_frame)
    f0 = dict(zip(libs[0].source_frame.tolist(), libs[0].ground))
    f1 = dict(zip(libs[1].source_frame.tolist(), libs[1].ground))
    sep = np.array([np.linalg.norm(f0[f] - f1[f]) for f in both])
    assert np.all(sep > 0.01), "both libraries hold the same fly"


def test_rgba_image_sequence_uses_its_alpha(tmp_path):
    res = extract(clip("kenney_female_person"), str(tmp_path / "walk"))
    assert res.key == "alpha"
    lib = load_library(tmp_path / "walk")
    assert len(lib) == 13
