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
* ``fly_pair.mp4``: the registered camera motion against an independent
  measure (Lucas-Kanade corners on the floor), and the windows where the floor
  moved while a fly stood on it (by that measure): how far its track moved.

Run: ``nice -n 10 .venv/bin/python bench/bench_uncalibrated.py``
"""

import os
import sys
import tempfile
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from core.extraction.extract import ExtractOptions, extract  # noqa: E402
from core.io.library import load_library  # noqa: E402
from core.synth.topdown import render_topdown  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "core"))
from floor_flow import floor_motion, grey_frames, picture_positions  # noqa: E402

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
    res = extract(src, dest, options=ExtractOptions(**{"turns": 1, **opts}))  # one sprite per frame, as before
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
    pic = np.array(list(picture_positions(lib, res.offsets).values()))
    print(f"still mouse, camera panning (1, 0.5) px/frame: registered track range {np.ptp(g, axis=0).round(2)} px, "
          f"in the picture {np.ptp(pic, axis=0).round(1)} px")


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
    bg = res.camera_model.get("background") or {}
    print(f"  background: {bg.get('kind')} of {bg.get('frames')} frames, {bg.get('size')} px, "
          f"{bg.get('coverage', 0) * 100:.0f}% seen, noise {bg.get('noise')}; lowest correlation "
          f"{res.camera_model['registered']['min_correlation']:.2f}")
    # an independent measure of the floor's motion: Lucas-Kanade corners (tests/core/floor_flow.py)
    frames = grey_frames(fly, 600)
    libs = [load_library(p) for p in res.libraries]
    pics = [picture_positions(lib, off) for lib in libs]
    grounds = [dict(zip(lib.source_frame.tolist(), np.asarray(lib.ground) / 0.001)) for lib in libs]
    agree, stood = [], []
    for t in range(595):
        if np.hypot(*(off[t + 5] - off[t])) < 5 or not all(t in p and t + 5 in p for p in pics):
            continue
        floor = floor_motion(frames, t, 5, [[p[f] for p in pics if f in p] for f in range(t, t + 6)])
        if floor is None:
            continue
        agree.append(np.hypot(*(off[t + 5] - off[t] - floor)))
        for k, (pic, g) in enumerate(zip(pics, grounds)):
            if np.hypot(*(pic[t + 5] - pic[t] - floor)) < 1.0:
                stood.append((t, k, np.hypot(*floor), np.hypot(*(g[t + 5] - g[t]))))
    agree = np.array(agree)
    print(f"  registration against corner tracking over 5 frames (floor moved >= 5 px): {len(agree)} windows, "
          f"difference median {np.median(agree):.2f} px, 95% {np.percentile(agree, 95):.2f} px")
    st = np.array(stood).reshape(-1, 4)
    print(f"  a fly stood on the floor (picture motion = floor motion within 1 px) in {len(st)} windows, the "
          f"floor moving {st[:, 2].min():.1f}-{st[:, 2].max():.1f} px: its registered track moved median "
          f"{np.median(st[:, 3]):.2f} px, at most {st[:, 3].max():.2f} px")
    for t, k, f, g in st[np.argsort(-st[:, 2])][:3]:
        print(f"    frames {int(t)}-{int(t) + 5}, fly {int(k) + 1}: floor moved {f:.1f} px, track {g:.2f} px")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        synthetic(tmp)
        footage(tmp)
