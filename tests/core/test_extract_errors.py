"""Bad input to extraction: one clear message naming the file, nothing written."""

import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from core.io.atomic import atomic_write_json
from core.errors import VideoSpritesError
from core.extraction.extract import ExtractOptions, extract
from core.extraction.footage import open_footage

REPO = Path(__file__).resolve().parents[2]


def write_clip(path, frames):
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30, (w, h))
    assert vw.isOpened()
    for f in frames:
        vw.write(f)
    vw.release()


def green(n=20, size=(160, 120)):
    f = np.zeros((size[1], size[0], 3), np.uint8)
    f[:] = (40, 200, 50)
    return [f.copy() for _ in range(n)]


def run_cli(*args):
    return subprocess.run([sys.executable, str(REPO), *map(str, args)], capture_output=True, text=True)


def assert_nothing_written(folder, keep=()):
    assert sorted(os.listdir(folder)) == sorted(keep)


@pytest.mark.parametrize("content,needle", [(None, "no such file"), (b"", "empty"),
                                             (b"\x00garbage" * 500, "cannot be decoded|no frame")])
def test_unreadable_footage(tmp_path, content, needle):
    clip = tmp_path / "clip.mp4"
    if content is not None:
        clip.write_bytes(content)
    with pytest.raises(VideoSpritesError, match=needle) as e:
        extract(str(clip), str(tmp_path / "lib"))
    assert str(clip) in str(e.value)
    assert_nothing_written(tmp_path, keep=[] if content is None else ["clip.mp4"])


def test_empty_image_folder(tmp_path):
    (tmp_path / "shots").mkdir()
    with pytest.raises(VideoSpritesError, match="holds no images"):
        open_footage(str(tmp_path / "shots"))


def test_no_subject_found(tmp_path):
    clip = tmp_path / "screen.mp4"
    write_clip(clip, green())
    with pytest.raises(VideoSpritesError, match="no subject found") as e:
        extract(str(clip), str(tmp_path / "lib"))
    assert "screen.mp4" in str(e.value)
    assert_nothing_written(tmp_path, keep=["screen.mp4"])


def test_zero_usable_frames_reports_reasons(tmp_path):
    frames = green(20)
    for f in frames:
        cv2.rectangle(f, (0, 30), (60, 90), (30, 30, 200), -1)  # always touching the left edge
    clip = tmp_path / "edge.mp4"
    write_clip(clip, frames)
    with pytest.raises(VideoSpritesError) as e:
        extract(str(clip), str(tmp_path / "lib"))
    msg = str(e.value)
    assert "edge.mp4" in msg and ("border" in msg or "no subject" in msg)
    assert_nothing_written(tmp_path, keep=["edge.mp4"])


def test_bad_camera_file_writes_nothing(tmp_path):
    frames = green(20)
    for k, f in enumerate(frames):
        cv2.circle(f, (60 + k, 60), 12, (30, 30, 200), -1)
    clip = tmp_path / "ok.mp4"
    write_clip(clip, frames)
    cam = tmp_path / "cam.json"
    cam.write_text("{oops")
    with pytest.raises(VideoSpritesError, match="cam.json"):
        extract(str(clip), str(tmp_path / "lib"), camera=str(cam))
    assert_nothing_written(tmp_path, keep=["ok.mp4", "cam.json"])
    # a usable clip works, for contrast
    res = extract(str(clip), str(tmp_path / "lib"))
    assert res.kept[0] == 20


def test_bad_options():
    for opts, needle in [(ExtractOptions(key="magic"), "unknown key"), (ExtractOptions(subjects=0), "subjects"),
                         (ExtractOptions(start=5, stop=5), "empty"), (ExtractOptions(key_colour=(300, 0, 0)),
                                                                      "key colour")]:
        with pytest.raises(VideoSpritesError, match=needle):
            opts.validate()


def test_cli_errors_are_one_line(tmp_path):
    r = run_cli("extract", tmp_path / "missing.mp4", "-o", tmp_path / "lib", "-q")
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "missing.mp4" in lines[0] and "no such file" in lines[0]
    r = run_cli("extract", tmp_path / "missing.mp4")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "-o" in r.stderr
    r = run_cli("extract", "x.mp4", "-o", "y", "--range", "9:abc")
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1 and "--range" in r.stderr


