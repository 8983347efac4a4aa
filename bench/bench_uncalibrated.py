"""Footage without calibration (issue 14): what the uncalibrated models and registration measure.

Prints, for each case, the numbers the issue asks for:

* a top-down synthetic clip at a known 1.25 mm per pixel, scale from a known
  length (0.40 m over 320 px): the scale used and its error, ground error;
* the same clip with a camera panning at (1.5, -0.5) px per frame: ground
  error registered, unregistered, and its ratio to the static case;
* a still mouse under a panning camera: how far its track wanders;
* ``greenscreen_axe_man.mp4`` (when ../shared/footage is there): displacement
  spread across and toward/away from the camera, top-down against side view,
  and the median height with ``--subject-height 1.75``;
* ``fly_pair.mp4``: the registered camera motion, and windows where the floor
  moved while a fly stood.

Run: ``nice -n 10 .venv/bin/python bench/bench_uncalibrated.py``
"""

import os
import sys
import tempfile
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from core.extract import ExtractOptions, extract  # noqa: E402
from core.library import load_library  # noqa: E402
from core.synth import render_topdown  # noqa: E402

MPP = 0.00125
ARENA = (0, 120, 320, 120)
FOOTAGE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "footage")


def _write(folder, **kw):
    os.makedirs(folder)
    truth = []
    for bgr, row in render_topdown(**kw):
        cv2.imwrite(os.path.join(folder, f"f{row['index']:04d}.png"), bgr)
        truth.append(row)
    return truth


def _err_mm(lib, truth):
    g = np.asarray(lib.ground, float)
    t = np.array([truth[f]["ground"] for f in lib.source_frame])
    return np.linalg.norm(g - t, axis=1) * 1000


def _run(src, dest, **opts):
    t0 = time.perf_counter()
    res = extract(src, dest, options=ExtractOptions(**opts))
    return res, load_library(res.libraries[0]), time.perf_counter() - t0


def synthetic(tmp):
    frames = 120
    static = _write(os.path.join(tmp, "static"), frames=frames, metres_per_pixel=MPP)
    res, lib, sec = _run(os.path.join(tmp, "static"), os.path.join(tmp, "static.lib"), known_length=0.40,
                         between=ARENA)
    used = res.camera_model["metres_per_pixel"]
    e_static = _err_mm(lib, static)
    print(f"top-down, known length: {res.camera_line()}")
    print(f"  scale used {used * 1000:.4f} mm/px, true {MPP * 1000:.4f}: error {abs(used / MPP - 1) * 100:.2f}%")
    print(f"  ground error median {np.median(e_static):.3f} mm, 95% {np.percentile(e_static, 95):.3f} mm "
          f"({len(lib)} sprites, {sec:.1f} s)")
    pan = _write(os.path.join(tmp, "pan"), frames=frames, metres_per_pixel=MPP, pan=(1.5, -0.5))
    res, lib, sec = _run(os.path.join(tmp, "pan"), os.path.join(tmp, "pan.lib"), known_length=0.40, between=ARENA)
    e_pan = _err_mm(lib, pan)
    print(f"panning camera (1.5, -0.5) px/frame: {res.camera_line()}")
    print(f"  registered: ground error median {np.median(e_pan):.3f} mm, 95% {np.percentile(e_pan, 95):.3f} mm; "
          f"ratio to static {np.median(e_pan) / np.median(e_static):.2f} (median), "
          f"{np.percentile(e_pan, 95) / np.percentile(e_static, 95):.2f} (95%) ({len(lib)} sprites, {sec:.1f} s)")
    res, lib, sec = _run(os.path.join(tmp, "pan"), os.path.join(tmp, "pan_off.lib"), known_length=0.40,
                         between=ARENA, register="off")
    e_off = _err_mm(lib, pan)
    print(f"  unregistered (--register off): median {np.median(e_off):.1f} mm, 95% {np.percentile(e_off, 95):.1f} mm "
          f"({sec:.1f} s)")
    _write(os.path.join(tmp, "still"), frames=60, metres_per_pixel=MPP, pan=(1.0, 0.5), still=True)
    res, lib, _ = _run(os.path.join(tmp, "still"), os.path.join(tmp, "still.lib"), register="on")
    g = np.asarray(lib.ground) / 0.001
    off = np.array([res.offsets[f] for f in lib.source_frame])
    print(f"still mouse, camera panning (1, 0.5) px/frame: registered track range {np.ptp(g, axis=0).round(2)} px, "
          f"in the picture {np.ptp(g + off, axis=0).round(1)} px")


def footage(tmp):
    axe = os.path.join(FOOTAGE, "greenscreen_axe_man.mp4")
    if os.path.exists(axe):
        for label, opts in (("top-down (forced; the reading before issue 14)", dict(camera_model="topdown")),
                            ("auto", {}), ("--subject-height 1.75", dict(subject_height=1.75))):
            res, lib, sec = _run(axe, os.path.join(tmp, "axe_" + str(len(label))), **opts)
            d = np.asarray(lib.displacement)[np.asarray(lib.successor) >= 0]
            mpp = res.camera_model["metres_per_pixel"]
            print(f"axe man, {label}: {res.camera_line()}")
            print(f"  displacement per frame std: across {d[:, 0].std() / mpp:.2f} px, toward/away "
                  f"{d[:, 1].std() / mpp:.2f} px (ratio {d[:, 1].std() / max(d[:, 0].std(), 1e-12):.2f}); "
                  f"median height {np.median(np.asarray(lib.size)[:, 1]):.3f} m; {len(lib)} sprites, {sec:.1f} s")
    else:
        print(f"{axe} absent: skipped")
    fly = os.path.join(FOOTAGE, "fly_pair.mp4")
    if not os.path.exists(fly):
        print(f"{fly} absent: skipped")
        return
    res, _, sec = _run(fly, os.path.join(tmp, "fly"), subjects=2, stop=600, smooth=0)
    print(f"fly pair, frames 0-600: {res.camera_line()} ({sec:.1f} s)")
    off = res.offsets
    steps = np.array([np.hypot(*(off[t + 1] - off[t])) for t in sorted(off)[:-1]])
    print(f"  floor step per frame: median {np.median(steps):.2f} px, 99% {np.percentile(steps, 99):.1f} px, "
          f"max {steps.max():.1f} px")
    for p in res.libraries:
        lib = load_library(p)
        pos = dict(zip(lib.source_frame.tolist(), np.asarray(lib.ground) / 0.001))
        rows = []
        for t in pos:
            if t + 10 in pos and np.hypot(*(off[t + 10] - off[t])) > 10:
                rows.append((np.hypot(*(pos[t + 10] - pos[t])),
                             np.hypot(*(pos[t + 10] + off[t + 10] - pos[t] - off[t]))))
        a = np.array(rows).reshape(-1, 2)
        still = a[:, 0] < 2
        print(f"  {os.path.basename(p)}: {len(a)} windows of 10 frames where the floor moved > 10 px; the fly "
              f"stood (registered < 2 px) in {still.sum()}: registered median "
              f"{np.median(a[still, 0]) if still.any() else float('nan'):.2f} px against "
              f"{np.median(a[still, 1]) if still.any() else float('nan'):.1f} px in the picture")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        synthetic(tmp)
        footage(tmp)
