"""No twins (issue 25 item 4): actors of one library out of step, and formation followers' offset copies."""

import numpy as np
import pytest

from core.costs.model import CostModel
from core.costs.variety import TWIN_WINDOW_S, twin_window
from core.errors import SpecError
from core.search.replacement import Replacement
from core.search.solve import _graphs
from core.spec.parse import parse_spec

from motion_library import WALK_SPEED, solve_scene


def twin_share(sol, lib):
    """Share of output frames (two or more actors playing) where two show source frames within 0.5 s.

    Counted from the solution's sprites, independently of the term's own report.
    """
    src = np.asarray(lib.source_frame, np.int64)
    tracks = [{f["frame"]: int(src[f["sprite"]]) for f in a["frames"]} for a in sol["actors"]]
    window = TWIN_WINDOW_S * lib.fps
    shown = twins = 0
    for frame in sorted(set().union(*tracks)):
        vals = np.array([t[frame] for t in tracks if frame in t])
        if len(vals) < 2:
            continue
        shown += 1
        gap = np.abs(vals[:, None] - vals[None, :]) + np.eye(len(vals)) * 1e9
        twins += bool((gap <= window).any())
    return twins / shown


def speed_pair(seconds=6.0, variety=None):
    """Two actors of one library, both asked for speed, nothing else: every choice is free."""
    spec = {"time_unit": "seconds",
            "actors": [{"name": "a", "start": [0.0, 0.0], "length": seconds},
                       {"name": "b", "start": [2.0, 0.0], "length": seconds}],
            "constraints": [{"type": "speed", "actor": n, "strength": 1.0} for n in "ab"]}
    if variety is not None:
        spec["optimizer"] = {"variety": variety}
    return spec


def side_by_side(seconds=4.0, offset=(0.0, 0.5), variety=None, in_step=False):
    """A leader walking a line and a follower keeping its place beside it (a formation)."""
    pts = [[0.0, 0.0], [0.9 * WALK_SPEED * seconds, 0.0]]
    lengths = {"length": seconds, "min_length": 0.75 * seconds, "max_length": 1.25 * seconds}
    spec = {"time_unit": "seconds",
            "actors": [{"name": "leader", "start": pts[0], **lengths},
                       {"name": "follower", "start": list(offset), **lengths}],
            "constraints": [
                {"type": "path", "actor": "leader", "points": pts, "distance_strength": 1000.0,
                 "remaining_strength": 1000.0},
                {"type": "location", "actor": "follower", "relative_to": "leader", "offset": list(offset),
                 "strength": 2000.0, "tolerance": 0.1, "in_step": in_step}]}
    if variety is not None:
        spec["optimizer"] = {"variety": variety}
    return spec


def _variety_row(sol):
    return [c for c in sol["costs"] if c["type"] == "variety"]


def _constraints_met(sol):
    return [c["reason"] for c in sol["costs"] if c["unmet"]]


@pytest.mark.slow
def test_two_speedy_actors_of_one_library_are_not_twins(motion_library_2000):
    lib = motion_library_2000
    _, sol = solve_scene(speed_pair(), lib, patience=200, init="beam")
    share = twin_share(sol, lib)
    assert share <= 0.05
    assert _constraints_met(sol) == []
    (row,) = _variety_row(sol)
    assert row["measures"]["twin_share"] == pytest.approx(share)
    # Without the term the two play the footage's fastest runs together.
    _, off = solve_scene(speed_pair(variety=0), lib, patience=200, init="beam")
    assert _variety_row(off) == []
    assert twin_share(off, lib) >= 0.3


@pytest.mark.slow
def test_a_formation_keeps_its_place_out_of_step(motion_library_2000):
    lib = motion_library_2000
    _, sol = solve_scene(side_by_side(), lib, patience=100, init="beam")
    assert twin_share(sol, lib) <= 0.05
    assert _constraints_met(sol) == []
    follow = next(c for c in sol["costs"] if c["type"] == "location")
    assert follow["measures"]["mean_distance"] <= 0.1
    _, off = solve_scene(side_by_side(variety=0), lib, patience=100, init="beam")
    assert twin_share(off, lib) >= 0.2


@pytest.mark.slow
def test_same_seed_same_result(motion_library_2000):
    lib = motion_library_2000
    runs = [solve_scene(speed_pair(seconds=3.0), lib, patience=60, init="beam")[1] for _ in range(2)]
    seqs = [[[f["sprite"] for f in a["frames"]] for a in s["actors"]] for s in runs]
    assert seqs[0] == seqs[1]
    assert _variety_row(runs[0])[0]["cost"] == _variety_row(runs[1])[0]["cost"]


def _model(lib, spec_dict):
    spec = parse_spec(spec_dict, fps=lib.fps, library_count=1)
    return CostModel(spec, [lib], [_graphs(spec, [lib])[0]])


def _natural_run(lib, n):
    """The first ``n`` sprites of a natural run of the library (successor after successor)."""
    succ = np.asarray(lib.successor, np.int64)
    for s in range(len(succ)):
        seq = [s]
        while len(seq) < n and succ[seq[-1]] >= 0:
            seq.append(int(succ[seq[-1]]))
        if len(seq) == n:
            return np.array(seq, np.int64)
    raise AssertionError("no natural run that long")


