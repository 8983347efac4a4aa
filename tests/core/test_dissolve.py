"""The one-frame cross-dissolve at jumps: which frames change, the blend, and its alpha."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from core.playback.dissolve import DISSOLVE_FRAMES, dissolve_jumps
from core.errors import VideoSpritesError

# five sprites: 0 -> 1 -> 2 (end of run), 3 -> 4 (end of run)
SUCC = np.array([1, 2, -1, 4, -1])


def sprite_image(k):
    """A distinct 2 x 3 straight-alpha image per sprite: colour and alpha depend on k and the pixel."""
    img = np.zeros((2, 3, 4), np.uint8)
    img[..., 0] = 40 * k + 10
    img[..., 1] = 200 - 30 * k
    img[..., 2] = np.arange(3)[None, :] * 50 + 20
    img[..., 3] = [[255, 128, 0], [60 + 30 * k, 255, 200 - 40 * k]]
    return img


def blend(p, q):
    """The even premultiplied blend of two straight-alpha uint8 images, by hand."""
    p, q = p.astype(float), q.astype(float)
    pa, qa = p[..., 3] / 255, q[..., 3] / 255
    a = (pa + qa) / 2
    prem = (p[..., :3] * pa[..., None] + q[..., :3] * qa[..., None]) / 2
    rgb = np.where(a[..., None] > 0, prem / np.where(a > 0, a, 1)[..., None], 0)
    return np.clip(np.concatenate([rgb, a[..., None] * 255], axis=-1) + 0.5, 0, 255).astype(np.uint8)


def test_one_frame_per_jump():
    assert DISSOLVE_FRAMES == 1


def test_natural_steps_are_untouched_and_the_same_objects():
    seq = [0, 1, 2]
    frames = [sprite_image(k) for k in seq]
    out = dissolve_jumps(frames, seq, SUCC, render=sprite_image)
    assert len(out) == 3
    assert all(o is f for o, f in zip(out, frames))


def test_a_repeat_is_a_held_pose_not_a_jump():
    seq = [3, 3, 3, 4]
    frames = [sprite_image(k) for k in seq]
    out = dissolve_jumps(frames, seq, SUCC, render=sprite_image)
    assert all(o is f for o, f in zip(out, frames))


def test_the_frame_after_a_jump_blends_the_natural_successor_with_the_jump_target():
    seq = [0, 3, 4]  # 0 -> 3 is a jump (0's successor is 1); 3 -> 4 is natural
    frames = [sprite_image(k) for k in seq]
    asked = []

    def render(k):
        asked.append(k)
        return sprite_image(k)

    out = dissolve_jumps(frames, seq, SUCC, render=render)
    assert asked == [1]
    assert out[0] is frames[0] and out[2] is frames[2]
    assert_array_equal(out[1], blend(sprite_image(1), sprite_image(3)))
    assert_array_equal(frames[1], sprite_image(3))  # the input is not written to


def test_without_render_or_at_a_run_end_the_frame_before_stands_in():
    seq = [0, 3, 4, 0]  # jumps 0 -> 3 (successor 1) and 4 -> 0 (4 ends its run)
    frames = [sprite_image(k) for k in seq]
    out = dissolve_jumps(frames, seq, SUCC)
    assert_array_equal(out[1], blend(frames[0], frames[1]))
    assert_array_equal(out[3], blend(frames[2], frames[3]))
    assert out[2] is frames[2]
    out = dissolve_jumps(frames, seq, SUCC, render=sprite_image)
    assert_array_equal(out[3], blend(frames[2], frames[3]))  # no successor to render for 4


def test_consecutive_jumps_each_blend_from_the_original_frames():
    seq = [0, 3, 0, 3]  # three jumps in a row
    frames = [sprite_image(k) for k in seq]
    out = dissolve_jumps(frames, seq, SUCC, render=sprite_image)
    assert out[0] is frames[0]
    assert_array_equal(out[1], blend(sprite_image(1), sprite_image(3)))
    assert_array_equal(out[2], blend(sprite_image(4), sprite_image(0)))
    assert_array_equal(out[3], blend(sprite_image(1), sprite_image(3)))


def test_alpha_is_blended_premultiplied_not_straight():
    # an opaque red pixel and a transparent one whose colour must not leak in
    red = np.array([[[255, 0, 0, 255]]], np.uint8)
    ghost = np.array([[[0, 0, 255, 0]]], np.uint8)
    half = np.array([[[0, 255, 0, 128]]], np.uint8)
    images = {0: red, 1: red, 2: ghost, 3: half}
    succ = np.array([1, -1, -1, -1])
    out = dissolve_jumps([red, ghost], [0, 2], succ, render=images.__getitem__)
    # straight blending would give colour (128, 0, 128); premultiplied keeps pure red at half alpha
    assert_array_equal(out[1], [[[255, 0, 0, 128]]])
    out = dissolve_jumps([red, half], [0, 3], succ, render=images.__getitem__)
    # P = (255, 0, 0) / 2 + (0, 255, 0) * (128 / 255) / 2; a = (1 + 128 / 255) / 2
    a = (1 + 128 / 255) / 2
    want = [255 / 2 / a, 255 * (128 / 255) / 2 / a, 0, a * 255]
    assert_array_equal(out[1], np.array([[np.floor(np.array(want) + 0.5)]], np.uint8))
    both_clear = dissolve_jumps([ghost, ghost], [2, 3], np.array([-1, -1, -1, -1]))
    assert_array_equal(both_clear[1], [[[0, 0, 0, 0]]])  # colour 0 where alpha is 0


def test_empty_and_single_frame_sequences():
    assert dissolve_jumps([], [], SUCC) == []
    f = sprite_image(2)
    out = dissolve_jumps([f], [2], SUCC)
    assert len(out) == 1 and out[0] is f


@pytest.mark.parametrize("frames, seq, succ, what", [
    ([sprite_image(0)], [0, 1], SUCC, "2 sprites"),
    ([sprite_image(0), sprite_image(1)], [0, 7], SUCC, "sprite 7"),
    ([sprite_image(0), sprite_image(1)], [-1, 1], SUCC, "sprite -1"),
    ([sprite_image(0), sprite_image(1)[:1]], [0, 1], SUCC, "frame 1"),
    ([sprite_image(0), sprite_image(1).astype(np.float32)], [0, 1], SUCC, "frame 1"),
    ([sprite_image(0)[..., :3], sprite_image(1)[..., :3]], [0, 1], SUCC, "frame 0"),
    ([sprite_image(0), sprite_image(1)], [0.0, 1.5], SUCC, "integers"),
    ([sprite_image(0), sprite_image(1)], [[0, 1]], SUCC, "1-D"),
    ([sprite_image(0), sprite_image(1)], [0, 1], np.array([1, 9, -1, 4, -1]), "successor points outside"),
])
def test_bad_input_is_refused(frames, seq, succ, what):
    with pytest.raises(VideoSpritesError, match=what):
        dissolve_jumps(frames, seq, succ)


def test_a_render_of_the_wrong_shape_is_refused():
    seq = [0, 3]
    with pytest.raises(VideoSpritesError, match=r"render\(1\)"):
        dissolve_jumps([sprite_image(k) for k in seq], seq, SUCC, render=lambda k: np.zeros((2, 2, 4), np.uint8))
