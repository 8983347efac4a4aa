"""Motion model, control costs and shortest-path sets, checked against hand computations."""

import os

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from core.costs.collision import _DIRECT_MEMBERS
from core.costs.model import CostModel
from core.costs.path import polyline_distance
from core.costs.state import Batch
from core.costs.motion import held_index, positions, step_frames
from core.search.moves import (ApproxPaths, candidates, part_batch, pick_move, random_sequence, siblings,
                               stack_pieces)
from core.search.shortest_paths import TransitionGraph, load_or_compute_paths
from core.spec.parse import parse_spec
from core.io.transition_store import load_transitions

from motion_library import make_motion_library, make_tiny_library



@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny library, its standing run tagged."""
    return make_tiny_library(str(tmp_path_factory.mktemp("tiny") / "lib"),
                             [(4, 15, 0.5), (9, 0, 0.2), (19, 10, 0.2), (6, 20, 0.3), (24, 7, 0.4), (24, 20, 0.1)],
                             tags={"standing": [20, 21, 22, 23, 24]})


def model_for(lib, data):
    spec = parse_spec(data, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)])
    costs, _ = load_transitions(lib)
    return CostModel(spec, [lib], [TransitionGraph(costs)])


def test_positions_fixed_start_and_end_match_a_loop(tiny):
    d = np.asarray(tiny.displacement, np.float64)
    seqs = np.array([[0, 1, 2, 3, 4, 15, 16], [10, 11, 12, -1, -1, -1, -1]])
    lengths = np.array([7, 3])
    p, v = positions(seqs, lengths, d, (1.0, 2.0), "start")
    for c in range(2):
        q = np.array([1.0, 2.0])
        for t in range(lengths[c]):
            assert_allclose(p[c, t], q, atol=1e-6)
            assert_allclose(v[c, t], d[seqs[c, t]], atol=1e-6)
            q = q + d[seqs[c, t]]
    assert_allclose(p[1, 3:], np.repeat(p[1, 2:3], 4, 0))  # held past the end
    assert_allclose(v[1, 3:], 0.0)
    pe, _ = positions(seqs, lengths, d, (5.0, 5.0), "end")
    assert_allclose(pe[0, 6], [5.0, 5.0])
    assert_allclose(pe[1, 2], [5.0, 5.0])
    assert_allclose(pe[0] - pe[0, 0], p[0] - p[0, 0], atol=1e-9)
    assert_array_equal(step_frames(lengths, 7, 30, "end")[:, 0], [24, 28])
    idx, inside = held_index(np.array([27, 28, 31]), np.array([28]), np.array([3]))
    assert_array_equal(idx, [[0, 0, 2]])
    assert_array_equal(inside, [[False, True, False]])


def test_location_and_frame_and_length_and_speed_costs(tiny):
    data = {"actors": [{"name": "a", "start": [0, 0], "length": 6, "min_length": 2, "max_length": 8}],
            "constraints": [
                {"type": "location", "actor": "a", "target": [0.05, 0.0], "window": [2, 5], "strength": 3},
                {"type": "frame", "actor": "a", "tag": "standing", "window": [0, 6], "strength": 2},
                {"type": "length", "actor": "a", "min_length": 8, "strength": 1.5},
                {"type": "speed", "actor": "a", "strength": 1.0, "reference_speed": 0.6}]}
    model = model_for(tiny, data)
    seq = np.array([4, 5, 6, 20, 21, 22])
    model.set_sequence(0, seq)
    p = model.world.batches[0].p[0]
    br = {e["type"]: e for e in model.breakdown()}
    assert_allclose(br["location"]["cost"], 3 * np.sum((p[2:5, 0] - 0.05) ** 2 + p[2:5, 1] ** 2))
    assert br["frame"]["cost"] == 2 * 3 and br["frame"]["measures"]["fraction_tagged"] == 0.5
    assert br["frame"]["unmet"]
    assert br["length"]["cost"] == 1.5 * 2 and br["length"]["unmet"]
    speeds = np.linalg.norm(np.asarray(tiny.displacement)[seq], axis=1) * 30
    assert_allclose(br["speed"]["cost"], np.sum(np.maximum(1 - speeds / 0.6, 0)))
    assert_allclose(br["smoothness"]["cost"], 0.3)
    assert_allclose(model.total(), sum(e["cost"] for e in br.values()))
    # The same costs for a batch of candidates at once.
    b = Batch(model.models[0], seq[None], np.array([6]))
    assert_allclose(model.actor_costs(0, b)[0], model.total())


def test_path_tracks_segments_and_charges_what_is_left(tiny):
    # An L: 4.5 cm along x, then up; the actor walks 5 steps along x then turns up.
    data = {"actors": [{"name": "a", "start": [0, 0], "length": 10}],
            "constraints": [{"type": "path", "actor": "a", "points": [[0, 0], [0.045, 0], [0.045, 1.0]],
                             "angle_strength": 1, "distance_strength": 10, "remaining_strength": 2}]}
    model = model_for(tiny, data)
    seq = np.array([0, 1, 2, 3, 4, 15, 16, 17, 18, 19])
    model.set_sequence(0, seq)
    term = model.terms[1]
    b = model.world.batches[0]
    ang, dist, seg, remaining = term._walk(b)
    # Step 5 sits at x = 0.05, past the corner: segment 1 from there on.
    assert_array_equal(seg[0], [0, 0, 0, 0, 0, 1, 1, 1, 1, 1])
    assert_allclose(ang[0, :5], 0.0, atol=1e-6)       # moving along x on segment 0
    assert_allclose(ang[0, 5:], 0.0, atol=1e-6)       # moving along y on segment 1
    assert_allclose(dist[0, :5], 0.0, atol=1e-10)
    assert_allclose(dist[0, 5:], 0.005 ** 2, rtol=1e-3)  # 5 mm right of segment 1's line
    walked_up = b.p[0, -1, 1]
    assert_allclose(remaining[0], 1.0 - walked_up, atol=1e-6)
    r = {e["type"]: e for e in model.breakdown()}["path"]
    assert_allclose(r["terms"]["remaining"], 2 * (1.0 - walked_up), atol=1e-6)
    assert r["unmet"] and "not fully walked" in r["reason"]
    # Walking along x past the corner instead: perpendicular distance to segment 1's line grows.
    model.set_sequence(0, np.arange(10))
    ang, dist, seg, _ = term._walk(model.world.batches[0])
    assert seg[0, -1] == 1
    assert dist[0, -1] > 0 and ang[0, -1] == pytest.approx(np.pi / 2)


def test_collision_cost_and_unmet_pairs(tiny):
    data = {"actors": [{"name": "a", "start": [0, 0], "length": 5}, {"name": "b", "start": [0.03, 0], "length": 5},
                       {"name": "c", "start": [5, 5], "length": 5}],
            "constraints": [{"type": "collision", "group": "all", "d_min": 0.05, "strength": 10}]}
    model = model_for(tiny, data)
    for a, s in enumerate([[0, 1, 2, 3, 4], [20, 21, 22, 23, 24], [10, 11, 12, 13, 14]]):
        model.set_sequence(a, np.array(s))
    pa, pb = model.world.batches[0].p[0], model.world.batches[1].p[0]
    d = np.linalg.norm(pa - pb, axis=1)
    want = 10 * np.sum(np.maximum(0.05 - d, 0))
    r = model.breakdown()[3]
    assert_allclose(r["cost"], want)
    assert r["unmet"] and r["measures"]["pairs"] == [["a", "b"]]
    assert r["measures"]["min_distance"] == pytest.approx(d.min())
    # Actor a's share: the same pair cost, seen from a with b and c fixed.
    assert_allclose(model.actor_costs(0, model.world.batches[0])[0] - 0.0, want)


@pytest.mark.parametrize("members", [4, 12])
def test_collision_penalties_match_every_pair(motion, members):
    # Actors crowded in one square metre, 40 candidate rows of one of them: the
    # per-frame lookup (few others) and the spatial hash (many) must both find
    # exactly the penalties of the all-pairs sum.
    assert (members - 1 <= _DIRECT_MEMBERS) == (members == 4)
    rng = np.random.default_rng(3)
    actors = [{"name": f"a{i}", "start": rng.uniform(-0.5, 0.5, 2).tolist(), "length": 40, "start_frame": i}
              for i in range(members)]
    data = {"actors": actors, "constraints": [{"type": "collision", "group": "all", "d_min": 0.3,
                                               "strength": 7}]}
    model = model_for(motion, data)
    for a in range(members):
        model.set_sequence(a, random_sequence(model.models[a], 40, rng))
    seqs = np.stack([random_sequence(model.models[0], 40, rng) for _ in range(40)])
    lengths = rng.integers(10, 41, 40)
    seqs[np.arange(40)[None, :] >= lengths[:, None]] = -1
    batch = Batch(model.models[0], seqs, lengths)
    term = next(t for t in model.terms if t.kind == "collision")  # after it: the variety term
    frames, got = term.frame_costs(0, batch, model.world)
    w = model.world
    gi = w.index(batch.frames)
    ok = batch.mask & (gi >= 0) & (gi < w.span)
    gi = np.clip(gi, 0, w.span - 1)
    op, pres = w.p[1:][:, gi], w.present[1:][:, gi] & ok[None]
    dist = np.linalg.norm(op - batch.p[None], axis=-1)
    want = 7 * np.where(pres, np.maximum(0.3 - dist, 0.0), 0.0).sum(axis=0)
    assert want.sum() > 1.0  # the scene does crowd
    assert_allclose(got, want, atol=1e-12)


def test_polyline_distance():
    line = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert_allclose(polyline_distance(np.array([[0.5, 0.2], [2.0, 0.5], [-1, 0]]), line), [0.2, 1.0, 1.0])


@pytest.fixture(scope="module")
def motion(tmp_path_factory):
    return make_motion_library(str(tmp_path_factory.mktemp("motion") / "lib"), 2000, seed=5)


def test_sets_are_nearest_first_and_paths_cost_what_they_say(motion):
    costs, _ = load_transitions(motion)
    g = TransitionGraph(costs).with_node_penalty(np.full(len(motion), 0.05))
    ps = load_or_compute_paths(motion, g, 40)
    for i in (3, 500, 1999):
        tg, d = ps.forward(i)
        ok = tg >= 0
        assert tg[0] == i and d[0] == 0
        assert np.all(np.diff(d[ok]) >= -1e-6)
        paths, lengths = ps.forward_paths(i, np.nonzero(ok)[0])
        for row, n, dist in zip(paths, lengths, d[ok]):
            seq = row[:n]
            assert seq[0] == i
            assert_allclose(g.pair_costs(seq[:-1], seq[1:]).sum(), dist, rtol=1e-5, atol=1e-5)
        bt, bd = ps.backward(i)
        okb = bt >= 0
        bpaths, blen = ps.backward_paths(i, np.nonzero(okb)[0])
        for row, n, dist in zip(bpaths, blen, bd[okb]):
            assert row[n - 1] == i
            assert_allclose(g.pair_costs(row[:n - 1], row[1:n]).sum(), dist, rtol=1e-5, atol=1e-5)
        # A subset of slots, asked for again (the row's paths are kept built), is the same
        # rows cut to their own longest path.
        some = np.nonzero(ok)[0][::3]
        sp, sl = ps.forward_paths(i, some)
        assert_array_equal(sl, lengths[::3])
        assert sp.shape[1] == sl.max()
        assert_array_equal(sp, paths[::3, :sp.shape[1]])


def test_path_cache_is_written_reused_and_keyed(motion):
    costs, _ = load_transitions(motion)
    g = TransitionGraph(costs)
    folder = os.path.join(motion.transitions_dir, "paths_N30")
    a = load_or_compute_paths(motion, g, 30, variant="plain")
    assert os.path.isfile(os.path.join(folder, "paths.json"))
    stamp = os.path.getmtime(os.path.join(folder, "fwd_targets.npy"))
    b = load_or_compute_paths(motion, g, 30, variant="plain")
    assert os.path.getmtime(os.path.join(folder, "fwd_targets.npy")) == stamp
    assert isinstance(b._fwd.targets, np.memmap)
    assert_array_equal(a._fwd.targets, b._fwd.targets)
    assert_array_equal(a._bwd.parent, b._bwd.parent)
    c = load_or_compute_paths(motion, g.with_node_penalty(np.full(len(motion), 0.1)), 30, variant="other")
    assert not isinstance(c._fwd.targets, np.memmap)  # another variant: recomputed, not the cached one
    assert not any(n.endswith(".pkl") for n in os.listdir(folder))


def test_changed_part_scores_equal_full_scores(motion):
    """Candidates scored on their changed part plus cached costs score as whole sequences do."""
    costs, _ = load_transitions(motion)
    graph = TransitionGraph(costs)
    ps = load_or_compute_paths(motion, graph.with_node_penalty(np.full(len(motion), 0.05)), 60, use_cache=False)
    for fixed, extra in (("start", [{"type": "path", "actor": "h", "points": [[0, 0], [0.5, 0], [0.5, 0.5]],
                                      "window": [10, 90]}]), ("end", [])):
        data = {"actors": [{"name": "h", fixed: [0, 0], "length": 80, "min_length": 50, "max_length": 100},
                           {"name": "o", "start": [0.1, 0], "length": 80}],
                "constraints": extra + [
                    {"type": "location", "actor": "h", "target": [1, 1], "window": [30, 60]},
                    {"type": "location", "actor": "o", "relative_to": "h", "offset": [0.2, 0]},
                    {"type": "collision", "actors": ["h", "o"], "d_min": 0.3, "strength": 10},
                    {"type": "length", "actor": "h", "min_length": 90},
                    {"type": "speed", "actor": "h", "strength": 0.5}]}
        spec = parse_spec(data, fps=30.0)
        model = CostModel(spec, [motion], [graph])
        paths = ApproxPaths(model, {0: ps}, 60)
        rng = np.random.default_rng(1)
        for a in range(2):
            model.set_sequence(a, random_sequence(model.models[a], 80, rng))
        assert model.reusable(0)
        tested = 0
        for _ in range(40):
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
            # The same rows built without the shared head score the same.
            part, plen, head = candidates(model, paths, 0, seq, kind, k, l, drop_head=True)
            assert head == (k if model.models[0].spec.fixed == "start" else 0)
            assert_array_equal(plen, lengths - head)
            assert_array_equal(part, full[:, head:head + part.shape[1]])
            hb = part_batch(model, 0, seq, kind, k, l, part, plen, head)
            assert_allclose(model.actor_costs(0, hb), whole, rtol=1e-9, atol=1e-7)
            tested += 1
            b = int(np.argmin(whole))
            model.set_sequence(0, full[b, :lengths[b]])
        assert tested >= 10


@pytest.mark.parametrize("frame_window", [None, [0, 17]])
def test_sibling_moves_score_as_separate_moves(motion, frame_window):
    """Middle pieces of several lengths from one step, scored in one batch, cost what each scores alone.

    With a frame constraint over steps 0-16 the shorter pieces (mostly inside it)
    come from other path sets than the longest.
    """
    costs, _ = load_transitions(motion)
    graph = TransitionGraph(costs)
    ps = load_or_compute_paths(motion, graph.with_node_penalty(np.full(len(motion), 0.05)), 60, use_cache=False)
    extra = [] if frame_window is None else [{"type": "frame", "actor": "h", "tag": "standing",
                                              "window": frame_window}]
    data = {"actors": [{"name": "h", "start": [0, 0], "length": 80, "min_length": 50, "max_length": 100}],
            "constraints": [{"type": "path", "actor": "h", "points": [[0, 0], [0.5, 0], [0.5, 0.5]]},
                            {"type": "speed", "actor": "h", "strength": 0.5}] + extra}
    model = CostModel(parse_spec(data, fps=30.0, library_tags=[set(motion.tags)]), [motion], [graph])
    paths = ApproxPaths(model, {0: ps}, 60)
    rng = np.random.default_rng(2)
    model.set_sequence(0, random_sequence(model.models[0], 80, rng))
    seq = model.world.seqs[0]
    k, ends = 10, [14, 20, 33]
    rows, lengths, head = siblings(model, paths, 0, seq, k, ends)
    assert head == k
    got = model.actor_costs(0, part_batch(model, 0, seq, "middle", k, ends[0], rows, lengths, head))
    got = {tuple(r[:n]): c for r, n, c in zip(rows, lengths, got)}
    assert len(got) == len(rows)  # each row once
    want = {}
    for l in ends:
        full, ln, _ = candidates(model, paths, 0, seq, "middle", k, l)
        assert np.all(full[:, :k] == seq[:k])
        costs = model.actor_costs(0, Batch(model.models[0], full, ln))
        want.update({tuple(r[k:n]): c for r, n, c in zip(full, ln, costs)})
    assert set(got) == set(want) and len(want) > 20
    assert_allclose([got[r] for r in want], list(want.values()), rtol=1e-9, atol=1e-7)


def test_fixed_end_siblings_score_as_separate_moves(motion):
    """Middle pieces of several lengths into one step of a fixed-end actor share its tail: one batch."""
    costs, _ = load_transitions(motion)
    graph = TransitionGraph(costs)
    ps = load_or_compute_paths(motion, graph.with_node_penalty(np.full(len(motion), 0.05)), 60, use_cache=False)
    data = {"actors": [{"name": "f", "end": [0.5, 0.5], "length": 80, "min_length": 50, "max_length": 100}],
            "constraints": [{"type": "location", "actor": "f", "target": [0, 0], "window": [0, 10]},
                            {"type": "speed", "actor": "f", "strength": 0.5}]}
    model = CostModel(parse_spec(data, fps=30.0), [motion], [graph])
    paths = ApproxPaths(model, {0: ps}, 60)
    model.set_sequence(0, random_sequence(model.models[0], 80, np.random.default_rng(3)))
    seq = model.world.seqs[0]
    l, starts = 60, [52, 41, 20]
    assert model.reusable(0)
    found = [candidates(model, paths, 0, seq, "middle", k, l) for k in starts]
    rows, lengths, head = stack_pieces(found, 0)
    got = model.actor_costs(0, part_batch(model, 0, seq, "middle", starts[0], l, rows, lengths))
    got = {tuple(r[:n]): c for r, n, c in zip(rows, lengths, got)}
    assert head == 0 and len(got) == len(rows)
    found = [c for c in found if c is not None]
    assert len(found) >= 2
    want = {}
    for full, ln, _ in found:
        assert np.all(full[np.arange(len(full))[:, None], ln[:, None] - 80 + l + np.arange(80 - l)] == seq[l:])
        costs = model.actor_costs(0, Batch(model.models[0], full, ln))
        want.update({tuple(r[:n]): c for r, n, c in zip(full, ln, costs)})
    assert set(got) == set(want) and len(want) > 20
    assert_allclose([got[r] for r in want], list(want.values()), rtol=1e-9, atol=1e-7)


def test_a_follower_that_ends_before_its_leader_pays_for_the_frames_it_misses(motion):
    """Without the frames after its end, the cheapest formation was the shortest follower."""
    costs, _ = load_transitions(motion)
    graph = TransitionGraph(costs)
    data = {"actors": [{"name": "h", "start": [0, 0], "length": 60, "min_length": 30, "max_length": 90},
                       {"name": "o", "start": [0.2, 0], "length": 40, "min_length": 20, "max_length": 90}],
            "constraints": [{"type": "location", "actor": "o", "relative_to": "h", "offset": [0.2, 0],
                             "strength": 3.0}]}
    model = CostModel(parse_spec(data, fps=30.0), [motion], [graph])
    rng = np.random.default_rng(4)
    for a, n in ((0, 60), (1, 40)):
        model.set_sequence(a, random_sequence(model.models[a], n, rng))
    ph, po = model.world.batches[0].p[0], model.world.batches[1].p[0]
    off = np.array([0.2, 0.0])
    within = np.sum((po - ph[:40] - off) ** 2)
    after = np.sum((po[-1] - ph[40:] - off) ** 2)  # it stands where it stopped while h walks on
    row = next(r for r in model.breakdown() if r["type"] == "location")
    assert_allclose(row["cost"], 3.0 * (within + after), rtol=1e-9)
    assert_allclose(model.total(), sum(t.value(model.world) for t in model.terms))
    # both actors' scores see it, whole or on a changed part
    for a in (0, 1):
        assert_allclose(model.actor_cost(a) - model.actor_costs(a, Batch.single(model.models[a],
                                                                                model.world.seqs[a]))[0], 0.0)
    paths = ApproxPaths(model, {0: load_or_compute_paths(motion, graph.with_node_penalty(np.full(len(motion), 0.05)),
                                                         60, use_cache=False)}, 60)
    tested = 0
    for _ in range(60):
        a = int(rng.integers(2))
        seq = model.world.seqs[a]
        kind, k, l = pick_move(rng, len(seq), True, True)
        cand = candidates(model, paths, a, seq, kind, k, l)
        if cand is None:
            continue
        full, lengths, _ = cand
        pb = part_batch(model, a, seq, kind, k, l, full, lengths)
        if pb is None:
            continue
        assert_allclose(model.actor_costs(a, pb), model.actor_costs(a, Batch(model.models[a], full, lengths)),
                        rtol=1e-9, atol=1e-7)
        tested += 1
    assert tested >= 10
    # a follower as long as its leader misses nothing
    model.set_sequence(1, model.world.seqs[0].copy())
    row = next(r for r in model.breakdown() if r["type"] == "location")
    assert_allclose(row["measures"]["mean_distance"], 0.0, atol=1e-9)
