"""Contact sheets: where each frame lands, its scale, and bad input."""

import os

import cv2
import numpy as np
import pytest
from numpy.testing import assert_array_equal

from core.pictures.contact_sheet import contact_sheet, write_contact_sheet
from core.errors import VideoSpritesError


def _frames(tmp_path, n, size=(80, 40)):
    paths = []
    for k in range(n):
        img = np.zeros((size[1], size[0], 4), np.uint8)
        img[...] = (10 * k, 50, 200 - 10 * k, 255)  # BGRA, one flat colour per frame
        p = tmp_path / f"{k + 1:04d}.png"
        cv2.imwrite(str(p), img)
        paths.append(str(p))
    return paths


def test_frames_are_laid_out_row_by_row_at_the_cell_size(tmp_path):
    paths = _frames(tmp_path, 6)
    sheet = contact_sheet(paths, columns=4, width=400, labels=False)
    # cells 100 x 50 (the frames' 2:1 aspect), 2 rows
    assert sheet.shape == (100, 400, 4)
    for k in range(6):
        r, c = divmod(k, 4)
        centre = sheet[r * 50 + 25, c * 100 + 50]
        assert_array_equal(centre, (200 - 10 * k, 50, 10 * k, 255))  # RGBA
    # the two unused cells stay transparent
    assert sheet[75, 250, 3] == 0 and sheet[75, 350, 3] == 0


def test_labels_sit_under_each_cell_and_a_few_frames_use_fewer_columns(tmp_path):
    paths = _frames(tmp_path, 2)
    sheet = contact_sheet(paths, columns=4, width=400)
    assert sheet.shape == (100 + 14, 400, 4)  # 2 columns of 200 x 100, a 14-pixel label band
    band = sheet[100:114, :200]
    assert band[..., 3].min() == 255 and band[..., :3].max() > 200  # light text on black
    out = tmp_path / "sheet.png"
    written = write_contact_sheet(str(out), paths, columns=4, width=400)
    back = cv2.cvtColor(cv2.imread(str(out), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGRA2RGBA)
    assert_array_equal(back, written)


def test_a_frame_of_another_size_is_fitted_into_its_cell(tmp_path):
    paths = _frames(tmp_path, 1)
    square = tmp_path / "square.png"
    cv2.imwrite(str(square), np.full((40, 40, 4), 255, np.uint8))
    sheet = contact_sheet(paths + [str(square)], columns=2, width=200, labels=False)
    assert sheet.shape == (50, 200, 4)
    # the square is 50 x 50, centred in its 100 x 50 cell
    assert sheet[25, 100 + 24, 3] == 0 and sheet[25, 100 + 26, 3] == 255
    assert sheet[25, 100 + 74, 3] == 255 and sheet[25, 100 + 76, 3] == 0


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(VideoSpritesError, match="no images"):
        contact_sheet([])
    (tmp_path / "x.png").write_bytes(b"not a png")
    with pytest.raises(VideoSpritesError, match="x.png"):
        contact_sheet([str(tmp_path / "x.png")])
    paths = _frames(tmp_path, 1)
    with pytest.raises(VideoSpritesError, match="does not exist"):
        write_contact_sheet(str(tmp_path / "no" / "s.png"), paths)
    assert not os.path.exists(tmp_path / "no")
