"""The moving camera's background mosaic and the registration it is built on."""

import cv2
import numpy as np
import pytest

from core.extraction.camera import FrameRegistrar
from core.errors import VideoSpritesError
from core.extraction.mosaic import BackgroundMosaic


def _floor(shape=(400, 500), seed=0):
    rng = np.random.default_rng(seed)
    f = 150.0 + 60.0 * cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), 2.5)
    return np.clip(f, 30, 240).astype(np.float32)


def _view(floor, offset, size=(160, 120), corner=(40, 40)):
    """What a camera sees at ``offset`` (a floor point at p in the first view is at p + offset here)."""
    x0, y0 = corner
    M = np.float32([[1, 0, x0 - offset[0]], [0, 1, y0 - offset[1]]])
    g = cv2.warpAffine(floor, M, size, flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)
    return cv2.merge([g, g, g])


def test_mosaic_gives_each_view_its_floor_without_the_subject():
    floor = _floor()
    offsets = [np.array([-2.3 * k, 1.1 * k]) for k in range(40)]
    samples = []
    for k, off in enumerate(offsets):
        img = _view(floor, off)
        mask = np.zeros(img.shape[:2], bool)
        cx, cy = 30 + 2.5 * k, 60  # the subject walks across the picture
        cv2.circle(img, (int(cx), cy), 12, (20, 20, 20), -1)
        cv2.circle(mask.view(np.uint8), (int(cx), cy), 16, 1, -1)
        samples.append((np.clip(img, 0, 255).astype(np.uint8), mask, off))
    mosaic = BackgroundMosaic(samples)
    assert mosaic.size[0] >= 160 + int(2.3 * 39) and mosaic.size[1] >= 120 + int(1.1 * 39)
    for k in (0, 17, 39):
        bg = mosaic.background(offsets[k])
        truth = _view(floor, offsets[k])
        inner = np.s_[4:-4, 4:-4]
        err = np.abs(bg - truth)[inner]
        # the subject is gone (it is dark; the floor there is not), the rest is the floor to a grey level
        assert np.median(err) < 1.0 and np.percentile(err, 99) < 4.0, (k, np.median(err), np.percentile(err, 99))
    assert mosaic.noise < 2.0  # no sensor noise here: what is left is interpolation


def test_mosaic_falls_back_where_the_floor_was_never_seen():
    floor = _floor(seed=1)
    offsets = [np.array([1.0 * k, 0.0]) for k in range(10)]
    samples = []
    for off in offsets:
        img = np.clip(_view(floor, off), 0, 255).astype(np.uint8)
        mask = np.zeros(img.shape[:2], bool)
        mask[50:70, 70:90] = True  # the same picture place every time: it moves with the camera
        samples.append((img, mask, off))
    mosaic = BackgroundMosaic(samples)
    # the masked block (columns 70-89) moved with the camera by 9 px over the floor: the floor under
    # its first 11 columns (70-80 in the first frame) was never seen
    bg = mosaic.background(offsets[0], fallback=lambda: np.full((120, 160, 3), 77.0, np.float32))
    assert np.all(bg[52:68, 71:80] == 77.0)
    assert not np.any(bg[52:68, 83:88] == 77.0)
    assert np.all(bg[10:40, 10:60] != 77.0)
    assert 0.0 < mosaic.coverage() < 1.0


def test_mosaic_refuses_nothing_and_mixed_sizes():
    with pytest.raises(VideoSpritesError, match="no frames"):
        BackgroundMosaic([])
    a = np.zeros((20, 30, 3), np.uint8)
    with pytest.raises(VideoSpritesError, match="differ in size"):
        BackgroundMosaic([(a, None, (0, 0)), (np.zeros((21, 30, 3), np.uint8), None, (1, 0))])


def test_registrar_key_frame_keeps_its_texture():
    """A 320 x 240 frame is a size the DFT likes, where OpenCV's phaseCorrelate windows its inputs in
    place: the key frame faded with every frame registered to it, the correlation fell to 0.5 within
    15 frames, a new key frame followed, and the errors added up (0.3 px after 120 frames)."""
    floor = _floor((420, 560), seed=2)
    reg = FrameRegistrar("pan")
    truth = []
    for k in range(40):
        off = np.array([-1.5 * k, 0.5 * k])
        img = _view(floor, off, size=(320, 240), corner=(80, 60))
        img = img + np.random.default_rng(k).normal(0, 2.0, img.shape)
        reg.update(np.clip(img, 0, 255).astype(np.uint8), k)
        truth.append(off)
    got = np.array([reg.offsets[k] for k in range(40)])
    assert min(reg.correlations) > 0.9
    assert reg.key_frames <= 2
    np.testing.assert_allclose(got, np.array(truth), atol=0.06)
