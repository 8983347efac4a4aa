"""The typed solution, its JSON, live snapshots and keeping the best on cancel."""

import copy
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from core.errors import Cancelled, VideoSpritesError
from core.io.solution_file import ActorSolution, Solution, jsonable, load_solution, write_solution
from core.search.solve import _Snapshots, snapshot, solution_dict, solution_from_result, solve_animation
from core.spec.parse import parse_spec


SPEC = {"time_unit": "seconds",
        "actors": [{"name": "left", "start": [-0.5, 0.0], "length": 2},
                   {"name": "right", "start": [0.5, 0.0], "length": 2}],
        "constraints": [
            {"type": "location", "actor": "left", "target": [0.5, 0.0], "window": [1.5, 2], "strength": 20.0,
             "id": "L"},
            {"type": "location", "actor": "right", "target": [-0.5, 0.0], "window": [1.5, 2], "strength": 20.0},
            {"type": "collision", "actors": ["left", "right"], "d_min": 0.3, "strength": 200.0, "id": "C"}],
        "optimizer": {"max_iterations": 300, "n_nearest": 60, "init": "both"}}


@pytest.fixture(scope="module")
def lib(motion_library_2000):
    return motion_library_2000


def _spec(lib, data=SPEC, **optimizer):
    data = copy.deepcopy(data)
    data["optimizer"].update(optimizer)
    return parse_spec(data, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)])


@pytest.fixture(scope="module")
def solved(lib):
    return solve_animation(_spec(lib), [lib])


def test_cost_rows_carry_the_constraint_ids(solved):
    rows = solved.model.breakdown()
    assert [(r["constraint"], r["type"], r["id"]) for r in rows] == [
        (None, "smoothness", None), (None, "smoothness", None), (0, "location", "L"), (1, "location", None),
        (2, "collision", "C"), (None, "variety", None)]
    sol = solution_dict(solved)
    assert [c["id"] for c in sol["costs"]] == [None, None, "L", None, "C", None]


def test_solution_dict_is_the_solution_format(solved, lib):
    sol = solution_from_result(solved, ["LIB"]).to_dict()
    assert list(sol) == ["format", "version", "fps", "seed", "method", "total_cost", "actors", "costs", "unmet",
                         "history", "stats"]
    assert (sol["format"], sol["version"], sol["fps"], sol["method"]) == ("video-sprites-solution", 1, 30.0,
                                                                           "replace")
    world = solved.model.world
    for a, entry in enumerate(sol["actors"]):
        b = world.batches[a]
        n = int(b.lengths[0])
        assert {k: entry[k] for k in ("name", "library", "library_index", "first_frame", "length")} == {
            "name": SPEC["actors"][a]["name"], "library": "LIB", "library_index": 0,
            "first_frame": int(b.frames[0, 0]), "length": n}
        assert all(list(f) == ["frame", "sprite", "position", "velocity", "mirrored"] for f in entry["frames"])
        assert [f["sprite"] for f in entry["frames"]] == solved.sequences[a].tolist()
        assert_array_equal([f["position"] for f in entry["frames"]], b.p[0, :n])
        assert_array_equal([f["velocity"] for f in entry["frames"]], b.v[0, :n])
        assert [f["mirrored"] for f in entry["frames"]] == [bool(lib.mirrored[s]) for s in solved.sequences[a]]
        assert all(type(f["sprite"]) is int and type(f["mirrored"]) is bool for f in entry["frames"])
    assert sol["costs"] == jsonable(solved.model.breakdown())
    assert sol["total_cost"] == pytest.approx(sum(c["cost"] for c in sol["costs"]))
    assert sol["history"] == [[round(t, 4), i, c] for t, i, c in solved.history]
    assert solution_dict(solved)["actors"][0]["library"] == lib.path