def test_cli_extract_and_no_overwrite(tmp_path):
    frames = green(15)
    for k, f in enumerate(frames):
        cv2.circle(f, (50 + 2 * k, 60), 10, (30, 30, 200), -1)
    clip = tmp_path / "dot.mp4"
    write_clip(clip, frames)
    r = run_cli("extract", clip, "-o", tmp_path / "dot.sprites", "-q")
    assert r.returncode == 0, r.stderr
    assert "15 sprites" in r.stdout and "key: chroma" in r.stdout
    before = sorted(os.listdir(tmp_path / "dot.sprites"))
    r = run_cli("extract", clip, "-o", tmp_path / "dot.sprites", "-q")
    assert r.returncode == 1 and "already exists" in r.stderr and "--overwrite" in r.stderr
    assert sorted(os.listdir(tmp_path / "dot.sprites")) == before


def test_printf_pattern_and_folder_read_the_same_frames(tmp_path):
    frames = green(12)
    shots = tmp_path / "shots"
    shots.mkdir()
    for k, f in enumerate(frames):
        cv2.circle(f, (50 + 3 * k, 60), 10, (30, 30, 200), -1)
        cv2.imwrite(str(shots / f"f_{k:03d}.png"), f)
    a = extract(str(shots / "f_%03d.png"), str(tmp_path / "a"))
    b = extract(str(shots), str(tmp_path / "b"))
    assert a.kept == b.kept == [12]
    from core.io.library import load_library
    np.testing.assert_array_equal(load_library(tmp_path / "a").rgba, load_library(tmp_path / "b").rgba)


def moving_dots(n, count):
    frames = green(n, size=(200, 120))
    for k, f in enumerate(frames):
        for j in range(count):
            cv2.circle(f, (40 + 2 * k, 30 + 60 * j), 10, (30, 30, 200), -1)
    return frames


def test_more_subjects_than_the_clip_shows_writes_nothing(tmp_path):
    clip = tmp_path / "one.mp4"
    write_clip(clip, moving_dots(20, 1))
    with pytest.raises(VideoSpritesError, match="3 subjects asked for, but no more than 1 was seen") as e:
        extract(str(clip), str(tmp_path / "lib"), options=ExtractOptions(subjects=3))
    assert "one.mp4" in str(e.value)
    assert_nothing_written(tmp_path, keep=["one.mp4"])


def test_several_subjects_are_written_all_or_none(tmp_path, monkeypatch):
    clip = tmp_path / "two.mp4"
    write_clip(clip, moving_dots(20, 2))
    real_rename = os.rename

    def rename(src, dst):
        if os.path.basename(os.fspath(dst)) == "lib_2":
            raise PermissionError(13, "Permission denied", dst)
        return real_rename(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(PermissionError):
        extract(str(clip), str(tmp_path / "lib"), options=ExtractOptions(subjects=2))
    # lib_1 was complete and in place when lib_2 failed: it is taken away again
    assert_nothing_written(tmp_path, keep=["two.mp4"])
    monkeypatch.setattr(os, "rename", real_rename)
    res = extract(str(clip), str(tmp_path / "lib"), options=ExtractOptions(subjects=2))
    assert [os.path.basename(p) for p in res.libraries] == ["lib_1", "lib_2"] and min(res.kept) > 0


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_libraries_get_the_umask_permissions(tmp_path, umask):
    # A farm renders as another user: owner-only (mkdtemp's 0700) would lock it out.
    clip = tmp_path / "dot.mp4"
    write_clip(clip, moving_dots(12, 1))
    old = os.umask(umask)
    try:
        extract(str(clip), str(tmp_path / "lib"))
        atomic_write_json(tmp_path / "lib" / "extra.json", {"a": 1})
    finally:
        os.umask(old)
    lib = tmp_path / "lib"
    assert stat_mode(lib) == 0o777 & ~umask
    names = sorted(os.listdir(lib))
    assert "manifest.json" in names and "rgba.npy" in names and "extra.json" in names
    for name in names:
        path = lib / name
        assert stat_mode(path) == (0o777 if path.is_dir() else 0o666) & ~umask, name


def stat_mode(path):
    return os.stat(path).st_mode & 0o777
