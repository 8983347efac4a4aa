"""Animation spec parsing and validation: clear errors naming the actor and constraint."""

import copy

import numpy as np
import pytest
from numpy.testing import assert_allclose

from core.errors import SpecError, VideoSpritesError
from core.spec.parse import library_refs, parse_spec
from core.spec.types import CollisionSpec, FrameSpec, LocationSpec, PathSpec

BASE = {
    "time_unit": "seconds",
    "actors": [
        {"name": "hamster", "library": 0, "start": [0.0, 0.0], "length": 4, "max_length": 6},
        {"name": "fly", "library": 1, "end": [1.0, 2.0], "length": 2, "end_frame": 3},
    ],
    "constraints": [
        {"type": "location", "actor": "hamster", "target": [1, 1], "window": [1, 2], "strength": 2},
        {"type": "path", "actor": "hamster", "points": [[0, 0], [1, 0], [1, 1]]},
        {"type": "collision", "group": "all", "d_min": 0.2, "strength": 50},
        {"type": "frame", "actor": "hamster", "tag": "standing", "window": [3, 4], "strength": 5},
        {"type": "length", "actor": "fly", "min_length": 1.5},
        {"type": "speed", "actor": "fly", "strength": 0.5, "reference_speed": 0.8},
        {"type": "location", "actor": "fly", "relative_to": "hamster", "offset": [0.2, 0], "strength": 10},
        {"type": "location", "actor": "hamster", "track": [[0, 0, 0], [2, 1, 0]], "at": 1},
    ],
}


def parse(data, **kw):
    kw.setdefault("fps", 30.0)
    kw.setdefault("library_count", 2)
    kw.setdefault("library_tags", [{"standing"}, set()])
    return parse_spec(data, **kw)


def test_valid_spec_converts_seconds_to_frames():
    spec = parse(BASE)
    h, f = spec.actors
    assert (h.fixed, h.anchor_frame, h.length, h.min_length, h.max_length) == ("start", 0, 120, 120, 180)
    assert (f.fixed, f.anchor_frame, f.length, f.library) == ("end", 90, 60, 1)
    assert f.frame_range == (31, 91)
    loc, path, col, frame, length, speed, rel, track = spec.constraints
    assert isinstance(loc, LocationSpec) and loc.window == (30, 60) and loc.strength == 2.0
    assert isinstance(path, PathSpec) and path.points.shape == (3, 2)
    assert isinstance(col, CollisionSpec) and col.actors == (0, 1)
    assert isinstance(frame, FrameSpec) and frame.window == (90, 120) and frame.tags == ("standing",)
    assert length.min_length == 45
    assert speed.reference_speed == 0.8
    assert rel.relative_to == 0 and rel.offset == (0.2, 0.0)
    assert track.window == (30, 31)
    assert_allclose(track.track[:, 0], [0, 60])
    assert [c.index for c in spec.constraints] == list(range(8))


def test_frames_are_the_default_time_unit_and_seed_override():
    data = copy.deepcopy(BASE)
    del data["time_unit"]
    data["actors"][0]["length"] = 40
    data["actors"][0]["max_length"] = 60
    data["constraints"] = data["constraints"][:1]
    spec = parse(data, seed=7)
    assert spec.actors[0].length == 40 and spec.constraints[0].window == (1, 2)
    assert spec.seed == 7


def _with(constraint=None, actor=None, index=0):
    data = copy.deepcopy(BASE)
    if constraint is not None:
        data["constraints"][index] = constraint
    if actor is not None:
        data["actors"][0] = actor
    return data


@pytest.mark.parametrize("constraint, message", [
    ({"type": "teleport", "actor": "hamster"},
     "actor 'hamster', constraint 0: unknown constraint type 'teleport'"),
    ({"type": "location", "actor": "hamster", "target": [1, 1], "strength": -1},
     "actor 'hamster', constraint 0 (location): 'strength' must be non-negative, got -1"),
    ({"type": "path", "actor": "hamster", "points": []},
     "actor 'hamster', constraint 0 (path): path needs at least 2 points"),
    ({"type": "path", "actor": "hamster", "points": [[0, 0], [0, 0], [1, 1]]},
     "actor 'hamster', constraint 0 (path): path segment 0 has zero length"),
    ({"type": "location", "actor": "hamster", "target": [1, 1], "window": [5, 9]},
     "actor 'hamster', constraint 0 (location): window [150, 270) frames lies outside actor 'hamster'"),
    ({"type": "location", "actor": "hamster", "target": [1, 1], "window": [2, 1]},
     "window [60, 30) frames is empty"),
    ({"type": "location", "actor": "ghost", "target": [1, 1]},
     "actor 'ghost', constraint 0 (location): 'actor' must name an actor of the spec, got 'ghost'"),
    ({"type": "location", "actor": "hamster"},
     "give exactly one of 'target', 'track' or 'relative_to'"),
    ({"type": "collision", "actors": ["hamster", "nobody"], "d_min": 0.1},
     "constraint 0 (collision): names no such actor 'nobody'"),
    ({"type": "collision", "actors": ["hamster", "fly"]},
     "constraint 0 (collision): 'd_min' is required"),
    ({"type": "frame", "actor": "fly", "tag": "standing"},
     "actor 'fly', constraint 0 (frame): library 1 has no sprites tagged ['standing']"),
    ({"type": "path", "actor": "hamster", "points": [[0, 0], [1, 0]], "colour": "red"},
     "actor 'hamster', constraint 0 (path): unknown keys ['colour']"),
])
def test_bad_constraints_name_actor_and_constraint(constraint, message):
    with pytest.raises(VideoSpritesError) as err:
        parse(_with(constraint))
    assert message in str(err.value)


