"""Scenes after Figure 7 on a library extracted from synthetic footage.

The real pipeline (synth -> extract -> tag -> transitions) on 6,000 frames,
about 10,700 sprites with mirrors (on 3,000 frames (d) walked its path but
found no way on into tagged sprites). ``bench/bench_scenes.py --footage 17000``
runs every scene on about 30,000 such sprites and prints times.
"""


import numpy as np
import pytest

from core.costs.path import polyline_distance

from footage_library import footage_scene_a, make_footage_library
from motion_library import (scene_b, scene_c, scene_d, scene_e, scene_f,
                            solution_cost, solution_positions, solve_scene)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return make_footage_library(str(tmp_path_factory.mktemp("footage")), 6000, seed=7)


def test_library_is_tagged_and_connected(lib):
    assert len(lib) > 9000
    assert 300 < len(lib.tags["standing"]) < 0.2 * len(lib)
    # every tagged sprite stands: the truth said "stop"; its extracted motion is small
    speed = np.linalg.norm(np.asarray(lib.displacement)[lib.tags["standing"]], axis=1) * lib.fps
    assert np.median(speed) < 0.05


def test_walks_a_bent_path(lib):
    # Extracted displacements jitter with the gait: the default strengths and
    # initializers must still walk the path rather than stand.
    pts = [[0.0, 0.5], [0.4, 0.5], [0.7, 0.7]]
    spec = {"actors": [{"name": "creature", "start": pts[0], "length": 60, "min_length": 20, "max_length": 240}],
            "constraints": [{"type": "path", "actor": "creature", "points": pts}]}
    res, sol = solve_scene(spec, lib, patience=400)
    path = solution_cost(sol, "path")
    assert path["measures"]["remaining"] <= 0.1 and not path["unmet"], path
    d = polyline_distance(solution_positions(sol, 0), np.asarray(pts))
    # The cost sums over frames, so the cheapest walk here runs it in 20 frames and
    # cuts the corner (0.066 m mean on this library).
    assert d.mean() <= 0.08
    assert sol["unmet"] == []


def test_a_walks_the_circle(lib):
    # From the default starts (a narrow beam search and a random walk) this library's
    # circle ended standing at its start; a spec left unmet is started again from wider
    # beam searches, which walk it.
    spec, radius = footage_scene_a()
    res, sol = solve_scene(spec, lib, patience=300)
    path = solution_cost(sol, "path")
    assert path["measures"]["remaining"] <= 0.05 * path["measures"]["path_length"], path
    d = polyline_distance(solution_positions(sol, 0), np.asarray(spec["constraints"][0]["points"]))
    assert d.mean() <= 0.1 * radius


def test_d_path_then_frame_constraint(lib):
    spec = scene_d()
    res, sol = solve_scene(spec, lib, patience=300)
    assert solution_cost(sol, "frame")["measures"]["fraction_tagged"] >= 0.9
    assert solution_cost(sol, "path")["measures"]["remaining"] <= 0.1
    assert sol["unmet"] == []


def test_b_replacement_beats_beam_search(lib):
    spec = scene_b()
    res, sol = solve_scene(spec, lib, patience=200, init="random")
    _, beam = solve_scene(spec, lib, method="beam", beam_width=32)
    assert sol["total_cost"] < 0.5 * beam["total_cost"]
    assert not solution_cost(sol, "location", 1)["unmet"]  # at the corner from 4 s on


def test_c_crossing_actors_keep_their_distance(lib):
    spec = scene_c()
    res, sol = solve_scene(spec, lib, patience=150, init="beam")
    p0, p1 = solution_positions(sol, 0), solution_positions(sol, 1)
    assert np.linalg.norm(p0 - p1, axis=1).min() >= spec["constraints"][2]["d_min"]
    assert not solution_cost(sol, "collision")["unmet"]
    assert p0[-1, 0] > 0.5 and p1[-1, 0] < -0.5  # they did cross


def test_e_formation_keeps_its_offset(lib):
    # Judged together from the start, the leader stood: walking away from a follower
    # still at its start cost more than the path it left. Leaders settle first now.
    spec = scene_e()
    offset = np.asarray(spec["constraints"][1]["offset"])
    res, sol = solve_scene(spec, lib, patience=300)
    lead, follow = solution_positions(sol, 0), solution_positions(sol, 1)
    lead = np.concatenate([lead, np.repeat(lead[-1:], len(follow) - len(lead), 0)])[:len(follow)]
    err = np.linalg.norm(follow - lead - offset, axis=1)
    assert err.mean() <= 0.1 * np.linalg.norm(offset)
    assert solution_cost(sol, "path")["measures"]["remaining"] <= 0.1
    assert sol["unmet"] == []


def test_f_assembling_on_a_grid(lib):
    # 16 actors here; bench/bench_scenes.py --footage 17000 --scenes f runs the 64.
    spec = scene_f(side=4, frames=60)
    res, sol = solve_scene(spec, lib, patience=25, init="beam")
    assert solution_cost(sol, "collision")["measures"]["violated_pairs"] <= 2
    ends = np.array([a["end"] for a in spec["actors"]])
    got = np.array([solution_positions(sol, i)[-1] for i in range(len(ends))])
    np.testing.assert_allclose(got, ends, atol=1e-6)
    assert sum(c["unmet"] for c in sol["costs"] if c["type"] == "length") <= 2
