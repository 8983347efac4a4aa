"""Scenes after Figure 7 on a synthetic motion library: costs and constraint satisfaction.

Reduced sizes (a 6,000-sprite library, short sequences, 16 actors for (f));
``bench/bench_scenes.py`` runs the full-size versions and prints times.
"""


import numpy as np
import pytest

from core.costs.path import polyline_distance

from motion_library import (make_motion_library, scene_a, scene_b, scene_c, scene_d, scene_e,
                            scene_f, solution_cost, solution_positions, solve_scene)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return make_motion_library(str(tmp_path_factory.mktemp("scenes") / "lib"), 6000, seed=2, tagged_runs=0.25)


def test_a_walks_the_circle(lib):
    spec, radius = scene_a(200, speed=0.3)
    res, sol = solve_scene(spec, lib, patience=300, init="beam")
    path = solution_cost(sol, "path")
    pts = np.asarray(spec["constraints"][0]["points"])
    d = polyline_distance(solution_positions(sol, 0), pts)
    assert d.mean() <= 0.05 * radius
    assert path["measures"]["remaining"] <= 0.05 and not path["unmet"]
    assert sol["history"][-1][2] < 0.2 * sol["history"][0][2]


def test_b_replacement_beats_beam_search(lib):
    spec = scene_b()
    # Random initialisation, as in the paper: beam search's loitering start would be a trap.
    res, sol = solve_scene(spec, lib, patience=200, init="random")
    _, beam = solve_scene(spec, lib, method="beam", beam_width=32)
    assert sol["total_cost"] < beam["total_cost"]
    corner = solution_cost(sol, "location", 1)
    assert not corner["unmet"]  # at the corner (within 0.2 m on average) from 4 s on
    assert solution_cost(beam, "location", 1)["unmet"]  # beam search commits to loitering and misses it


def test_c_crossing_actors_keep_their_distance(lib):
    spec = scene_c()
    res, sol = solve_scene(spec, lib, patience=150, init="beam")
    p0, p1 = solution_positions(sol, 0), solution_positions(sol, 1)
    d_min = spec["constraints"][2]["d_min"]
    assert np.linalg.norm(p0 - p1, axis=1).min() >= d_min
    assert not solution_cost(sol, "collision")["unmet"]
    assert p0[-1, 0] > 0.5 and p1[-1, 0] < -0.5  # they did cross


def test_d_path_then_frame_constraint(lib):
    # The default start ("auto", here "both": a path with a window is no reach start's): beam
    # search alone stands on tagged sprites from the start.
    spec = scene_d()
    res, sol = solve_scene(spec, lib, patience=300)
    frame = solution_cost(sol, "frame")
    assert frame["measures"]["fraction_tagged"] >= 0.9
    tagged = set(lib.tags["standing"].tolist())
    window = range(*[int(round(t * lib.fps)) for t in spec["constraints"][1]["window"]])
    sprites = [f["sprite"] for f in sol["actors"][0]["frames"] if f["frame"] in window]
    assert np.mean([s in tagged for s in sprites]) >= 0.9
    assert solution_cost(sol, "path")["measures"]["remaining"] <= 0.1


def test_e_formation_keeps_its_offset(lib):
    spec = scene_e()
    offset = np.asarray(spec["constraints"][1]["offset"])
    res, sol = solve_scene(spec, lib, patience=200, init="beam")
    lead, follow = solution_positions(sol, 0), solution_positions(sol, 1)
    # The leader may finish early and then holds its last position.
    lead = np.concatenate([lead, np.repeat(lead[-1:], len(follow) - len(lead), 0)])[:len(follow)]
    err = np.linalg.norm(follow - lead - offset, axis=1)
    assert err.mean() <= 0.1 * np.linalg.norm(offset)
    assert solution_cost(sol, "path")["measures"]["remaining"] <= 0.1


def test_f_assembling_on_a_grid(lib):
    spec = scene_f(side=4, frames=60)
    res, sol = solve_scene(spec, lib, patience=25, init="beam")
    col = solution_cost(sol, "collision")
    assert col["measures"]["violated_pairs"] <= 2
    ends = np.array([a["end"] for a in spec["actors"]])
    got = np.array([solution_positions(sol, i)[-1] for i in range(len(ends))])
    np.testing.assert_allclose(got, ends, atol=1e-6)  # fixed end positions
    assert all(a["frames"][-1]["frame"] == 80 for a in sol["actors"])
    lengths = [c for c in sol["costs"] if c["type"] == "length"]
    assert sum(c["unmet"] for c in lengths) <= 2