def test_round_trip_through_json_and_a_file(solved, tmp_path):
    s = solution_from_result(solved)
    assert isinstance(s.actors[0], ActorSolution)
    a = s.actor("right")
    assert (a.frames.dtype, a.sprites.dtype, a.positions.dtype, a.velocities.dtype, a.mirrored.dtype) == (
        np.int64, np.int64, np.float64, np.float64, np.bool_)
    assert a.positions.shape == (60, 2) and a.first_frame == 0 and a.length == 60
    assert_array_equal(a.sprites, solved.sequences[1])
    d = s.to_dict()
    back = Solution.from_dict(json.loads(json.dumps(d)), source="mem")
    assert back == s
    assert back.to_dict() == d
    path = tmp_path / "solution.json"
    write_solution(str(path), d)
    loaded = load_solution(str(path))
    assert loaded == s
    assert_array_equal(loaded.actor("left").positions, s.actor("left").positions)
    with pytest.raises(VideoSpritesError, match="the solution has no actor 'ghost'"):
        s.actor("ghost")


def _broken(d, how):
    d = copy.deepcopy(d)
    a = d["actors"][1]
    if how == "format":
        d["format"] = "something-else"
    elif how == "frames":
        del a["frames"]
    elif how == "position":
        a["frames"][3]["position"] = [0.0, "x"]
    elif how == "gap":
        a["frames"][5]["frame"] += 1
    elif how == "length":
        a["length"] = 7
    elif how == "sprite":
        a["frames"][2]["sprite"] = -1
    elif how == "mirrored":
        a["frames"][0]["mirrored"] = 1
    return d


@pytest.mark.parametrize("how, message, actor", [
    ("format", "solution bad.json: not a solution file ('format' is 'something-else'", None),
    ("frames", "solution bad.json: actor 'right': 'frames' is missing", "right"),
    ("position", "solution bad.json: actor 'right', step 3: 'position' must be [x, y] (finite numbers)", "right"),
    ("gap", "solution bad.json: actor 'right': steps 4 and 5 are at frames 4 and 6: frames must be consecutive",
     "right"),
    ("length", "solution bad.json: actor 'right': 'length' is 7 but there are 60 frames", "right"),
    ("sprite", "solution bad.json: actor 'right': step 2: 'sprite' must be non-negative", "right"),
    ("mirrored", "solution bad.json: actor 'right', step 0: 'mirrored' must be true or false, got 1", "right"),
])
def test_from_dict_errors_name_the_file_actor_and_key(solved, how, message, actor):
    d = solution_dict(solved)
    with pytest.raises(VideoSpritesError) as err:
        Solution.from_dict(_broken(d, how), source="bad.json")
    assert str(err.value).startswith(message)
    assert err.value.actor == actor and err.value.path == "bad.json"


def test_load_solution_errors(tmp_path):
    with pytest.raises(VideoSpritesError, match="no such file"):
        load_solution(str(tmp_path / "none.json"))
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(VideoSpritesError, match="does not parse as JSON"):
        load_solution(str(tmp_path / "bad.json"))


