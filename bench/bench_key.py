"""Benchmark: a key that keeps the subject whole, and a clean plate for a subject that sits still.

Prints, for the difference key:

* on a greyscale synthetic clip whose dark "mouse" has a soft grey fur rim
  (:func:`core.synth.topdown.render_grey_topdown`): the keyed alpha's area over
  the true matte's area (median over frames), and how much of the true
  contact shadow beside it stays in the shadow matte; with the rim grown and
  without (the key before issue 22, item 6);
* on the shared open-field mouse (``../shared/footage/openfield_mouse.mp4``,
  skipped when absent): the keyed alpha's area over the mouse's dark area
  (pixels at least 40 grey levels below the background plate near it),
  median over 100 frames, with and without the rim;
* frames kept by :func:`core.extraction.extract.extract` on a clip whose
  subject stands still for most of it, with a clean plate and without.

Usage::

    .venv/bin/python bench/bench_key.py [--no-footage] [--no-extract]
"""

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "core"))

import numpy as np  # noqa: E402

from core.extraction.keying import fit_key  # noqa: E402
from test_key_whole import (FOOTAGE, grey_clip, grey_ratios, mouse_model, mouse_ratios, read_frames,  # noqa: E402
                            sprite_ratios, without_rim)


def grey_figures():
    clip = grey_clip(90)
    model = fit_key([f for f, _, _, _ in clip[::3]], "difference")
    for name, m in (("before (no rim)", without_rim(model)), (f"after (rim below {model.rim_below:.3f})", model)):
        area, kept = grey_ratios(m, clip)
        print(f"grey synthetic clip, {name}: alpha area / true area {np.median(area):.3f} median "
              f"({np.percentile(area, 10):.3f} 10th pct); true shadow kept {np.median(kept):.3f}")


def mouse_figures():
    path = os.path.join(FOOTAGE, "openfield_mouse.mp4")
    if not os.path.exists(path):
        print(f"{path} not present: mouse figures skipped")
        return
    frames = read_frames(path)
    model = mouse_model(frames)
    for name, m in (("before (no rim)", without_rim(model)), (f"after (rim below {model.rim_below:.3f})", model)):
        r = mouse_ratios(m, frames)
        print(f"open-field mouse, {name}: alpha area / dark area {np.median(r):.3f} median over {len(r)} frames "
              f"({np.percentile(r, 10):.3f} 10th pct)")


def sprite_figures(frames_used=300):
    """The extracted library's sprites: alpha area (in frame pixels) over the mouse's dark area in its frame."""
    path = os.path.join(FOOTAGE, "openfield_mouse.mp4")
    if not os.path.exists(path):
        return
    with tempfile.TemporaryDirectory() as tmp:
        ratios = sprite_ratios(path, tmp, frames_used)
    print(f"open-field mouse, library sprites (frames 0-{frames_used - 1}): sprite alpha area / dark area "
          f"{np.median(ratios):.3f} median over {len(ratios)} sprites")


def clean_plate_figures():
    from test_clean_plate import still_clip_extract
    with tempfile.TemporaryDirectory() as tmp:
        for plate in (False, True):
            t0 = time.perf_counter()
            res, frames = still_clip_extract(tmp, plate)
            print(f"subject still for most of the clip, {'with' if plate else 'without'} a clean plate: "
                  f"{res.kept[0]} of {frames} frames kept ({time.perf_counter() - t0:.1f} s)")
            for line in res.summary():
                if "still" in line.lower() and "plate" in line.lower():
                    print("   ", line)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-footage", action="store_true", help="skip the shared mouse clip")
    ap.add_argument("--no-extract", action="store_true", help="skip the clean-plate extraction")
    args = ap.parse_args()
    grey_figures()
    if not args.no_footage:
        mouse_figures()
        sprite_figures()
    if not args.no_extract:
        clean_plate_figures()


if __name__ == "__main__":
    main()
