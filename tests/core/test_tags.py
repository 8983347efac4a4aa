"""Pose-group tags: source-frame ranges in, sprite indices (mirrors included) out."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from core.errors import VideoSpritesError
from core.io.library import load_library
from core.io.tags import parse_frame_ranges, tag_frames, untag

from motion_library import write_tiny_library

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def lib_path(tmp_path):
    path = str(tmp_path / "tiny")
    write_tiny_library(path, n=40)
    return path


def test_parse_frame_ranges():
    assert parse_frame_ranges("120-180, 300,310 - 340") == [(120, 180), (300, 300), (310, 340)]
    for bad in ["", "a-b", "5-3", "1-2-3", "-4", "3,,4"]:
        with pytest.raises(VideoSpritesError, match="frame range|no frame"):
            parse_frame_ranges(bad)


def test_tag_frames_tags_both_copies_of_each_frame(lib_path):
    added, total = tag_frames(lib_path, "standing", [(3, 5), (10, 10)])
    assert (added, total) == (8, 8)
    lib = load_library(lib_path)
    frames = np.asarray(lib.source_frame)[lib.tags["standing"]]
    assert_array_equal(np.unique(frames), [3, 4, 5, 10])
    assert np.asarray(lib.mirrored)[lib.tags["standing"]].sum() == 4
    # adding what is already there adds nothing
    assert tag_frames(lib_path, "standing", [(4, 5)]) == (0, 8)
    assert untag(lib_path, "standing", [(10, 10)]) == 6
    assert untag(lib_path, "standing") == 0
    assert "standing" not in load_library(lib_path).tags


def test_frames_without_sprites_change_nothing(lib_path):
    tag_frames(lib_path, "up", [(1, 2)])
    before = Path(lib_path, "tags.json").read_bytes()
    with pytest.raises(VideoSpritesError, match=r"tiny: no sprite comes from frames 500-600"):
        tag_frames(lib_path, "up", [(500, 600)])
    with pytest.raises(VideoSpritesError, match="no tag 'down'"):
        untag(lib_path, "down")
    with pytest.raises(VideoSpritesError, match="tag name"):
        tag_frames(lib_path, "", [(1, 2)])
    assert Path(lib_path, "tags.json").read_bytes() == before


@pytest.mark.slow
def test_tag_command(lib_path):
    def cli(*args):
        return subprocess.run([sys.executable, str(REPO), "tag", lib_path, *args], capture_output=True,
                              text=True, timeout=120)

    r = cli("standing", "--frames", "0-9")
    assert r.returncode == 0 and "added 20 sprites" in r.stdout, r.stderr
    r = cli()
    assert r.returncode == 0 and "standing: 20 sprites from 10 source frames" in r.stdout
    r = cli("standing", "--frames", "9-1")
    assert r.returncode == 1 and len(r.stderr.splitlines()) == 1 and "9-1" in r.stderr
    assert len(load_library(lib_path).tags["standing"]) == 20
