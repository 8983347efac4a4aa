"""The replacement optimizer, beam search, the solve command and its errors."""

import json

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from video_sprites import cli
from core.search.beam import beam_search
from core.errors import Cancelled, SpecError, VideoSpritesError
from core.io.library import load_library
from core.io.library_writer import LibraryWriter
from core.search.moves import assemble_rows, fit_lengths
from core.search.replacement import formation_stages
from core.search.solve import solution_dict, solve_animation
from core.spec.parse import parse_spec
from core.io.transition_store import load_transitions


SPEC = {"time_unit": "seconds",
        "actors": [{"name": "hamster", "start": [0.0, 0.0], "length": 3}],
        "constraints": [{"type": "location", "actor": "hamster", "target": [0.6, 0.3], "window": [2, 3],
                         "strength": 20.0},
                        {"type": "location", "actor": "hamster", "target": [0.0, 0.0], "window": [0, 1]}],
        "optimizer": {"max_iterations": 150, "n_nearest": 60, "init": "random"}}


@pytest.fixture(scope="module")
def lib(motion_library_2000):
    return motion_library_2000


def _spec(lib, data=SPEC, seed=0):
    return parse_spec(data, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)], seed=seed)


def _valid(lib, seq):
    costs, _ = load_transitions(lib)
    c = costs.tocsr()
    for i, j in zip(seq[:-1], seq[1:]):
        row = c.indices[c.indptr[i]:c.indptr[i + 1]]
        assert j in row, f"{i} -> {j} is not a transition"


def test_same_seed_same_result_and_costs_only_go_down(lib):
    a = solve_animation(_spec(lib), [lib])
    b = solve_animation(_spec(lib), [lib])
    assert_array_equal(a.sequences[0], b.sequences[0])
    hist = np.array([h[2] for h in a.history])
    assert np.all(np.diff(hist[:-1]) < 0)  # every accepted change lowered the total
    assert hist[-1] == pytest.approx(hist[-2], rel=1e-9)
    assert hist[-1] < hist[0]
    assert a.stats["stopped"] == "iterations" and a.stats["iterations"] == 150
    _valid(lib, a.sequences[0])
    c = solve_animation(_spec(lib, seed=4), [lib])
    assert not np.array_equal(c.sequences[0], a.sequences[0])


def test_progress_and_cancel(lib):
    seen = []
    solve_animation(_spec(lib), [lib], progress=lambda f, m: seen.append(f))
    assert seen and all(0.0 <= f <= 1.0 for f in seen) and seen[-1] == 1.0
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 20

    with pytest.raises(Cancelled):
        solve_animation(_spec(lib), [lib], cancel=cancel)


def test_beam_search_keeps_to_the_graph_and_lengths(lib):
    data = dict(SPEC, actors=[{"name": "hamster", "start": [0.0, 0.0], "length": 2, "min_length": 1.5,
                               "max_length": 2.5}],
                constraints=[{"type": "location", "actor": "hamster", "target": [0.3, 0.3], "window": [1, 2]}])
    res = solve_animation(_spec(lib, data), [lib], method="beam")
    seq = res.sequences[0]
    assert 45 <= len(seq) <= 75
    _valid(lib, seq)
    model = res.model
    best, cost = beam_search(model, 0, width=4)
    model.set_sequence(0, best)
    assert cost == pytest.approx(model.total())


def test_replacement_beats_its_beam_initialisation(lib):
    data = dict(SPEC, optimizer={"max_iterations": 300, "n_nearest": 60, "init": "beam", "init_width": 4})
    res = solve_animation(_spec(lib, data), [lib])
    hist = [h[2] for h in res.history]
    assert hist[-1] < hist[0]


@pytest.mark.slow
@pytest.mark.parametrize("fixed", ["start", "end"])
def test_failed_tries_grow_into_sibling_batches(lib, monkeypatch, fixed):
    # After runs of failures, middle pieces of several lengths sharing a head (fixed
    # start) or a tail (fixed end) are scored together; what they keep must still be
    # what the total says.
    import core.search.replacement as op
    sizes = []
    name = "siblings" if fixed == "start" else "stack_pieces"
    real = getattr(op, name)

    def spy(*args):
        sizes.append(len(args[-1]) if fixed == "start" else len(args[0]))
        return real(*args)

    monkeypatch.setattr(op, name, spy)
    actor = {"name": "hamster", fixed: [0.0, 0.0], "length": 3}
    data = dict(SPEC, actors=[actor], optimizer={"patience": 300, "n_nearest": 60, "init": "beam"})
    res = solve_animation(_spec(lib, data), [lib])
    assert sizes and max(sizes) >= 4
    hist = np.array([h[2] for h in res.history])
    assert np.all(np.diff(hist[:-1]) < 0)
    assert hist[-1] == pytest.approx(hist[-2], rel=1e-9)  # the running total matches a recount
    assert res.stats["stopped"] == "patience"
    _valid(lib, res.sequences[0])


