"""Which camera model uncalibrated footage is read as (issue 22, item 3), and the figures it rests on.

For each clip: the key, the verdict of :func:`core.extraction.view.choose_view`
and its reason, the figures (:func:`core.extraction.view.view_figures`: whole
subjects sampled, the upright share, the lowest rows' spread, how size and
height grow with the row and their correlations), the turns ``auto`` gives,
and the verdict of the rule before this issue (upright and on one row: side;
anything else: top-down). Only the first pass is run (the sampled frames and
the key), as extraction does before any sprite is cut.

Clips: the synthetic oblique loop (:func:`core.synth.oblique.render_oblique`,
tiled floor and green screen), the synthetic walker of ``synth`` (the same
elevated camera), synthetic top-down clips (:mod:`core.synth.topdown`), a
synthetic side view, and the shared clips in ``../shared/footage`` when
present (``fly_pair.mp4`` with one and two subjects).

Run: ``nice -n 10 .venv/bin/python bench/bench_camera_model.py``
"""

import os
import sys
import tempfile
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from core.extraction.extract import ExtractOptions, _fit_key, _sample  # noqa: E402
from core.extraction.footage import open_footage  # noqa: E402
from core.extraction.view import UPRIGHT, _silhouettes, choose_view, view_figures  # noqa: E402
from core.synth.clip import render_frames  # noqa: E402
from core.synth.oblique import render_oblique  # noqa: E402
from core.synth.topdown import render_grey_topdown, render_topdown  # noqa: E402

FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "footage")


def _write(folder, frames):
    os.makedirs(folder)
    for k, (bgr, *_rest) in enumerate(frames):
        cv2.imwrite(os.path.join(folder, f"f{k:04d}.png"), bgr)
    return folder


def _side(folder, frames=60):
    os.makedirs(folder)
    for k in range(frames):
        img = np.full((300, 400, 3), (60, 190, 50), np.uint8)
        x, top = 80 + 3.0 * k, 60 - 6 * np.sin(k / 3.0)
        cv2.ellipse(img, (int(x), int(top + 25)), (18, 25), 0, 0, 360, (60, 80, 200), -1, cv2.LINE_AA)
        cv2.rectangle(img, (int(x - 22), int(top + 50)), (int(x + 22), 260), (40, 40, 160), -1, cv2.LINE_AA)
        cv2.imwrite(os.path.join(folder, f"f{k:03d}.png"), img)
    return folder


def _before(sil):
    """The rule before issue 22: upright in 80% of samples with the feet on one row is a side view, else top-down."""
    if len(sil) < 5:
        return "topdown"
    h = sil[:, 1] - sil[:, 0]
    q1, q3 = np.percentile(sil[:, 1], [25, 75])
    side = np.mean(h >= UPRIGHT * sil[:, 2]) >= 0.8 and (q3 - q1) / max(np.median(h), 1.0) <= 0.1
    return "side" if side else "topdown"


def verdict(label, path, subjects=1, truth=None):
    t0 = time.perf_counter()
    opts = ExtractOptions(subjects=subjects)
    clip = open_footage(path)
    min_area = max(20, int(2e-4 * clip.size[0] * clip.size[1]))
    samples = _sample(clip, opts.samples, None)
    kind, _, _, model, _ = _fit_key(clip, samples, opts)
    sil = _silhouettes(samples, model, subjects, min_area)
    view, reason = choose_view(sil)
    fig = view_figures(sil)
    turns = 4 if view == "topdown" else 1
    ok = "" if truth is None else ("  [right]" if view == truth else f"  [WRONG: it is {truth}]")
    print(f"{label}: {view}{ok} (before this issue: {_before(sil)}); key {kind}; turns auto -> {turns}; "
          f"{time.perf_counter() - t0:.1f} s")
    print(f"  {reason}")
    print("  figures: " + ", ".join(f"{k} {v}" for k, v in fig.items()))


def main():
    with tempfile.TemporaryDirectory() as tmp:
        loop = dict(frames=96, fps=8.0, speed=0.7)
        verdict("synthetic oblique loop, tiled floor", _write(os.path.join(tmp, "ob"), render_oblique(**loop)),
                truth="oblique")
        verdict("synthetic oblique loop, green screen",
                _write(os.path.join(tmp, "obg"), render_oblique(background="green", **loop)), truth="oblique")
        for seed, bg in ((0, "plate"), (1, "plate"), (2, "green")):
            verdict(f"synthetic walker (synth, seed {seed}, {bg}; the same elevated camera)",
                    _write(os.path.join(tmp, f"walk{seed}"), render_frames(frames=300, seed=seed, background=bg)),
                    truth="oblique")
        verdict("synthetic top-down mouse", _write(os.path.join(tmp, "top"), render_topdown(frames=120)),
                truth="topdown")
        verdict("synthetic top-down grey mouse with a fur rim",
                _write(os.path.join(tmp, "grey"), render_grey_topdown(frames=120)), truth="topdown")
        verdict("synthetic side view (an upright figure on a green screen)", _side(os.path.join(tmp, "side")),
                truth="side")
    shared = (("openfield_mouse.mp4", 1, "topdown"), ("greenscreen_axe_man.mp4", 1, "side"),
              ("fly_pair.mp4", 1, "topdown"), ("fly_pair.mp4", 2, "topdown"), ("kenney_female_person", 1, "side"))
    for name, subjects, truth in shared:
        path = os.path.join(FOOTAGE, name)
        if not os.path.exists(path):
            print(f"{path} absent: skipped")
            continue
        verdict(f"{name}, {subjects} subject{'s' if subjects > 1 else ''}", path, subjects, truth)


if __name__ == "__main__":
    main()