def test_snapshots_are_consistent_improving_and_end_with_the_solution(lib):
    shots, improvements = [], []
    res = solve_animation(_spec(lib), [lib], on_snapshot=lambda tracks, total: shots.append((tracks, total)),
                          snapshot_interval=0.0, on_improvement=lambda a, s, t: improvements.append(t))
    final = solution_from_result(res)
    # Every improvement that beat the best run so far is shown (interval 0), then the result
    # if it is not the last shown.
    assert improvements and len(shots) in (len(improvements), len(improvements) + 1)
    totals = [t for _, t in shots]
    assert all(b <= a + 1e-9 for a, b in zip(totals, totals[1:]))
    assert shots[-1][0] == final.actors
    assert shots[-1][1] == pytest.approx(res.stats["total"])
    # Each snapshot's positions are what the solution would hold for its sprites.
    model = res.model
    for tracks, total in shots[::max(len(shots) // 8, 1)]:
        assert [t.name for t in tracks] == ["left", "right"]
        for a, t in enumerate(tracks):
            model.set_sequence(a, t.sprites)
        again = snapshot(model)
        assert again == tracks
        assert model.total() == pytest.approx(total, rel=1e-6)
        for t in tracks:
            assert_allclose(t.positions[1:], t.positions[:-1] + t.velocities[:-1], atol=1e-9)


def test_snapshot_interval_holds_changes_back(lib, counting_clock):
    shots = []
    res = solve_animation(_spec(lib), [lib], on_snapshot=lambda tracks, total: shots.append(tracks),
                          snapshot_interval=1e9)
    # The first improvement is shown at once; every later one is held back until the end.
    assert len(shots) == 2
    assert shots[-1] == solution_from_result(res).actors
    assert shots[0] != shots[-1]
    # On the counting clock (2 ms a reading) the interval is a count of readings: exact on any machine.
    stamps = []
    solve_animation(_spec(lib, max_iterations=1500, init="random"), [lib],
                    on_snapshot=lambda tracks, total: stamps.append(counting_clock.now), snapshot_interval=0.05)
    gaps = np.diff(stamps[:-1])  # the last may be the flush of the result
    assert len(gaps) >= 2 and np.all(gaps >= 0.05 - 1e-9)


def test_held_back_snapshot_is_shown_once_its_interval_passed(solved):
    model = solved.model
    now = [0.0]
    shots = []
    snaps = _Snapshots(model, lambda tracks, total: shots.append((now[0], total)), 0.25, clock=lambda: now[0])
    snaps.improved(10.0)
    now[0] = 0.1
    snaps.improved(9.0)
    now[0] = 0.2
    snaps.tick()
    assert shots == [(0.0, 10.0)]
    now[0] = 0.3
    snaps.tick()
    now[0] = 0.7
    snaps.tick()  # nothing pending
    assert shots == [(0.0, 10.0), (0.3, 9.0)]
    snaps.final(9.0)  # the model holds what was shown last
    assert len(shots) == 2
    old = model.world.seqs[0]
    model.set_sequence(0, old[::-1].copy())
    try:
        snaps.final(8.0)
        assert shots[-1] == (0.7, 8.0)
    finally:
        model.set_sequence(0, old)


def test_cancel_keeps_the_best_so_far(lib):
    shots = []
    spec = _spec(lib, max_iterations=None, patience=100000, init="random", time_limit=20.0)
    res = solve_animation(spec, [lib], on_snapshot=lambda tracks, total: shots.append(total), snapshot_interval=0.0,
                          cancel=lambda: len(shots) >= 3, keep_best_on_cancel=True)
    assert res.stats["stopped"] == "cancelled"
    assert res.stats["runs"][-1]["stopped"] == "cancelled"
    assert res.stats["total"] <= res.history[0][2]
    sol = solution_from_result(res)
    assert sol.total_cost == pytest.approx(res.stats["total"])
    assert shots[-1] == pytest.approx(res.stats["total"])
    # The cancel comes after a count of improvements, not a time: the same solve again.
    more = []
    again = solve_animation(spec, [lib], on_snapshot=lambda tracks, total: more.append(total),
                            snapshot_interval=0.0, cancel=lambda: len(more) >= 3, keep_best_on_cancel=True)
    for s1, s2 in zip(res.sequences, again.sequences):
        assert_array_equal(s1, s2)
    with pytest.raises(Cancelled):  # without keep_best_on_cancel a cancel still raises
        solve_animation(spec, [lib], on_snapshot=lambda tracks, total: None, cancel=lambda: True)


def test_cancel_in_a_later_run_keeps_the_better_run(lib):
    started = []

    def progress(f, msg):
        if msg.startswith("run 2:"):
            started.append(f)

    res = solve_animation(_spec(lib), [lib], progress=progress, cancel=lambda: bool(started),
                          keep_best_on_cancel=True)
    runs = res.stats["runs"]
    assert [r["stopped"] for r in runs] == ["iterations", "cancelled"]
    assert res.stats["stopped"] == "cancelled"
    assert res.stats["total"] == min(r["total"] for r in runs)
    assert solution_from_result(res).total_cost == pytest.approx(res.stats["total"])


def test_cancel_before_any_sequence_raises(lib):
    with pytest.raises(Cancelled):
        solve_animation(_spec(lib, init="beam"), [lib], cancel=lambda: True, keep_best_on_cancel=True,
                        use_cache=False)