@pytest.mark.slow
def test_restarts_end_when_they_stop_paying(lib):
    # With time left every run converged, so random restarts follow; three in a row
    # that do not beat the best by 1% end the solve long before its limit.
    data = dict(SPEC, optimizer={"patience": 40, "n_nearest": 60, "init": "both", "time_limit": 300})
    seen = []
    res = solve_animation(_spec(lib, data), [lib], progress=lambda f, m: seen.append((f, m)))
    runs = res.stats["runs"]
    # The bar never goes back and does not sit at 100% while restarts still run.
    fr = [f for f, _ in seen]
    assert np.all(np.diff(fr) >= 0) and fr[-1] == 1.0
    assert max(f for f, m in seen if m.startswith("run ")) < 1.0
    # ended by the restarts' rule, not by the time limit
    assert res.stats["stopped"] == "patience" and all(r["stopped"] == "patience" for r in runs)
    assert [r["init"] for r in runs[:2]] == ["beam", "random"] and len(runs) >= 4
    best_before = min(r["total"] for r in runs[:-3])
    assert all(r["total"] >= 0.99 * best_before for r in runs[-3:])
    assert res.stats["total"] == pytest.approx(min(r["total"] for r in runs))


def test_unmet_spec_gets_wider_starts_and_progress_never_goes_back(lib):
    # Nobody walks 3 m in 1 s: the spec stays unmet, so beam searches 4 and 16 times
    # wider are tried after the first two runs, without a time limit.
    data = dict(SPEC, constraints=[{"type": "location", "actor": "hamster", "target": [3.0, 0.0], "window": [1, 2]}],
                optimizer={"patience": 30, "n_nearest": 60, "init": "both", "init_width": 2})
    seen = []
    res = solve_animation(_spec(lib, data), [lib], progress=lambda f, m: seen.append(f))
    assert [r["init"] for r in res.stats["runs"]] == ["beam", "random", "beam8", "beam32"]
    assert res.model.breakdown()[1]["unmet"]
    assert np.all(np.diff(seen) >= 0) and seen[-1] == 1.0


def _follow(actor, leader):
    return {"type": "location", "actor": actor, "relative_to": leader, "offset": [0.0, 0.3]}


def test_formation_stages_put_leaders_first(lib):
    actors = [{"name": n, "start": [0.3 * i, 0.0], "length": 1} for i, n in enumerate("abcd")]
    data = dict(SPEC, actors=actors, constraints=[_follow("c", "b"), _follow("b", "a")],
                optimizer={"max_iterations": 5, "n_nearest": 20, "init": "random"})
    res = solve_animation(_spec(lib, data), [lib])
    stages = formation_stages(res.model)
    assert [s.tolist() for s in stages] == [[0, 3], [1], [2]]
    # a budget spent inside the first stage still returns every actor's sequence
    assert res.stats["stopped"] == "iterations"
    assert len(res.sequences) == 4 and all(len(s) == 30 for s in res.sequences)
    # followers in a loop have no leader: the spec is refused before any solve (core.spec)
    cyc = dict(data, constraints=[_follow("a", "b"), _follow("b", "a")])
    with pytest.raises(SpecError, match="follow each other in a loop"):
        _spec(lib, cyc)


@pytest.mark.slow
def test_a_time_limit_leaves_followers_their_stage_and_a_world_offset_follower_copies_its_leader(lib,
                                                                                                counting_clock):
    # A leader that never converges (patience beyond the budget) used to spend the whole time
    # limit in the first stage: the follower kept its first guess. Now each earlier stage gets its
    # share, and a follower at a world offset, same library, plays its leader's own sprites.
    # The clock counts readings (2 ms each), so the limit is the same work on any machine.
    pts = [[0.0, 0.0], [0.7, 0.15], [1.2, 0.6]]
    data = {"time_unit": "seconds",
            "actors": [{"name": "leader", "start": pts[0], "length": 3, "min_length": 2},
                       {"name": "follower", "start": [0.0, 0.4], "length": 3, "min_length": 2}],
            "constraints": [{"type": "path", "actor": "leader", "points": pts, "distance_strength": 1000.0,
                             "remaining_strength": 1000.0},
                            {"type": "location", "actor": "follower", "relative_to": "leader",
                             "offset": [0.0, 0.4], "strength": 2000.0, "tolerance": 0.04,
                             "in_step": True}],  # the copy frame for frame (by default it starts 0.5 s in)
            "optimizer": {"patience": 10 ** 9, "time_limit": 6.0, "n_nearest": 60, "init": "beam"}}
    res = solve_animation(_spec(lib, data), [lib])
    assert res.stats["stopped"] == "time"
    lead, follow = res.sequences
    row = next(r for r in res.model.breakdown() if r["type"] == "location")
    # the leader may have moved on since the follower's last turn, but not far
    assert np.mean(follow == lead) > 0.5
    assert row["measures"]["mean_distance"] < 0.04 and not row["unmet"]


