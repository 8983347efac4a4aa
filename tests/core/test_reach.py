"""The path-reaching start (core.search.reach): walks a path to its end, on the model's own cost."""


import numpy as np
import pytest

from core.search.beam import beam_search
from core.costs.model import CostModel
from core.costs.state import Batch
from core.search.reach import path_term, reach_search
from core.search.shortest_paths import TransitionGraph
from core.spec.parse import parse_spec
from core.io.transition_store import load_transitions

from motion_library import circle, make_motion_library, solution_cost, solve_scene


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return make_motion_library(str(tmp_path_factory.mktemp("reach") / "lib"), 3000, seed=4)


def _circle_spec(radius=0.4, frames=300, **path):
    pts = circle(radius)
    return {"actors": [{"name": "walker", "start": pts[0].tolist(), "length": frames, "min_length": frames // 2,
                        "max_length": 3 * frames}],
            "constraints": [dict({"type": "path", "actor": "walker", "points": pts.tolist(), "tolerance": 0.05,
                                  "distance_strength": 1000.0, "remaining_strength": 300.0}, **path)]}


def _model(lib, data):
    spec = parse_spec(data, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)], seed=0)
    costs, _ = load_transitions(lib)
    return CostModel(spec, [lib], [TransitionGraph(costs)])


@pytest.mark.slow
def test_reach_walks_the_circle_cheaper_than_a_beam(lib):
    model = _model(lib, _circle_spec())
    seq = reach_search(model, 0, width=50)
    m = model.models[0]
    assert m.spec.min_length <= len(seq) <= m.spec.max_length
    # every step is a kept transition or a natural successor
    assert np.all(np.isfinite(m.graph.pair_costs(seq[:-1], seq[1:])))
    model.set_sequence(0, seq)
    path = [c for c in model.breakdown() if c["type"] == "path"][0]
    assert path["measures"]["remaining"] <= 0.05, path["measures"]
    assert path["measures"]["mean_distance"] <= 0.05, path["measures"]
    beam, beam_cost = beam_search(model, 0, width=50, patience=60)  # as a solve's start runs it
    cost = float(model.actor_costs(0, Batch(m, seq[None], np.array([len(seq)])))[0])
    assert cost < beam_cost, (cost, beam_cost)
    told = []
    again = reach_search(model, 0, width=50, progress=lambda f, msg: told.append((f, msg)))
    np.testing.assert_array_equal(again, seq)  # same inputs, same walk
    fractions = [f for f, _ in told]
    assert len(told) >= len(seq) and fractions == sorted(fractions) and fractions[-1] < 1.0
    assert "walking 'walker''s path" in told[-1][1] and "walks at its end" in told[-1][1]


@pytest.mark.slow
def test_reach_step_cost_is_the_models(lib):
    # The search adds the path's and smoothness terms' costs step by step; the model
    # scores whole sequences: the two must agree on the walk it returns.
    model = _model(lib, _circle_spec())
    smooth = [t for t in model.terms if t.kind == "smoothness"][0]
    smooth.horizon *= 6  # this library's walks jump about every 12 frames: a longer horizon makes jumps close
    seq, cost = reach_search(model, 0, width=50, return_cost=True)
    model.set_sequence(0, seq)
    by_type = {c["type"]: c for c in model.breakdown()}
    stats = by_type["smoothness"]["measures"]
    assert stats["close_jumps"] > 0 and by_type["smoothness"]["terms"]["cascade"] > 0, stats
    path = by_type["path"]["terms"]
    expected = by_type["smoothness"]["cost"] + path["distance"] + path["angle"]
    np.testing.assert_allclose(cost, expected, rtol=1e-9)


def test_reach_leaves_what_it_cannot_walk(lib):
    windowed = _model(lib, _circle_spec(window=[0, 60]))
    assert path_term(windowed, 0) is None and reach_search(windowed, 0) is None
    data = _circle_spec()
    data["actors"][0]["end"] = data["actors"][0].pop("start")
    assert reach_search(_model(lib, data), 0) is None


@pytest.mark.slow
def test_solve_from_the_reach_start(lib):
    res, sol = solve_scene(_circle_spec(), lib, patience=100, init="reach", reach_width=50)
    assert res.stats["init"] == "reach"
    assert solution_cost(sol, "path")["measures"]["remaining"] <= 0.05 and sol["unmet"] == []


@pytest.mark.slow
def test_a_path_left_unwalked_gets_a_reach_start(lib):
    # A 30-frame start and a tiny patience: the beam and random starts ("both") stop long before
    # the circle's end, so the solve walks the path with the reach search from the best so far.
    data = _circle_spec(frames=30)
    data["actors"][0].update(min_length=30, max_length=900)
    res, sol = solve_scene(data, lib, patience=5, init_width=1, reach_width=50, init="both")
    runs = res.stats["runs"]
    assert [r["init"] for r in runs[:3]] == ["beam", "random", "reach"], runs
    assert min(r["total"] for r in runs[:2]) > runs[2]["total"] == res.stats["total"]
    assert solution_cost(sol, "path")["measures"]["remaining"] <= 0.05 and sol["unmet"] == []
