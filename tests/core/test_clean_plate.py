"""A subject that sits still: a clean plate as the background (issue 22, item 6).

Keyed against the temporal median, a subject that stands still in most
sampled frames is part of the background and its frames drop as missing; the
summary says so and names the remedy. With a clean plate (an image of the
empty floor, rendered by :func:`core.synth.topdown.render_grey_topdown` without
the subject) nearly every frame is kept.
"""

import json
import os

import cv2
import numpy as np
import pytest

from core.errors import VideoSpritesError
from core.extraction.extract import ExtractOptions, extract
from core.extraction.options import still_subject
from core.synth.topdown import render_grey_topdown

FRAMES, STILL_FROM = 150, 20


def write_still_clip(folder):
    """A grey mouse that walks for 20 frames, then stands still: PNG frames and the empty floor's plate."""
    shots = os.path.join(folder, "shots")
    if not os.path.isdir(shots):
        os.makedirs(shots)
        for bgr, _, _, row in render_grey_topdown(frames=FRAMES, size=(320, 240), still_from=STILL_FROM):
            cv2.imwrite(os.path.join(shots, f"f_{row['index']:04d}.png"), bgr)
        plate = next(render_grey_topdown(frames=1, size=(320, 240), subject=False))[0]
        cv2.imwrite(os.path.join(folder, "plate.png"), plate)
    return shots, os.path.join(folder, "plate.png")


def still_clip_extract(folder, with_plate, **kw):
    """Extract the still clip (with or without its clean plate); returns ``(result, frames)``."""
    shots, plate = write_still_clip(str(folder))
    dest = os.path.join(str(folder), "plate_lib" if with_plate else "median_lib")
    opts = ExtractOptions(clean_plate=plate if with_plate else None, **kw)
    return extract(shots, dest, options=opts, overwrite=True), FRAMES


@pytest.fixture(scope="module")
def still_folder(tmp_path_factory):
    return tmp_path_factory.mktemp("still")


@pytest.mark.slow
def test_clean_plate_keeps_a_still_subject(still_folder):
    res, frames = still_clip_extract(still_folder, True)
    assert res.kept[0] >= 0.95 * frames, f"kept {res.kept[0]} of {frames}: {res.summary()}"
    assert not res.notes
    with open(os.path.join(res.libraries[0], "manifest.json"), encoding="utf-8") as fh:
        manifest = json.load(fh)
    assert manifest["params"]["clean_plate"] == os.path.abspath(os.path.join(str(still_folder), "plate.png"))
    assert manifest["params"]["still_subject"] is None


@pytest.mark.slow
def test_without_plate_the_summary_names_the_still_subject_and_the_remedy(still_folder):
    res, frames = still_clip_extract(still_folder, False)
    assert res.dropped[0]["missing"] > 0.5 * frames
    text = "\n".join(res.summary())
    assert "sit still" in text and "clean plate" in text and "--clean-plate" in text
    with open(os.path.join(res.libraries[0], "manifest.json"), encoding="utf-8") as fh:
        still = json.load(fh)["params"]["still_subject"]
    assert still["missing"] == res.dropped[0]["missing"] and still["frames"] == frames


def test_clean_plate_as_a_frame_number(tmp_path):
    frames = [f for f, _, _, _ in render_grey_topdown(frames=40, size=(160, 120))]
    shots = tmp_path / "shots"
    shots.mkdir()
    for k, f in enumerate(frames):
        cv2.imwrite(str(shots / f"f_{k:04d}.png"), f)
    res = extract(str(shots), str(tmp_path / "lib"), options=ExtractOptions(clean_plate=3, samples=10))
    assert res.params["clean_plate"] == 3
    assert res.kept[0] > 0


@pytest.mark.parametrize("make,words", [
    (lambda d: os.path.join(d, "nope.png"), ["nope.png", "does not exist"]),
    (lambda d: _write(os.path.join(d, "bad.png"), b"not a picture"), ["bad.png", "not a readable image"]),
    (lambda d: _image(os.path.join(d, "small.png"), (100, 80)), ["small.png", "100x80", "160x120"]),
])
def test_bad_clean_plate_is_refused_before_anything_is_written(tmp_path, make, words):
    shots = tmp_path / "shots"
    shots.mkdir()
    for k, (f, _, _, _) in enumerate(render_grey_topdown(frames=8, size=(160, 120))):
        cv2.imwrite(str(shots / f"f_{k:04d}.png"), f)
    plate = make(str(tmp_path))
    with pytest.raises(VideoSpritesError) as err:
        extract(str(shots), str(tmp_path / "lib"), options=ExtractOptions(clean_plate=plate, samples=5))
    for w in words:
        assert w in str(err.value)
    assert not os.path.exists(tmp_path / "lib")
    assert sorted(os.listdir(tmp_path)) == sorted(["shots"] + ([os.path.basename(plate)]
                                                              if os.path.exists(plate) else []))


def test_clean_plate_frame_out_of_range(tmp_path):
    shots = tmp_path / "shots"
    shots.mkdir()
    for k, (f, _, _, _) in enumerate(render_grey_topdown(frames=6, size=(160, 120))):
        cv2.imwrite(str(shots / f"f_{k:04d}.png"), f)
    with pytest.raises(VideoSpritesError, match="frame 9 is not in"):
        extract(str(shots), str(tmp_path / "lib"), options=ExtractOptions(clean_plate=9, samples=5))


@pytest.mark.parametrize("bad", [-1, True, 2.5, ""])
def test_clean_plate_option_is_validated(bad):
    with pytest.raises(VideoSpritesError, match="clean plate"):
        ExtractOptions(clean_plate=bad).validate()


def test_still_subject_note_only_for_a_median_background():
    dropped = [{"missing": 80, "border": 0}]
    assert still_subject("difference", False, None, dropped, 100)["missing"] == 80
    assert still_subject("difference", False, "plate.png", dropped, 100) is None
    assert still_subject("difference", True, None, dropped, 100) is None
    assert still_subject("chroma", False, None, dropped, 100) is None
    assert still_subject("difference", False, None, [{"missing": 30}], 100) is None


def test_cli_flag_reads_frame_numbers_and_paths():
    from video_sprites.cli.commands.extract import _clean_plate
    assert _clean_plate("12") == 12
    assert _clean_plate("plate.png") == "plate.png"
    assert _clean_plate(None) is None


def test_cli_refuses_a_missing_plate(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    repo = Path(__file__).resolve().parents[2]
    shots = tmp_path / "shots"
    shots.mkdir()
    for k, (f, _, _, _) in enumerate(render_grey_topdown(frames=6, size=(160, 120))):
        cv2.imwrite(str(shots / f"f_{k:04d}.png"), f)
    proc = subprocess.run([sys.executable, str(repo), "extract", str(shots), "-o", str(tmp_path / "lib"), "-q",
                           "--clean-plate", str(tmp_path / "empty.png")], capture_output=True, text=True,
                          cwd=repo, timeout=120)
    assert proc.returncode != 0
    assert "empty.png" in proc.stderr and "does not exist" in proc.stderr
    assert not (tmp_path / "lib").exists()


def _write(path, data):
    with open(path, "wb") as fh:
        fh.write(data)
    return path


def _image(path, size):
    cv2.imwrite(path, np.full((size[1], size[0], 3), 128, np.uint8))
    return path
