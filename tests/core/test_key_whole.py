"""A key that keeps the subject whole: a grey subject's fur rim is subject, not shadow (issue 22, item 6).

On grey footage the scaled floor explains a grey rim as well as it explains a
shadow; the difference key grows the subject's core into the darker of those
pixels (:func:`core.extraction.keying._learn_rim`). Measured on a greyscale
synthetic clip with exact mattes (:func:`core.synth.topdown.render_grey_topdown`)
and on the shared open-field mouse.
"""

import os

import cv2
import numpy as np
import pytest

from core.extraction.keying import apply_key, fit_key
from core.extraction.subjects import find_subjects, subject_alpha
from core.synth.topdown import render_grey_topdown

FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage")


def keyed_alpha(model, frame, min_area=30):
    """The subject's final soft alpha over the whole frame (as a sprite gets it), or None."""
    alpha, shadow, _ = apply_key(model, frame)
    subs = find_subjects(alpha, 1, min_area)
    if not subs:
        return None, shadow
    full = np.zeros_like(alpha)
    x0, y0, x1, y1 = subs[0].bbox
    full[y0:y1, x0:x1] = subject_alpha(alpha, subs[0])
    return full, shadow


def grey_clip(frames=90, **kw):
    return list(render_grey_topdown(frames=frames, size=(320, 240), **kw))


def grey_ratios(model, clip):
    """Per frame: keyed alpha area / true alpha area, and the true shadow's opacity the key kept."""
    area, kept = [], []
    for bgr, alpha, shade, _ in clip:
        full, shadow = keyed_alpha(model, bgr)
        area.append(0.0 if full is None else full.sum() / alpha.sum())
        outside = (shade > 0.1) & (alpha < 0.01)
        kept.append(shadow[outside].sum() / shade[outside].sum())
    return np.array(area), np.array(kept)


def without_rim(model):
    """The same key as before this fix (no rim grown)."""
    from dataclasses import replace
    return replace(model, rim_below=0.0)


def test_grey_rim_is_subject_and_shadow_stays_on_the_floor():
    clip = grey_clip()
    model = fit_key([f for f, _, _, _ in clip[::3]], "difference")
    assert model.rim_below > model.shadow_min
    area, kept = grey_ratios(model, clip)
    before, _ = grey_ratios(without_rim(model), clip)
    assert np.median(before) < 0.9, f"the old key already kept {np.median(before):.2f} of the subject"
    assert np.median(area) >= 0.9, f"alpha covers {np.median(area):.2f} of the true subject"
    assert np.median(area) <= 1.1, f"alpha grew past the subject: {np.median(area):.2f}"
    # the contact shadow beside the mouse stays in the shadow matte
    assert np.median(kept) >= 0.6, f"only {np.median(kept):.2f} of the true shadow kept"


def test_soft_alpha_iou_on_grey_clip():
    clip = grey_clip(60)
    model = fit_key([f for f, _, _, _ in clip[::3]], "difference")
    ious = []
    for bgr, alpha, _, _ in clip:
        full, _ = keyed_alpha(model, bgr)
        ious.append(np.minimum(full, alpha).sum() / np.maximum(full, alpha).sum())
    assert np.mean(ious) >= 0.85, f"mean IoU {np.mean(ious):.3f}"


def test_coloured_subject_grows_no_rim():
    """A coloured subject's edge is not explained by the grey floor: nothing to grow."""
    clip = grey_clip(30)
    frames = []
    for bgr, alpha, _, _ in clip:
        tint = bgr.astype(np.float32)
        tint[..., 2] += 60.0 * alpha  # a red subject
        frames.append(np.clip(tint, 0, 255).astype(np.uint8))
    model = fit_key(frames[::2], "difference")
    assert model.rim_below == 0.0