@pytest.mark.parametrize("actor, message", [
    ({"name": "hamster", "library": 5, "start": [0, 0], "length": 4},
     "actor 'hamster': names library 5, but 2 libraries were given"),
    ({"name": "hamster", "start": [0, 0], "end": [1, 1], "length": 4},
     "actor 'hamster': give exactly one of 'start'"),
    ({"name": "hamster", "start": [0, 0]}, "actor 'hamster': 'length' is required"),
    ({"name": "hamster", "start": [0, 0], "length": 4, "min_length": 5},
     "actor 'hamster': lengths must satisfy"),
    ({"name": "hamster", "start": [0, "x"], "length": 4}, "actor 'hamster': 'start' must be [x, y]"),
    ({"name": "hamster", "start": [0, 0], "length": 4, "start_sprite": -3},
     "actor 'hamster': 'start_sprite' must be a sprite index"),
])
def test_bad_actors_are_named(actor, message):
    data = _with(actor=actor)
    data["constraints"] = []
    with pytest.raises(VideoSpritesError) as err:
        parse(data)
    assert message in str(err.value)


def test_duplicate_actor_names_and_unknown_optimizer_option():
    data = copy.deepcopy(BASE)
    data["actors"][1]["name"] = "hamster"
    data["constraints"] = []
    with pytest.raises(VideoSpritesError, match="actor 'hamster': two actors have this name"):
        parse(data)
    data = copy.deepcopy(BASE)
    data["optimizer"] = {"patiense": 3}
    with pytest.raises(VideoSpritesError, match="unknown option 'patiense'"):
        parse(data)


def test_library_refs_resolve_paths_relative_to_the_spec(tmp_path):
    refs = library_refs({"actors": [{"name": "a", "library": "libs/hamster"}, {"name": "b"}]}, str(tmp_path))
    assert refs == [str(tmp_path / "libs" / "hamster"), 0]
    with pytest.raises(VideoSpritesError, match="'actors' must be a non-empty list"):
        library_refs({"actors": []})


def test_path_points_are_copied_into_float_arrays():
    spec = parse(BASE)
    pts = spec.constraints[1].points
    assert pts.dtype == np.float64
    assert_allclose(pts, [[0, 0], [1, 0], [1, 1]])


def test_spec_errors_carry_the_actor_and_constraint():
    data = _with({"type": "path", "actor": "hamster", "points": [], "id": "row-7"}, index=1)
    with pytest.raises(SpecError) as err:
        parse(data)
    e = err.value
    assert str(e) == "actor 'hamster', constraint 1 (path): path needs at least 2 points"
    assert (e.actor, e.constraint, e.constraint_id) == ("hamster", 1, "row-7")
    # no id: the field is None; a collision names no single actor
    with pytest.raises(SpecError) as err:
        parse(_with({"type": "collision", "actors": ["hamster", "fly"]}, index=2))
    assert (err.value.actor, err.value.constraint, err.value.constraint_id) == (None, 2, None)
    with pytest.raises(SpecError) as err:
        parse(_with({"type": "teleport", "actor": "fly", "id": "t"}, index=3))
    assert (err.value.actor, err.value.constraint, err.value.constraint_id) == ("fly", 3, "t")
    data = _with(actor={"name": "hamster", "start": [0, 0]})
    with pytest.raises(SpecError) as err:
        parse(data)
    assert (err.value.actor, err.value.constraint) == ("hamster", None)
    with pytest.raises(SpecError) as err:
        library_refs({"actors": [{"name": "fly", "library": 2.5}]})
    assert err.value.actor == "fly"


def test_constraint_ids_are_kept_and_checked():
    data = copy.deepcopy(BASE)
    for k, c in enumerate(data["constraints"]):
        if k % 2 == 0:
            c["id"] = f"uid-{k}"
    spec = parse(data)
    assert [c.id for c in spec.constraints] == ["uid-0", None, "uid-2", None, "uid-4", None, "uid-6", None]
    for bad in ("", 3, None):
        data["constraints"][1]["id"] = bad
        with pytest.raises(SpecError) as err:
            parse(data)
        assert f"actor 'hamster', constraint 1 (path): 'id' must be a non-empty string, got {bad!r}" == str(err.value)
        assert err.value.constraint == 1 and err.value.constraint_id is None
