"""Formation followers in a loop are refused by the spec itself, so every front end refuses them.

A follower is a location constraint ``relative_to`` another actor. Followers
are solved after their leaders, so a loop of them (a follows b follows a) has
nobody to start from: ``parse_spec`` refuses it naming the actors, whether
the spec came from Blender or was written by hand for the command line.
"""

import json

import pytest

from core.errors import SpecError
from core.spec.parse import follow_loop, parse_spec
from video_sprites import cli

from motion_library import make_motion_library


def _spec(*links):
    """Actors a, b, c, d side by side; ``links`` are (follower, leader) pairs."""
    return {"actors": [{"name": n, "start": [0.3 * i, 0.0], "length": 10} for i, n in enumerate("abcd")],
            "constraints": [{"type": "location", "actor": f, "relative_to": lead, "offset": [0.0, 0.3],
                             "id": f"{f}-{lead}"} for f, lead in links]}


def _parse(data):
    return parse_spec(data, fps=30.0, library_count=1)


def test_a_chain_of_followers_is_a_formation():
    spec = _parse(_spec(("c", "b"), ("b", "a"), ("d", "a")))
    assert [c.relative_to for c in spec.constraints] == [1, 0, 0]


def test_two_actors_following_each_other_are_refused_naming_both():
    with pytest.raises(SpecError) as err:
        _parse(_spec(("a", "b"), ("b", "a")))
    assert str(err.value) == ("actor 'b', constraint 1 (location): actors follow each other in a loop "
                              "('a' follows 'b' follows 'a'): a formation needs a leader that follows nobody; "
                              "drop the 'relative_to' of one of these location constraints")
    # the fields point a front end at the constraint that closes the loop
    assert (err.value.actor, err.value.constraint, err.value.constraint_id) == ("b", 1, "b-a")


def test_a_longer_loop_names_every_actor_on_it_and_only_those():
    with pytest.raises(SpecError, match=r"a loop \('b' follows 'c' follows 'd' follows 'b'\)") as err:
        _parse(_spec(("a", "b"), ("b", "c"), ("c", "d"), ("d", "b")))
    assert err.value.actor == "d" and err.value.constraint_id == "d-b"


def test_follow_loop_finds_the_first_loop_in_name_order():
    assert follow_loop([]) is None
    assert follow_loop([("c", "b", 0), ("b", "a", 1)]) is None
    assert follow_loop([("b", "a", 0), ("a", "b", 1), ("d", "c", 2), ("c", "d", 3)]) == (["a", "b", "a"], 0)
    # a long chain stays within Python's recursion limit
    chain = [(f"n{k + 1:05d}", f"n{k:05d}", k) for k in range(5000)]
    assert follow_loop(chain) is None
    loop, closing = follow_loop(chain + [("n00000", "n05000", "back")])
    assert loop == ["n00000"] + [f"n{k:05d}" for k in range(5000, 0, -1)] + ["n00000"] and closing == 0


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return make_motion_library(str(tmp_path_factory.mktemp("loops") / "lib"), 200, seed=3)


def test_the_command_line_refuses_a_spec_with_a_follow_loop(lib, tmp_path, capsys):
    spec = tmp_path / "loop.json"
    spec.write_text(json.dumps(_spec(("a", "b"), ("b", "a"))))
    out = tmp_path / "solution.json"
    assert cli.main(["solve", lib.path, "--spec", str(spec), "-o", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "('a' follows 'b' follows 'a')" in err
    assert not out.exists()