def test_dark_subject_without_rim_keeps_its_shadow():
    clip = grey_clip(60, rim=0.0, shadow=0.4)
    model = fit_key([f for f, _, _, _ in clip[::3]], "difference")
    area, kept = grey_ratios(model, clip)
    assert 0.9 <= np.median(area) <= 1.1
    assert np.median(kept) >= 0.6, f"only {np.median(kept):.2f} of the true shadow kept"


def footage(name):
    path = os.path.abspath(os.path.join(FOOTAGE, name))
    if not os.path.exists(path):
        pytest.skip(f"{path} not present (the shared footage folder is optional)")
    return path


def read_frames(path):
    from core.extraction.footage import open_footage
    return [f for _, f in open_footage(str(path)).frames()]


def mouse_ratios(model, frames, count=100, pad=20, darker=40.0):
    """Per frame: the keyed alpha's area over the mouse's dark area (40 grey levels below the plate, near it)."""
    bg = model.background.mean(axis=-1)
    out = []
    for i in np.linspace(0, len(frames) - 1, count).round().astype(int):
        full, _ = keyed_alpha(model, frames[i], 60)
        if full is None:
            continue
        ys, xs = np.nonzero(full > 0)
        y0, y1 = max(ys.min() - pad, 0), ys.max() + pad + 1
        x0, x1 = max(xs.min() - pad, 0), xs.max() + pad + 1
        dark = bg[y0:y1, x0:x1] - frames[i][y0:y1, x0:x1].astype(np.float32).mean(axis=-1) >= darker
        out.append(full.sum() / max(dark.sum(), 1))
    return np.array(out)


def mouse_model(frames, samples=40):
    return fit_key(frames[:: len(frames) // samples][:samples], "difference")


@pytest.mark.footage
@pytest.mark.slow
def test_mouse_alpha_covers_its_dark_area():
    frames = read_frames(footage("openfield_mouse.mp4"))
    model = mouse_model(frames)
    ratios = mouse_ratios(model, frames)
    assert len(ratios) >= 90
    assert np.median(ratios) >= 0.9, f"alpha covers {np.median(ratios):.2f} of the mouse's dark area"


def sprite_ratios(path, folder, frames_used=300, count=100):
    """Extracted sprites of the mouse: alpha area (frame pixels) over the dark area of its frame.

    The dark area is the largest blob of pixels 40 grey levels or more below
    the library's background plate.
    """
    from core.extraction.extract import ExtractOptions, extract
    from core.io.library import load_library
    frames = read_frames(path)[:frames_used]
    dest = os.path.join(str(folder), "mouse")
    res = extract(path, dest, options=ExtractOptions(stop=frames_used, turns=1))
    lib = load_library(dest)
    plate = cv2.imread(os.path.join(dest, "background.png")).astype(np.float32).mean(axis=-1)
    scale = (res.raster["metres_per_pixel"] / res.camera_model["metres_per_pixel"]) ** 2
    ratios = []
    for k in np.linspace(0, len(lib) - 1, min(count, len(lib))).round().astype(int):
        f = frames[int(lib.source_frame[k])].astype(np.float32).mean(axis=-1)
        dark = (plate - f >= 40).astype(np.uint8)
        n, _, stats, _ = cv2.connectedComponentsWithStats(cv2.dilate(dark, np.ones((5, 5), np.uint8)))
        if n < 2:
            continue
        lab = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x, y, w, h = stats[lab, :4]
        ratios.append(np.asarray(lib.rgba[k][..., 3], np.float32).sum() / 255.0 * scale
                      / float(dark[y:y + h, x:x + w].sum()))
    return np.array(ratios)


@pytest.mark.footage
@pytest.mark.slow
def test_mouse_sprites_cover_its_dark_area(tmp_path):
    ratios = sprite_ratios(footage("openfield_mouse.mp4"), tmp_path)
    assert len(ratios) >= 90
    # 0.92 measured (0.60 before the rim was grown, 0.89 with its soft edge below the level)
    assert np.median(ratios) >= 0.9, f"sprites cover {np.median(ratios):.2f} of the mouse's dark area"
