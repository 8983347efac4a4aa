"""Visible jumps (issue 13): the cascade cost, the solution's jump statistics, growing
sequences and the reasons a path is left unwalked."""

import copy
import json
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

from core.costs.footage import footage_motion
from core.costs.model import CostModel
from core.costs.path import path_tightest_turn
from core.costs.smoothness import jump_spacing, jump_stats, typical_jump_cost
from core.costs.state import Batch
from core.errors import Cancelled, VideoSpritesError
from core.search.moves import ApproxPaths, candidates, grow_search, part_batch, pick_move, random_sequence
from core.search.shortest_paths import TransitionGraph, load_or_compute_paths
from core.io.solution_file import Solution
from core.search.solve import solution_dict, solution_from_result, solve_animation
from core.spec.parse import parse_spec
from core.io.transition_store import load_transitions

from motion_library import circle, make_tiny_library



@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny library with two moving repeats (3 -> 3 and 22 -> 22)."""
    return make_tiny_library(str(tmp_path_factory.mktemp("jumps") / "lib"),
                             [(4, 15, 0.5), (9, 0, 0.2), (19, 10, 0.2), (6, 20, 0.3), (24, 7, 0.4), (24, 20, 0.1),
                              (3, 3, 0.05), (22, 22, 0.05)])


def _model(lib, fixed="start", length=12):
    data = {"actors": [{"name": "a", fixed: [0, 0], "length": length, "min_length": 2, "max_length": 40}],
            "constraints": []}
    costs, _ = load_transitions(lib)
    return CostModel(parse_spec(data, fps=lib.fps), [lib], [TransitionGraph(costs)])


@pytest.mark.parametrize("fixed", ["start", "end"])
def test_close_jumps_and_moving_repeats_cost_more(tiny, fixed):
    model = _model(tiny, fixed)
    term = model.terms[0]
    lam = typical_jump_cost(model.models[0].graph, tiny.successor)
    assert lam == pytest.approx(0.2)  # median of the 8 non-natural costs
    k = jump_spacing(30.0)
    assert k == 10  # a third of a second

    def cascade(seq):
        return float(term.jump_costs(Batch.single(model.models[0], np.array(seq))).sum())

    # Jumps 5 steps apart (4 -> 15 at edge 4, 19 -> 10 at edge 9): (K + 1 - 5) / K of a typical jump.
    assert cascade([0, 1, 2, 3, 4, 15, 16, 17, 18, 19, 10, 11]) == pytest.approx(lam * (k + 1 - 5) / k)
    # 3 apart (24 -> 7, then 9 -> 0): (K + 1 - 3) / K.
    assert cascade([20, 21, 22, 23, 24, 7, 8, 9, 0, 1]) == pytest.approx(lam * (k + 1 - 3) / k)
    # 10 apart (9 -> 0, then the whole run 0..9 and 9 -> 0 again): (K + 1 - 10) / K.
    assert cascade([9, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 0]) == pytest.approx(lam * max(k + 1 - 10, 0) / k)
    # Lone jumps cost nothing more; a still sprite may repeat.
    assert cascade([0, 1, 2, 3, 4, 15, 16, 17, 18, 19, 10]) == pytest.approx(lam * (k + 1 - 5) / k)
    assert cascade([2, 3, 4, 15, 16, 17, 18, 19]) == 0.0
    assert cascade([20, 21, 22, 22, 23]) == 0.0
    # A moving sprite shown twice slides: a typical jump's cost (and it is a jump, next to 4 -> 15).
    assert cascade([1, 2, 3, 3, 4, 5]) == pytest.approx(lam)
    assert cascade([2, 3, 3, 4, 15]) == pytest.approx(lam + lam * (k + 1 - 2) / k)
    model.set_sequence(0, np.array([1, 2, 3, 3, 4, 15, 16]))
    row = model.breakdown()[0]
    assert row["terms"]["cascade"] == pytest.approx(lam + lam * (k + 1 - 2) / k)
    assert row["cost"] == pytest.approx(row["terms"]["smoothness"] + row["terms"]["cascade"])
    assert row["cost"] == pytest.approx(model.total())
    m = row["measures"]
    assert (m["transitions"], m["repeats"], m["moving_repeats"], m["close_jumps"], m["shortest_gap"]) == (2, 1, 1,
                                                                                                          1, 2)


@pytest.fixture(scope="module")
def motion(motion_library_2000):
    return motion_library_2000


@pytest.mark.parametrize("fixed", ["start", "end"])
def test_cascades_score_the_same_on_changed_parts(motion, fixed):
    """Jumpy sequences (a jump every other frame): part batches with the cascade cost score as whole ones."""
    costs, _ = load_transitions(motion)
    graph = TransitionGraph(costs)
    ps = load_or_compute_paths(motion, graph.with_node_penalty(np.full(len(motion), 0.05)), 60, use_cache=False)
    data = {"actors": [{"name": "h", fixed: [0, 0], "length": 80, "min_length": 50, "max_length": 100}],
            "constraints": [{"type": "location", "actor": "h", "target": [1, 1], "window": [30, 60]}]}
    model = CostModel(parse_spec(data, fps=30.0), [motion], [graph])
    paths = ApproxPaths(model, {0: ps}, 60)
    rng = np.random.default_rng(2)
    tested, charged = 0, 0
    for _ in range(60):
        seq = random_sequence(model.models[0], 80, rng, stay=0.5)
        model.set_sequence(0, seq)
        kind, k, l = pick_move(rng, len(seq), True, True, "end" if fixed == "start" else "start")
        cand = candidates(model, paths, 0, seq, kind, k, l)
        if cand is None:
            continue
        full, lengths, _ = cand
        pb = part_batch(model, 0, seq, kind, k, l, full, lengths)
        if pb is None:
            continue
        whole_batch = Batch(model.models[0], full, lengths)
        whole = model.actor_costs(0, whole_batch)
        assert_allclose(model.actor_costs(0, pb), whole, rtol=1e-9, atol=1e-7)
        charged += int(model.terms[0].jump_costs(whole_batch).sum() > 0)
        tested += 1
    assert tested >= 15 and charged >= 10


def test_solution_reports_jumps_per_actor(motion, tmp_path):
    data = {"time_unit": "seconds", "actors": [{"name": "h", "start": [0, 0], "length": 2}],
            "constraints": [{"type": "location", "actor": "h", "target": [0.4, 0.2], "window": [1.5, 2]}],
            "optimizer": {"max_iterations": 200, "n_nearest": 60, "init": "random"}}
    res = solve_animation(parse_spec(data, fps=motion.fps), [motion])
    sol = solution_from_result(res)
    seq = res.sequences[0]
    succ = np.asarray(motion.successor)
    jumps = sol.actors[0].jumps
    assert jumps["jumps"] == int(np.sum(succ[seq[:-1]] != seq[1:]))
    assert jumps["jumps_per_second"] == pytest.approx(jumps["jumps"] / (len(seq) / motion.fps))
    assert jumps["repeats"] == int(np.sum(seq[:-1] == seq[1:]))
    c = res.model.models[0].graph.pair_costs(seq[:-1], seq[1:])
    jumped = succ[seq[:-1]] != seq[1:]
    assert jumps["mean_cost"] == pytest.approx(c.mean())
    if jumped.any():
        assert jumps["mean_jump_cost"] == pytest.approx(c[jumped].mean())
    assert jumps == jump_stats(res.model.models[0], seq)
    d = sol.to_dict()
    assert d["actors"][0]["jumps"]["jumps"] == jumps["jumps"]
    assert list(d["actors"][0])[:6] == ["name", "library", "library_index", "first_frame", "length", "frames"]
    smooth = d["costs"][0]
    assert smooth["measures"]["transitions"] == jumps["jumps"]
    assert smooth["measures"]["jumps_per_second"] == pytest.approx(jumps["jumps_per_second"])
    back = Solution.from_dict(json.loads(json.dumps(d)), source="mem")
    assert back == sol and back.actors[0].jumps == json.loads(json.dumps(d))["actors"][0]["jumps"]
    old = copy.deepcopy(d)
    del old["actors"][0]["jumps"]
    assert Solution.from_dict(old).actors[0].jumps is None  # files from before still load
    bad = copy.deepcopy(d)
    bad["actors"][0]["jumps"]["jumps"] = "many"
    with pytest.raises(VideoSpritesError, match="actor 'h': 'jumps' entry 'jumps' must be a number"):
        Solution.from_dict(bad)


def test_path_unwalked_says_why(motion):
    m = footage_motion(_motion_model(motion, [[0, 0], [1, 0]]).models[0])
    assert 0.3 < m["fast_speed"] < 1.2 and 0 < m["tight_radius"] < 5
    assert path_tightest_turn(circle(0.5)) == pytest.approx(0.5, rel=0.01)
    assert path_tightest_turn([[0, 0], [1, 0], [2, 0]]) == float("inf")
    # 20 m in 2 s: too far for the footage's fastest runs.
    model = _motion_model(motion, [[0, 0], [20, 0]])
    model.set_sequence(0, random_sequence(model.models[0], 60, np.random.default_rng(0)))
    row = model.breakdown()[1]
    assert row["unmet"] and "too slow for the length allowed: needs" in row["reason"]
    assert row["measures"]["needed_s"] == pytest.approx(20 / m["fast_speed"])
    # A circle of 5 cm radius: tighter than the footage turns.
    model = _motion_model(motion, circle(0.05).tolist(), tolerance=0.01)
    model.set_sequence(0, random_sequence(model.models[0], 60, np.random.default_rng(0)))
    row = model.breakdown()[1]
    assert row["unmet"] and "tightest turn in the footage:" in row["reason"]
    assert "too slow" not in row["reason"]


def _motion_model(lib, points, length=60, max_length=60, tolerance=0.1):
    data = {"actors": [{"name": "h", "start": list(points[0]), "length": length, "max_length": max_length}],
            "constraints": [{"type": "path", "actor": "h", "points": points, "tolerance": tolerance}]}
    costs, _ = load_transitions(lib)
    return CostModel(parse_spec(data, fps=lib.fps), [lib], [TransitionGraph(costs)])


@pytest.mark.slow
def test_a_short_start_grows_until_the_path_is_walked(motion):
    # A 1.6 m line needs about 5 s at a walk; the actor starts at 1 s and may grow to 10 s.
    data = {"time_unit": "seconds",
            "actors": [{"name": "h", "start": [0, 0], "length": 1, "max_length": 10}],
            "constraints": [{"type": "path", "actor": "h", "points": [[0, 0], [0.8, 0.3], [1.6, 0.0]]}],
            "optimizer": {"patience": 300, "n_nearest": 60}}
    res = solve_animation(parse_spec(data, fps=motion.fps, seed=1), [motion])
    sol = solution_dict(res)
    path = [c for c in sol["costs"] if c["type"] == "path"][0]
    assert len(res.sequences[0]) > 60
    assert path["measures"]["remaining"] <= 0.1 and not path["unmet"], path["reason"]


@pytest.mark.parametrize("fixed", ["start", "end"])
def test_growing_moves_lengthen_the_free_end(motion, fixed):
    costs, _ = load_transitions(motion)
    graph = TransitionGraph(costs)
    ps = load_or_compute_paths(motion, graph.with_node_penalty(np.full(len(motion), 0.05)), 60, use_cache=False)
    data = {"actors": [{"name": "h", fixed: [0, 0], "length": 40, "max_length": 100}], "constraints": []}
    model = CostModel(parse_spec(data, fps=30.0), [motion], [graph])
    paths = ApproxPaths(model, {0: ps}, 60)
    seq = random_sequence(model.models[0], 40, np.random.default_rng(0))
    model.set_sequence(0, seq)
    kind, k, l = ("end", 35, 39) if fixed == "start" else ("start", 0, 4)
    rows, lengths, head = candidates(model, paths, 0, seq, kind, k, l, grow=25)
    assert lengths.min() >= 65 and lengths.max() <= 100
    if fixed == "start":
        assert (rows[:, :35] == seq[:35]).all()  # the head stays, the end grows
    else:
        tails = [rows[r, lengths[r] - 35:lengths[r]] for r in range(len(rows))]
        assert all((t == seq[5:]).all() for t in tails)  # the end stays, the start grows
    cand = candidates(model, paths, 0, seq, kind, k, l, grow=500)
    assert cand is None or (cand[1] == 100).all()  # never past max_length (rows that hit a dead end drop out)


def test_grow_search_keeps_the_time_limit_and_hears_a_cancel(motion):
    model = _motion_model(motion, [[0.0, 0.0], [0.6, 0.0]], length=20, max_length=200)
    seq = random_sequence(model.models[0], 20, np.random.default_rng(2))
    model.set_sequence(0, seq)
    rows, lengths, head = grow_search(model, 0, seq, 5, 40, width=8)
    assert head == 5 and (lengths == 41).all() and (rows[:, 0] == seq[5]).all()
    assert grow_search(model, 0, seq, 5, 40, width=8, deadline=time.monotonic() - 1) is None
    with pytest.raises(Cancelled):
        grow_search(model, 0, seq, 5, 40, width=8, cancel=lambda: True)
