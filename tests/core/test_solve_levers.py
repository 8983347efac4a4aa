"""The default start walks paths, and unmet or refused solves name the setting that helps (issue 22, item 7)."""

import numpy as np
import pytest

from core.costs.levers import LEVERS, topdown_without_turns
from core.costs.model import CostModel
from core.errors import VideoSpritesError
from core.io.library import load_library
from core.io.transition_store import load_transitions
from core.search.shortest_paths import TransitionGraph
from core.search.solve import start_for
from core.spec.parse import parse_spec

from motion_library import circle, make_tiny_library, solution_cost, solve_scene


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    # Run 0: 10 sprites going +x at 1 cm a frame; no transitions but the natural successors.
    return make_tiny_library(str(tmp_path_factory.mktemp("levers") / "tiny"), [])


def _model(lib, data):
    spec = parse_spec(data, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)], seed=0)
    costs, _ = load_transitions(lib)
    return CostModel(spec, [lib], [TransitionGraph(costs)])


def _circle(frames, max_length=None, radius=0.4):
    pts = circle(radius)
    actor = {"name": "walker", "start": pts[0].tolist(), "length": frames}
    if max_length is not None:
        actor.update(min_length=frames, max_length=max_length)
    return {"actors": [actor],
            "constraints": [{"type": "path", "actor": "walker", "points": pts.tolist(), "tolerance": 0.05,
                             "distance_strength": 1000.0, "remaining_strength": 300.0}]}


def test_auto_starts_from_the_reach_search_where_a_path_can_be_walked_under_a_budget(tiny):
    line = {"type": "path", "actor": "walker", "points": [[0, 0], [0.12, 0]]}
    walker = {"name": "walker", "start": [0, 0], "length": 10}
    walks = _model(tiny, {"actors": [walker], "constraints": [line]})
    assert start_for(walks, "auto", time_limit=60.0) == "reach"
    assert start_for(walks, "auto", max_iterations=500) == "reach"
    # left to converge, the solve walks what is still unwalked from its best: the reach start can wait
    assert start_for(walks, "auto") == "both"
    assert start_for(_model(tiny, {"actors": [walker]}), "auto", 60.0) == "both"
    windowed = dict(line, window=[0, 5])
    assert start_for(_model(tiny, {"actors": [walker], "constraints": [windowed]}), "auto", 60.0) == "both"
    ends = {"name": "walker", "end": [0, 0], "length": 10}  # a free start: the reach search cannot begin it
    assert start_for(_model(tiny, {"actors": [ends], "constraints": [line]}), "auto", 60.0) == "both"
    for chosen in ("both", "beam", "random", "reach"):
        assert start_for(walks, chosen) == chosen == start_for(walks, chosen, 60.0)


@pytest.mark.slow
def test_the_default_start_walks_a_path_that_beam_and_random_leave(motion_library_2000):
    # A 30-frame start on a 2.5 m circle with a budget of 20 tries: from the beam and random
    # starts ("both", the default before) the walk stops a quarter of the way round.
    lib, data = motion_library_2000, _circle(30, max_length=900)
    res, sol = solve_scene(data, lib, max_iterations=20, reach_width=50, init="both")
    assert solution_cost(sol, "path")["measures"]["remaining"] > 0.5 and sol["unmet"]
    # It stopped at its budget, not at the footage: the line says which setting gives more.
    assert LEVERS["max_iterations"] in sol["unmet"][0], sol["unmet"]
    res, sol = solve_scene(data, lib, max_iterations=20, reach_width=50)
    assert res.stats["start"] == "reach" and res.stats["runs"][0]["init"] == "reach"
    assert solution_cost(sol, "path")["measures"]["remaining"] <= 0.05 and sol["unmet"] == []
    _, again = solve_scene(data, lib, max_iterations=20, reach_width=50)
    assert [f["sprite"] for f in again["actors"][0]["frames"]] == [f["sprite"] for f in sol["actors"][0]["frames"]]


def test_a_walk_that_ends_short_names_a_longer_max_length_and_the_tolerance(tiny):
    # Ten sprites at 1 cm a frame walk 9 cm of a 12 cm line: 3 cm short, with every frame allowed played.
    data = {"actors": [{"name": "walker", "start": [0, 0], "length": 10}],
            "constraints": [{"type": "path", "actor": "walker", "points": [[0, 0], [0.12, 0]], "tolerance": 0.015}]}
    model = _model(tiny, data)
    model.set_sequence(0, np.arange(10))
    path = [c for c in model.breakdown() if c["type"] == "path"][0]
    assert path["unmet"]
    reason = path["reason"]
    assert "path not fully walked (0.03 m of 0.12 m left" in reason  # where it stops, as before
    # At the 0.27 m/s walked, 12 cm takes 13.3 frames.
    assert f"{LEVERS['max_length']} of about 14 frames (now 10)" in reason, reason
    assert f"{LEVERS['tolerance']} of 0.03 m or more (now 0.015 m)" in reason, reason
    assert LEVERS["turns"] not in reason  # not footage seen from above


