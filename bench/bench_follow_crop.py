"""A camera that follows and turns with the subject (issue 22, item 3): what the detector measures.

Prints, for each case, the figures of :func:`core.extraction.follow.check_turning` (pairs of frames
registered, the background's turn and shift per frame, the share of pairs that turn, what stays put in
the picture) and what extraction does with it:

* synthetic top-down clips at 1.25 mm per pixel (:mod:`core.synth.topdown`): a still camera, and one
  panning at (1.5, -0.5) px per frame;
* following crops of the same kind of floor (:mod:`core.synth.follow_crop`, a tracker's centring error of
  2 px): one that only follows the mouse (translation: registered; its ground error against the still
  camera's), one that also turns to its heading (refused; and what the extraction made of it without the
  check, as before issue 22: read as a still camera);
* every clip in ``../shared/footage`` (when there), with the key the extraction chooses.

Run: ``nice -n 10 .venv/bin/python bench/bench_follow_crop.py``
"""

import os
import sys
import tempfile
import time
from unittest import mock

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from core.errors import VideoSpritesError  # noqa: E402
from core.extraction import extract as extract_module  # noqa: E402
from core.extraction.extract import ExtractOptions, _fit_key, _sample, extract  # noqa: E402
from core.extraction.follow import check_turning, measure_turning  # noqa: E402
from core.extraction.footage import open_footage  # noqa: E402
from core.io.library import load_library  # noqa: E402
from core.synth.follow_crop import render_follow_crop  # noqa: E402
from core.synth.topdown import render_topdown  # noqa: E402

MPP = 0.00125
FRAMES = 120
FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "footage")


def _write(folder, frames):
    os.makedirs(folder)
    truth = []
    for bgr, row in frames:
        cv2.imwrite(os.path.join(folder, f"f{row['index']:04d}.png"), bgr)
        truth.append(row)
    return truth


def _figures(m):
    if m is None:
        return "not checked (cut-out sprites: no background)"
    if not m["pairs"]:
        return f"0 of {m['tried']} pairs registered (too few background corners)"
    rot = np.abs(m["rotation_deg_per_frame"])
    at = "none" if m["stays_put_at"] is None else f"({m['stays_put_at'][0]:.0f}, {m['stays_put_at'][1]:.0f})"
    return (f"{m['pairs']} of {m['tried']} pairs registered; turn {m['median_turn_deg_per_frame']:.3f} deg/frame "
            f"median, {rot.max():.3f} max; {m['turning'] * 100:.0f}% of pairs turn; shift "
            f"{np.median(m['shift_px_per_frame']):.2f} px/frame median; stays put: {at} "
            f"({m.get('stays_put_px', 0)} px)")


def _measure(path):
    """The detector's figures as the extraction's first pass gets them (its sampled frames and first key)."""
    clip = open_footage(path)
    opts = ExtractOptions()
    samples = _sample(clip, opts.samples, None)
    kind, _, _, model, _ = _fit_key(clip, samples, opts)
    t0 = time.perf_counter()
    m = None if kind == "alpha" else measure_turning(clip, model)
    sec = time.perf_counter() - t0
    try:
        check_turning(clip, model, kind)
        verdict = "not refused"
    except VideoSpritesError as err:
        verdict = f"refused: {err}"
    return kind, m, verdict, sec


def _err_mm(lib, truth):
    g = np.asarray(lib.ground, float)
    t = np.array([truth[f]["ground"] for f in lib.source_frame])
    return np.linalg.norm(g - t, axis=1) * 1000


def synthetic(tmp):
    cases = [("still camera", render_topdown(frames=FRAMES, metres_per_pixel=MPP)),
             ("panning camera", render_topdown(frames=FRAMES, metres_per_pixel=MPP, pan=(1.5, -0.5))),
             ("following crop", render_follow_crop(frames=FRAMES, turn=False)),
             ("following, turning crop", render_follow_crop(frames=FRAMES, turn=True))]
    errs = {}
    for name, frames in cases:
        folder = os.path.join(tmp, name.replace(" ", "_").replace(",", ""))
        truth = _write(folder, frames)
        kind, m, verdict, sec = _measure(folder)
        print(f"{name}: {_figures(m)} ({sec:.2f} s); {verdict}")
        opts = ExtractOptions(scale=MPP, turns=1)
        dest = folder + ".lib"
        if verdict == "not refused":
            t0 = time.perf_counter()
            res = extract(folder, dest, options=opts)
            e = _err_mm(load_library(dest), truth)
            errs[name] = e
            ratio = (f"; {np.median(e) / np.median(errs['still camera']):.2f}x the still camera's median, "
                     f"{np.percentile(e, 95) / np.percentile(errs['still camera'], 95):.2f}x its 95%"
                     if name != "still camera" else "")
            reg = res.camera_model.get("registered")
            print(f"  extracted ({'registered, ' + str(reg['key_frames']) + ' key frames' if reg else 'still'}): "
                  f"ground error median {np.median(e):.3f} mm, 95% {np.percentile(e, 95):.3f} mm{ratio} "
                  f"({len(e)} sprites, {time.perf_counter() - t0:.1f} s)")
        else:
            # what the extraction made of it before the check: read as a still camera, silently
            with mock.patch.object(extract_module, "check_turning", lambda *a, **k: None):
                try:
                    res = extract(folder, dest + "_unchecked", options=opts)
                except VideoSpritesError as err:
                    print(f"  without the check: refused otherwise: {err}")
                    continue
            lib = load_library(dest + "_unchecked")
            e = _err_mm(lib, truth)
            g = np.asarray(lib.ground) / MPP
            centre = np.array([r["ground_px"] for r in truth]) - 128.0
            print(f"  without the check (before issue 22): {res.camera_line()}")
            print(f"    {len(lib)} of {FRAMES} frames kept; ground track std {g.std(axis=0).round(1)} px, "
                  f"error median {np.median(e):.1f} mm ({np.median(e) / MPP / 1000:.0f} px), for a mouse "
                  f"within {np.abs(centre).max():.1f} px of the picture's centre")


def shared():
    if not os.path.isdir(FOOTAGE):
        print(f"{os.path.abspath(FOOTAGE)} not present: shared clips skipped")
        return
    for name in sorted(os.listdir(FOOTAGE)):
        path = os.path.join(FOOTAGE, name)
        if name.lower().endswith((".md", ".txt")):
            continue
        try:
            kind, m, verdict, sec = _measure(path)
        except VideoSpritesError as err:
            print(f"{name}: cannot be read as footage ({err})")
            continue
        print(f"{name} ({kind} key): {_figures(m)} ({sec:.2f} s); {verdict}")


def main():
    with tempfile.TemporaryDirectory() as tmp:
        synthetic(tmp)
    shared()


if __name__ == "__main__":
    main()
