"""The hold constraint (issue 25): stay within a radius over a window, then the other constraints apply."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from core.costs.model import CostModel
from core.costs.state import Batch
from core.errors import SpecError
from core.io.transition_store import load_transitions
from core.search.moves import ApproxPaths, candidates, part_batch, pick_move, random_sequence
from core.search.reach import path_term
from core.search.shortest_paths import TransitionGraph, load_or_compute_paths
from core.spec.parse import parse_spec
from core.spec.types import HoldSpec

from motion_library import solution_cost, solution_positions, solve_scene

#: a path from the actor's start, about 1.5 m: walkable in the 6 s left after the hold at a stroll
PTS = [[0.0, 0.0], [0.5, 0.1], [0.9, 0.4], [1.1, 0.8]]


def hold_then_walk(hold=(0, 2), radius=0.05, seconds=8.0, path_window=None):
    path = {"type": "path", "actor": "hamster", "points": PTS, "distance_strength": 1000.0,
            "remaining_strength": 1000.0, "tolerance": 0.1}
    if path_window is not None:
        path["window"] = list(path_window)
    return {"time_unit": "seconds",
            "actors": [{"name": "hamster", "start": PTS[0], "length": seconds}],
            "constraints": [{"type": "hold", "actor": "hamster", "window": list(hold), "radius": radius}, path]}


def model_for(lib, data):
    spec = parse_spec(data, fps=lib.fps, library_count=1)
    costs, _ = load_transitions(lib)
    return CostModel(spec, [lib], [TransitionGraph(costs)])


@pytest.mark.slow
def test_hold_two_seconds_then_walk_the_path_whole(motion_library_2000):
    lib = motion_library_2000
    res, sol = solve_scene(hold_then_walk(), lib, patience=300)
    assert not [c for c in sol["costs"] if c["unmet"]], [c["reason"] for c in sol["costs"] if c["unmet"]]
    p = solution_positions(sol, 0)
    frames = np.array([f["frame"] for f in sol["actors"][0]["frames"]])
    during = p[frames < 60]
    assert len(during) == 60
    assert np.linalg.norm(during - during[0], axis=1).max() <= 0.05
    hold = solution_cost(sol, "hold")
    assert hold["measures"]["max_distance"] <= 0.05
    path = solution_cost(sol, "path")
    assert path["measures"]["remaining"] <= 0.1
    # It did walk: the last position is near the path's end, over a metre away.
    assert np.linalg.norm(p[-1] - PTS[-1]) <= 0.1


def test_the_hold_wins_over_a_path_and_says_so():
    spec = parse_spec(hold_then_walk(), fps=30.0)
    hold, path = spec.constraints
    assert isinstance(hold, HoldSpec) and hold.window == (0, 60) and hold.radius == 0.05
    assert path.window == (60, 240)  # the path resumes after the hold
    assert "hold wins over path constraint 1" in hold.note and "[60, 240)" in hold.note
    # Walk, then hold: the path ends where the hold starts.
    spec = parse_spec(hold_then_walk(hold=(6, 8)), fps=30.0)
    assert spec.constraints[1].window == (0, 180)
    # A path that does not meet the hold keeps its window, and the hold has nothing to say.
    spec = parse_spec(hold_then_walk(path_window=(3, 8)), fps=30.0)
    assert spec.constraints[1].window == (90, 240) and spec.constraints[0].note == ""


def test_a_hold_keeps_reach_off_the_trimmed_path(motion_library_2000):
    # Reach walks only whole-sequence paths; the hold's window takes the path's start.
    model = model_for(motion_library_2000, hold_then_walk())
    assert path_term(model, 0) is None
    plain = hold_then_walk()
    plain["constraints"] = plain["constraints"][1:]
    assert path_term(model_for(motion_library_2000, plain), 0) is not None


@pytest.mark.parametrize("change, message", [
    ({"radius": 0}, "'radius' must be positive (metres), got 0"),
    ({"radius": -0.1}, "'radius' must be positive"),
    ({"radius": None}, "'radius' is required"),
    ({"window": [2, 2]}, "window [60, 60) frames is empty"),
    ({"window": None}, "'window' is required"),
    ({"window": [0, 20]}, "lies outside actor 'hamster'"),
    ({"speed": 1}, "unknown keys ['speed']"),
])
def test_bad_holds_name_the_constraint(change, message):
    data = hold_then_walk()
    data["constraints"][0].update(change)
    with pytest.raises(SpecError) as e:
        parse_spec(data, fps=30.0)
    assert message in str(e.value)
    assert "actor 'hamster', constraint 0 (hold)" in str(e.value)
    assert e.value.constraint == 0


@pytest.mark.parametrize("hold, path_window, message", [
    ((2, 4), None, "lies inside it"),
    ((0, 8), (2, 6), "covers all of it"),
])
def test_a_hold_a_path_cannot_walk_around_is_refused(hold, path_window, message):
    with pytest.raises(SpecError) as e:
        parse_spec(hold_then_walk(hold=hold, path_window=path_window), fps=30.0)
    assert message in str(e.value) and "path constraint 1" in str(e.value)
    assert e.value.constraint == 0


def _walking_run(lib, n):
    """The start of a natural run of ``n`` sprites at walking speed, or None."""
    succ = np.asarray(lib.successor, np.int64)
    speed = np.linalg.norm(lib.displacement, axis=1) * lib.fps
    for s in range(len(succ)):
        seq = [s]
        while len(seq) < n and succ[seq[-1]] >= 0:
            seq.append(int(succ[seq[-1]]))
        if len(seq) == n and speed[seq].min() > 0.2:
            return np.array(seq)
    return None


def test_walking_through_a_hold_is_unmet_and_says_where_and_when(motion_library_2000):
    lib = motion_library_2000
    data = {"actors": [{"name": "hamster", "start": [0.0, 0.0], "length": 60}],
            "constraints": [{"type": "hold", "actor": "hamster", "window": [10, 40], "radius": 0.05}]}
    model = model_for(lib, data)
    seq = _walking_run(lib, 60)
    assert seq is not None
    model.set_sequence(0, seq)
    row = next(r for r in model.breakdown() if r["type"] == "hold")
    p = model.world.batches[0].p[0]
    d = np.linalg.norm(p[10:40] - p[10], axis=1)
    first = 10 + int(np.argmax(d > 0.05))
    assert row["unmet"]
    assert f"at frame {first}" in row["reason"] and "0.05 m radius" in row["reason"]
    assert f"({p[10, 0]:.3g}, {p[10, 1]:.3g})" in row["reason"]
    assert_allclose(row["measures"]["max_distance"], d.max())
    excess = np.maximum(d - 0.05, 0.0)
    speed = np.linalg.norm(lib.displacement[seq[10:40]], axis=1) * lib.fps
    assert_allclose(row["cost"], 1000.0 * np.sum(excess ** 2) + np.sum(speed ** 2))
    # Standing still meets it, and costs far less.
    still = int(np.argmin(np.linalg.norm(lib.displacement, axis=1)))
    model.set_sequence(0, np.full(60, still))
    row2 = next(r for r in model.breakdown() if r["type"] == "hold")
    assert not row2["unmet"] and row2["reason"] == "" and row2["cost"] < 0.01 * row["cost"]


def test_changed_part_scores_equal_full_scores_with_a_hold(motion_library_2000):
    """The optimizer's incremental scoring (changed part plus cached costs) agrees with whole sequences,
    for cuts before, inside and after the hold's window."""
    lib = motion_library_2000
    costs, _ = load_transitions(lib)
    graph = TransitionGraph(costs)
    ps = load_or_compute_paths(lib, graph.with_node_penalty(np.full(len(lib), 0.05)), 60, use_cache=False)
    data = {"actors": [{"name": "h", "start": [0, 0], "length": 80, "min_length": 50, "max_length": 100}],
            "constraints": [{"type": "hold", "actor": "h", "window": [20, 50], "radius": 0.03},
                            {"type": "location", "actor": "h", "target": [1, 1], "window": [60, 80]}]}
    model = CostModel(parse_spec(data, fps=30.0), [lib], [graph])
    paths = ApproxPaths(model, {0: ps}, 60)
    rng = np.random.default_rng(1)
    model.set_sequence(0, random_sequence(model.models[0], 80, rng))
    assert model.reusable(0)
    tested, before = 0, 0
    for _ in range(60):
        seq = model.world.seqs[0]
        kind, k, l = pick_move(rng, len(seq), True, True)
        cand = candidates(model, paths, 0, seq, kind, k, l)
        if cand is None:
            continue
        full, lengths, _ = cand
        pb = part_batch(model, 0, seq, kind, k, l, full, lengths)
        if pb is None:
            continue
        whole = model.actor_costs(0, Batch(model.models[0], full, lengths))
        assert_allclose(model.actor_costs(0, pb), whole, rtol=1e-9, atol=1e-7)
        tested += 1
        before += pb.cut_lo > 20  # the window starts in the shared head
        b = int(np.argmin(whole))
        model.set_sequence(0, full[b, :lengths[b]])
    assert tested >= 10 and before >= 3
    # With a fixed end a change moves the window's first position under unchanged steps.
    data["actors"][0] = {"name": "h", "end": [0, 0], "length": 80}
    assert not CostModel(parse_spec(data, fps=30.0), [lib], [graph]).reusable(0)