def test_assemble_and_fit_lengths():
    seqs, lengths = assemble_rows([(np.array([1, 2]), 2), (np.array([[5, 6, -1], [7, -1, -1]]), np.array([2, 1])),
                                   (np.array([9]), 1)])
    assert_array_equal(lengths, [5, 4])
    assert_array_equal(seqs, [[1, 2, 5, 6, 9], [1, 2, 7, 9, -1]])
    nxt = np.arange(1, 11) % 10
    prv = (np.arange(10) - 1) % 10
    out, n = fit_lengths(seqs, lengths, 5, 5, "start", nxt, prv)
    assert_array_equal(n, [5, 5])
    assert_array_equal(out[1], [1, 2, 7, 9, 0])
    out, n = fit_lengths(seqs, lengths, 3, 3, "end", nxt, prv)
    assert_array_equal(out, [[5, 6, 9], [2, 7, 9]])


def _write(tmp_path, name, obj):
    p = tmp_path / name
    p.write_text(json.dumps(obj))
    return str(p)


def test_solve_command_writes_a_complete_solution(lib, tmp_path, capsys):
    spec = _write(tmp_path, "spec.json", SPEC)
    out = tmp_path / "solution.json"
    assert cli.main(["solve", lib.path, "--spec", spec, "-o", str(out), "--seed", "2", "--quiet"]) == 0
    sol = json.loads(out.read_text())
    assert sol["format"] == "video-sprites-solution" and sol["seed"] == 2 and sol["fps"] == 30.0
    (actor,) = sol["actors"]
    assert actor["name"] == "hamster" and actor["length"] == 90 == len(actor["frames"])
    f0, f1 = actor["frames"][:2]
    assert f0["frame"] == 0 and f0["position"] == [0.0, 0.0]
    assert np.allclose(np.add(f0["position"], f0["velocity"]), f1["position"], atol=1e-6)
    assert f0["mirrored"] == bool(lib.mirrored[f0["sprite"]])
    types = [c["type"] for c in sol["costs"]]
    assert types == ["smoothness", "location", "location"]
    assert sol["total_cost"] == pytest.approx(sum(c["cost"] for c in sol["costs"]))
    assert sol["history"][0][1] == 0 and sol["history"][-1][2] == pytest.approx(sol["total_cost"])


def test_unmet_constraints_are_named(lib, tmp_path):
    data = dict(SPEC, constraints=[{"type": "location", "actor": "hamster", "target": [50.0, 0.0], "at": 1,
                                    "tolerance": 0.1}])
    res = solve_animation(_spec(lib, data), [lib])
    sol = solution_dict(res)
    assert sol["unmet"] and sol["unmet"][0].startswith("constraint 0 (location) of 'hamster': mean distance")


def test_solve_errors_are_one_line_and_write_nothing(lib, tmp_path, capsys):
    out = tmp_path / "solution.json"
    bad = dict(SPEC, constraints=[{"type": "warp", "actor": "hamster"}])
    assert cli.main(["solve", lib.path, "--spec", _write(tmp_path, "a.json", bad), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "actor 'hamster', constraint 0: unknown constraint type 'warp'" in err and len(err.splitlines()) == 1
    two = dict(SPEC, actors=[{"name": "hamster", "library": 1, "start": [0, 0], "length": 2}], constraints=[])
    assert cli.main(["solve", lib.path, "--spec", _write(tmp_path, "b.json", two), "-o", str(out)]) == 1
    assert "actor 'hamster': names library 1, but 1 library was given" in capsys.readouterr().err
    missing = dict(SPEC, actors=[{"name": "hamster", "library": "nowhere", "start": [0, 0], "length": 2}],
                   constraints=[])
    assert cli.main(["solve", "--spec", _write(tmp_path, "c.json", missing), "-o", str(out)]) == 1
    assert "actor 'hamster': sprite library" in capsys.readouterr().err
    assert not out.exists()


def test_library_without_transitions_names_the_actor(tmp_path, capsys):
    path = str(tmp_path / "bare")
    blank = np.zeros((4, 4, 4), np.uint8)
    with LibraryWriter(path, {"width": 4, "height": 4, "metres_per_pixel": 0.02, "ground_row": 3}, 30.0,
                       {"path": "x"}, {}) as w:
        for i in range(10):
            w.add(blank, blank[..., 0], (0.01 * i, 0), (0.05, 0.05), i)
        w.finish()
    spec = _write(tmp_path, "s.json", dict(SPEC, constraints=[]))
    out = tmp_path / "o.json"
    assert cli.main(["solve", path, "--spec", spec, "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "actor 'hamster': sprite library" in err and "has no transitions yet" in err
    assert not out.exists()
    lib = load_library(path)
    with pytest.raises(VideoSpritesError, match="actor 'hamster'"):
        solve_animation(_spec(lib), [lib])
