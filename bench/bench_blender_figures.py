"""Figures that only Blender can give (issue 22): calibration in Blender, and the mouse end to end.

Both come from Blender-tier tests that measure them on renders, so this bench
runs those tests (``tests/blender/test_calibration_ops.py`` and
``tests/blender/test_mouse_footage.py``) in a bpy session and prints the
figure lines they print:

* each calibration route (markers placed on the plate, a Blender camera
  matched to the synthetic one): focal length and camera height against the
  truth, and how far the ground points reproject; a card rendered through the
  calibrated Footage Camera: its foot against the true ground point and its
  height;
* the shared open-field mouse through the operators with their defaults: the
  solve (its time and how it stopped), then at five rendered frames the mouse's
  centroid against its actor's ground point, its dark area against the footage
  mouse's, its body axis against the footage's and against its direction of
  travel.

Run with the environment that has bpy: ``.venv/bin/python bench/bench_blender_figures.py``
(``.venv-blender42/bin/python`` for Blender 4.2). The mouse skips without
``../shared/footage``.
"""

import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
TESTS = ["tests/blender/test_calibration_ops.py", "tests/blender/test_mouse_footage.py"]
#: how the tests' figure lines begin
FIGURES = ("from markers", "from camera", "re-calibrated", "matched", "card:", "solve:", "frames [", "(i)", "(ii)")


def main():
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", *TESTS],
                         cwd=REPO, capture_output=True, text=True)
    lines = [ln.strip() for ln in run.stdout.splitlines()]
    shown = [ln for ln in lines if ln.startswith(FIGURES) or " focal " in ln]
    for ln in shown:
        print(ln)
    summary = next((ln for ln in reversed(lines) if " passed" in ln or " failed" in ln or " skipped" in ln), "")
    print(f"tests: {summary or 'no summary'} ({time.perf_counter() - t0:.0f} s)")
    if run.returncode != 0:
        print(run.stdout[-4000:], run.stderr[-2000:], sep="\n")
    return run.returncode


if __name__ == "__main__":
    sys.exit(main())
