"""Import Footage on a tracker's aligned crop (issue 22, item 3): the core's refusal reaches the user whole,
and nothing is written or listed."""

import importlib
import os

import bpy
import cv2
import pytest


def test_import_footage_refuses_a_crop_that_turns_with_the_subject(addon, tmp_path):
    crop = importlib.import_module(addon.__name__ + ".core.synth.follow_crop")
    shots = tmp_path / "crop"
    shots.mkdir()
    for bgr, row in crop.render_follow_crop(frames=40, turn=True):
        cv2.imwrite(str(shots / f"f_{row['index']:04d}.png"), bgr)
    libdir = tmp_path / "libs"
    with pytest.raises(RuntimeError) as err:
        bpy.ops.video_sprites.import_footage(filepath=str(shots / "f_0000.png"), image_sequence=True,
                                             library_dir=str(libdir))
    msg = str(err.value)
    assert "the camera follows and turns with the subject" in msg and "uncropped original video" in msg
    assert "--" not in msg  # no command-line flag in Blender
    assert not libdir.exists()
    assert len(bpy.context.scene.video_sprites.libraries) == 0
    assert sorted(os.listdir(tmp_path)) == ["crop"]
