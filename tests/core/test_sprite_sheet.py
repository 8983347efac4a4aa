"""The tagging tool's strip of sprites (core.pictures.sprite_sheet)."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from core.pictures.sprite_sheet import sprite_strip


def _sprites(n=20, h=16, w=8):
    rng = np.random.default_rng(0)
    rgba = rng.integers(0, 256, size=(n, h, w, 4), dtype=np.uint8)
    rgba[..., 3] = 255
    return rgba


def test_strip_is_centred_on_the_sprite_and_opaque():
    rgba = _sprites()
    strip = sprite_strip(rgba, 10, count=5, height=16)
    assert strip.shape == (16 + 14, 5 * 8, 4) and strip.dtype == np.uint8
    assert np.all(strip[..., 3] == 255)
    # tile 0 is sprite 8 (two to the left of the centre), unframed, at full size
    assert_array_equal(strip[2:14, 2:6, :3], rgba[8, 2:14, 2:6, :3])
    # the centre tile is framed, its neighbours not
    centre = strip[:16, 16:24, :3]
    assert tuple(centre[0, 4]) == (255, 200, 0)
    assert tuple(strip[0, 4, :3]) != (255, 200, 0)


def test_strip_stays_inside_the_library_at_its_ends():
    rgba = _sprites(n=6)
    strip = sprite_strip(rgba, 0, count=5, height=16)
    assert_array_equal(strip[2:14, 2:6, :3], rgba[0, 2:14, 2:6, :3])
    assert sprite_strip(rgba, 5, count=9, height=16).shape[1] == 6 * 8


def test_transparent_pixels_show_the_checkerboard_and_tags_are_underlined():
    rgba = _sprites(n=3)
    rgba[1, ..., 3] = 0
    tagged = np.array([False, True, False])
    strip = sprite_strip(rgba, 1, count=3, tagged=tagged, height=16)
    tile = strip[:, 8:16, :3]
    assert set(np.unique(tile[2:14, 2:6])) <= {160, 200}
    assert tuple(tile[17, 4]) == (40, 200, 80)
    assert tuple(strip[17, 4, :3]) != (40, 200, 80)


def test_bad_arguments():
    rgba = _sprites(n=3)
    with pytest.raises(ValueError, match="outside"):
        sprite_strip(rgba, 3)
    with pytest.raises(ValueError, match="no sprites"):
        sprite_strip(rgba[:0], 0)
