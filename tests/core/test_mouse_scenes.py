"""Figure 7a-c on the slow, sparse ``openfield_mouse.mp4`` (issue 13), shorter versions.

The whole clip, mirrored (its first 900 frames leave (b) unmet: too few
transitions), with solves that stop by patience rather than by the clock;
``bench/bench_mouse_scenes.py`` runs them for a minute each. Skips without
``../shared/footage``.
"""

import os

import numpy as np
import pytest

from motion_library import solution_cost, solution_positions, solve_scene
from mouse_scenes import FOOTAGE, mouse_scene_a, mouse_scene_b, mouse_scene_c

pytestmark = [pytest.mark.slow, pytest.mark.footage]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    path = os.path.join(FOOTAGE, "openfield_mouse.mp4")
    if not os.path.exists(path):
        pytest.skip(f"{path} not present (the shared footage folder is optional)")
    from core.extraction.extract import ExtractOptions, extract
    from core.io.library import load_library
    from core.transitions.find import find_transitions
    res = extract(path, str(tmp_path_factory.mktemp("mouse") / "lib"), options=ExtractOptions(mirror=True, turns=1))
    find_transitions(res.libraries[0])
    return load_library(res.libraries[0])


def _jumps_are_rare(sol):
    for a in sol["actors"]:
        j = a["jumps"]
        assert j["jumps"] <= a["length"] / 5, j          # at most one non-natural transition in 5 frames
        assert j["moving_repeats"] <= 0.02 * a["length"], j


def test_b_gets_out_of_the_way(lib):
    spec, _ = mouse_scene_b(lib)
    res, sol = solve_scene(spec, lib, patience=300)
    assert sol["unmet"] == [], sol["unmet"]
    _jumps_are_rare(sol)


def test_c_two_mice_cross_apart(lib):
    spec, extra = mouse_scene_c(lib)
    res, sol = solve_scene(spec, lib, patience=200, init="beam")
    assert sol["unmet"] == [], sol["unmet"]
    p0, p1 = solution_positions(sol, 0), solution_positions(sol, 1)
    assert np.linalg.norm(p0 - p1, axis=1).min() >= extra["d_min"]
    _jumps_are_rare(sol)


def test_a_circle_is_walked(lib):
    # With the default settings (the reach start follows when the runs leave the circle unwalked),
    # the mirrored mouse walks the whole circle; its walks need about 830 frames, so the sequence
    # may grow to 30 s.
    spec, extra = mouse_scene_a(lib, seconds=3.0, max_seconds=30.0)
    res, sol = solve_scene(spec, lib, patience=300)
    path = solution_cost(sol, "path")
    m = path["measures"]
    assert m["path_tightest_turn"] == pytest.approx(extra["radius"], rel=0.01)
    assert m["footage_fastest_run"] > 0.05 and m["footage_tightest_turn"] < extra["radius"]
    assert m["remaining"] <= 0.05 * extra["radius"], (m, path["reason"], res.stats["runs"])
    assert m["mean_distance"] <= 0.05 * extra["radius"], m
    assert sol["actors"][0]["jumps"]["moving_repeats"] <= 0.02 * sol["actors"][0]["length"]
