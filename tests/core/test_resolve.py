"""resolve_spec: library indices and paths, each library opened once, errors naming the actor."""

import copy
import os

import pytest

import core.spec.resolve as resolve_mod
from core.errors import SpecError, VideoSpritesError
from core.io.library import load_library, save_tags
from core.spec.resolve import ResolvedSpec, resolve_spec

from motion_library import write_tiny_library


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    root = tmp_path_factory.mktemp("resolve")
    a = write_tiny_library(str(root / "a"), n=20, seed=1)
    (root / "specs" / "libs").mkdir(parents=True)
    b = write_tiny_library(str(root / "specs" / "libs" / "b"), n=30, seed=2)
    save_tags(b, {"standing": [0, 1, 2]})
    return root, a, b


@pytest.fixture
def opened(monkeypatch):
    """Counts the libraries resolve_spec opens."""
    seen = []

    def counting(path, *args, **kw):
        seen.append(os.path.abspath(path))
        return load_library(path, *args, **kw)

    monkeypatch.setattr(resolve_mod, "load_library", counting)
    return seen


SPEC = {"time_unit": "seconds",
        "actors": [{"name": "hamster", "library": 0, "start": [0, 0], "length": 1},
                   {"name": "fly", "library": "libs/b", "end": [1, 1], "length": 0.5},
                   {"name": "moth", "library": "libs/b", "start": [2, 0], "length": 0.5}],
        "constraints": [{"type": "frame", "actor": "fly", "tag": "standing", "id": "f1"}]}


def test_indices_and_paths_resolve_and_each_library_opens_once(libs, opened):
    root, a, b = libs
    data = copy.deepcopy(SPEC)
    res = resolve_spec(data, [a], base_dir=str(root / "specs"), seed=5)
    assert isinstance(res, ResolvedSpec)
    assert res.paths == [os.path.abspath(a), os.path.abspath(b)]
    assert [len(lib) for lib in res.libraries] == [40, 60]  # mirrored copies double the sprites
    assert [x.library for x in res.spec.actors] == [0, 1, 1]
    assert opened == res.paths  # b, named by two actors, is opened once
    assert res.spec.fps == 30.0 and res.spec.actors[0].length == 30 and res.spec.seed == 5
    assert res.spec.constraints[0].id == "f1"
    assert data == SPEC  # the caller's dict is left as it was


def test_a_path_also_given_on_the_command_line_is_the_same_library(libs, opened):
    root, a, b = libs
    res = resolve_spec(SPEC, [a, b], base_dir=str(root / "specs"))
    assert res.paths == [os.path.abspath(a), os.path.abspath(b)]
    assert [x.library for x in res.spec.actors] == [0, 1, 1]
    assert len(opened) == 2


def test_cache_reuses_open_libraries(libs, opened):
    root, a, b = libs
    lib_b = load_library(b)
    cache = {os.path.abspath(b) + os.sep: lib_b}  # spelt with a trailing separator: the same folder
    res = resolve_spec(SPEC, [a], base_dir=str(root / "specs"), cache=cache)
    assert res.libraries[1] is lib_b
    assert opened == [os.path.abspath(a)]
    assert cache == {os.path.abspath(b) + os.sep: lib_b}


def test_tags_come_from_the_actor_library(libs):
    root, a, b = libs
    data = copy.deepcopy(SPEC)
    data["constraints"][0]["actor"] = "hamster"  # library a has no tags
    with pytest.raises(SpecError) as err:
        resolve_spec(data, [a], base_dir=str(root / "specs"))
    assert "actor 'hamster', constraint 0 (frame): library 0 has no sprites tagged ['standing']" in str(err.value)
    assert err.value.constraint_id == "f1"


def test_missing_library_names_the_actor(libs, tmp_path):
    root, a, b = libs
    data = copy.deepcopy(SPEC)
    data["actors"][1]["library"] = "nowhere"
    with pytest.raises(VideoSpritesError) as err:
        resolve_spec(data, [a], base_dir=str(tmp_path))
    assert str(err.value).startswith("actor 'fly': sprite library ")
    assert err.value.actor == "fly" and err.value.path == str(tmp_path / "nowhere")


def test_index_past_the_libraries_names_the_actor(libs):
    root, a, b = libs
    data = copy.deepcopy(SPEC)
    data["actors"][0]["library"] = 3
    with pytest.raises(SpecError) as err:
        resolve_spec(data, [a], base_dir=str(root / "specs"))
    assert str(err.value) == "actor 'hamster': names library 3, but 1 library was given"
    assert err.value.actor == "hamster"
    with pytest.raises(SpecError, match="the top level must be an object"):
        resolve_spec([1, 2], [a])