@pytest.mark.slow
def test_a_path_too_fast_for_the_footage_names_a_slower_path_and_turned_copies(motion_library_2000):
    # 2.5 m in 2 s: faster than the footage walks. From above without turned copies, turns help too.
    lib = load_library(motion_library_2000.path)  # a copy: the session's library stays as it is
    assert not topdown_without_turns(lib)
    lib.manifest["camera"] = {"model": "topdown", "metres_per_pixel": 0.02, "image_size": [64, 64]}
    assert topdown_without_turns(lib)
    _, sol = solve_scene(_circle(60), lib, patience=50, reach_width=50)
    reason = solution_cost(sol, "path")["reason"]
    assert "a slower path (it asks 1.26 m/s over the 60 frames allowed; the footage usually walks" in reason, reason
    assert f"{LEVERS['max_length']} of about " in reason and "(now 60)" in reason, reason
    assert LEVERS["turns"] in reason and reason == sol["unmet"][0].split(": ", 1)[1], reason
    lib.manifest["params"] = dict(lib.manifest.get("params") or {}, turns=4)
    assert not topdown_without_turns(lib)


def test_no_sequence_long_enough_says_what_to_shorten(tiny):
    with pytest.raises(VideoSpritesError) as err:
        solve_scene({"actors": [{"name": "walker", "start": [0, 0], "length": 30}]}, tiny, init="beam")
    msg = str(err.value)
    assert "beam search found no sequence of 30 frames or more" in msg and err.value.actor == "walker"
    # The frame range sets the length here; the longest walk the footage has is 10 frames.
    assert f"shorten {LEVERS['length']} to " in msg and "(now 30)" in msg, msg
    assert LEVERS["transitions"] in msg
    with pytest.raises(VideoSpritesError, match=f"shorten {LEVERS['min_length']} to "):
        solve_scene({"actors": [{"name": "walker", "start": [0, 0], "length": 30, "min_length": 20}]}, tiny,
                    init="beam")
    with pytest.raises(VideoSpritesError) as err:
        solve_scene({"actors": [{"name": "walker", "start": [0, 0], "length": 30}]}, tiny, init="random")
    assert f"shorten {LEVERS['length']} to " in str(err.value) and err.value.actor == "walker"


@pytest.mark.slow
def test_the_default_start_keeps_half_a_time_limit_for_optimizing(motion_library_2000, counting_clock):
    # Every clock reading moves 2 ms: the reach search, a reading a step, cannot walk 2.5 m
    # in half of 0.3 s; the default then starts from the beam search and a random walk.
    data = _circle(30, max_length=900)
    res, _ = solve_scene(data, motion_library_2000, reach_width=50, time_limit=0.3)
    assert res.stats["start"] == "reach"
    assert [r["init"] for r in res.stats["runs"][:2]] == ["beam", "random"], res.stats["runs"]
    # Chosen by name, the reach search runs to the end, time limit or not.
    res, sol = solve_scene(data, motion_library_2000, reach_width=50, time_limit=0.3, init="reach")
    assert res.stats["runs"][0]["init"] == "reach" and solution_cost(sol, "path")["measures"]["remaining"] <= 0.05


def test_the_command_line_takes_init_and_says_what_to_shorten(tiny, tmp_path, capsys):
    import json

    from video_sprites import cli

    spec, out = tmp_path / "spec.json", tmp_path / "solution.json"
    line = {"type": "path", "actor": "walker", "points": [[0, 0], [0.08, 0]], "tolerance": 0.02}
    spec.write_text(json.dumps({"actors": [{"name": "walker", "library": 0, "start": [0, 0], "length": 10}],
                                "constraints": [line]}))
    for flags, start in (([], "both"), (["--time-limit", "30"], "reach"), (["--init", "random"], "random")):
        assert cli.main(["solve", tiny.path, "--spec", str(spec), "-o", str(out), "--quiet", *flags]) == 0
        assert json.loads(out.read_text())["stats"]["start"] == start
    out.unlink()
    spec.write_text(json.dumps({"actors": [{"name": "walker", "library": 0, "start": [0, 0], "length": 30}]}))
    capsys.readouterr()
    assert cli.main(["solve", tiny.path, "--spec", str(spec), "-o", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"shorten {LEVERS['length']} to " in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