def test_twin_steps_are_charged_and_counted(motion_library_2000):
    lib = motion_library_2000
    model = _model(lib, speed_pair(seconds=2.0))
    seq = _natural_run(lib, 60)
    model.set_sequence(0, seq)
    model.set_sequence(1, seq)
    (term,) = [t for t in model.terms if t.kind == "variety"]
    twin = term.report(model.world)
    assert twin.measures["twin_share"] == 1.0 and twin.cost > 0 and not twin.unmet
    # The same sprites mirrored count as the same source frames.
    mirrored = np.asarray(lib.mirrored)
    src = np.asarray(lib.source_frame)
    mirror_of = {(int(src[i]), bool(mirrored[i])): i for i in range(len(src))}
    flipped = np.array([mirror_of.get((int(src[i]), not mirrored[i]), i) for i in seq])
    assert (mirrored[flipped] != mirrored[seq]).all()
    model.set_sequence(1, flipped)
    assert term.report(model.world).measures["twin_share"] == 1.0
    # Actor a's part (each pair once) is what the total holds.
    assert model.actor_cost(0) == pytest.approx(sum(t.value(model.world) for t in model.terms_of[0]))
    # Far enough apart in the footage, no charge.
    far = _natural_run_far(lib, seq, 60)
    model.set_sequence(1, far)
    out = term.report(model.world)
    assert out.measures["twin_share"] == 0.0 and out.cost == 0.0


def _natural_run_far(lib, seq, n):
    src = np.asarray(lib.source_frame, np.int64)
    succ = np.asarray(lib.successor, np.int64)
    lo, hi = src[seq].min() - twin_window(lib.fps), src[seq].max() + twin_window(lib.fps)
    for s in range(len(succ)):
        run = [s]
        while len(run) < n and succ[run[-1]] >= 0:
            run.append(int(succ[run[-1]]))
        if len(run) == n and (src[run] < lo).all() | (src[run] > hi).all():
            return np.array(run, np.int64)
    raise AssertionError("no far run")


def test_variety_zero_turns_it_off_and_bad_values_are_refused(motion_library_2000):
    lib = motion_library_2000
    assert [t for t in _model(lib, speed_pair(variety=0)).terms if t.kind == "variety"] == []
    assert len([t for t in _model(lib, speed_pair()).terms if t.kind == "variety"]) == 1
    with pytest.raises(SpecError, match="'variety' must be non-negative"):
        parse_spec(speed_pair(variety=-1), fps=30.0)
    bad = side_by_side()
    bad["constraints"][1]["in_step"] = "yes"
    with pytest.raises(SpecError, match="'in_step' must be true or false"):
        parse_spec(bad, fps=30.0)


def _follower_climb(lib, tolerance, in_step=False):
    """A leader on a natural run (it turns), a follower on a run elsewhere; the climb's copy step."""
    spec = side_by_side(seconds=2.0, in_step=in_step)
    spec["constraints"][1]["tolerance"] = tolerance
    model = _model(lib, spec)
    lead = _natural_run(lib, 60)
    seqs = [lead, _natural_run_far(lib, lead, 60)]
    for a, s in enumerate(seqs):
        model.set_sequence(a, s)
    model.active[:] = True
    climb = Replacement(model, None, seqs, np.random.default_rng(0))
    climb.current[:] = [model.actor_cost(a) for a in range(2)]
    climb._try_leader_copies(1)
    return lead, climb


def test_a_follower_copies_its_leader_from_half_a_second_in(motion_library_2000):
    lib = motion_library_2000
    lead, climb = _follower_climb(lib, tolerance=10.0)
    shift = twin_window(lib.fps) + 1
    got = climb.seqs[1]
    # The leader's run from 0.5 s in, then the footage after it (natural successors) to its length.
    np.testing.assert_array_equal(got[:len(lead) - shift], lead[shift:])
    assert len(got) == len(lead)
    np.testing.assert_array_equal(got[1:], np.asarray(lib.successor)[got[:-1]])
    assert climb.formation == {}
    # In step, as before: frame for frame.
    lead, climb = _follower_climb(lib, tolerance=10.0, in_step=True)
    np.testing.assert_array_equal(climb.seqs[1], lead[:len(climb.seqs[1])])


def test_an_offset_copy_that_breaks_the_formation_gives_way_and_says_so(motion_library_2000):
    lib = motion_library_2000
    lead, climb = _follower_climb(lib, tolerance=1e-6)
    np.testing.assert_array_equal(climb.seqs[1], lead[:len(climb.seqs[1])])
    (line,) = climb.formation.values()
    assert line.startswith("follower: a copy of leader's sprites from 0.5 s in misses the formation's tolerance")
    assert "in step, which meets it" in line


def test_a_pair_asked_to_walk_in_step_is_not_charged(motion_library_2000):
    lib = motion_library_2000
    seq = _natural_run(lib, 60)
    for in_step, charged in ((False, True), (True, False)):
        model = _model(lib, side_by_side(seconds=2.0, in_step=in_step))
        model.set_sequence(0, seq)
        model.set_sequence(1, seq)
        (term,) = [t for t in model.terms if t.kind == "variety"]
        assert (term.report(model.world).cost > 0) == charged
        assert (model.actor_cost(1) > sum(t.value(model.world) for t in model.terms_of[1] if t is not term)) \
            == charged
