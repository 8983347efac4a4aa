"""Speed of the synthetic footage generator (``synth``), against 200 frames/s.

Run: ``.venv/bin/python bench/bench_synth.py [--frames N]``. For each size and
background it times :func:`core.synth.clip.synthesize` end to end (scene set-up,
rendering, mp4v encoding, truth JSON) and, separately, rendering alone with
:func:`core.synth.clip.render_frames`.
"""

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from core.synth.clip import render_frames, synthesize  # noqa: E402

TARGET_FPS = 200.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--masks", action="store_true", help="also write the alpha/shadow arrays")
    args = ap.parse_args()
    n = args.frames
    print(f"synth benchmark: {n} frames per run, target {TARGET_FPS:.0f} frames/s (end to end)")
    print("fps = frames / wall-clock seconds; cpu fps = frames / CPU seconds of this process "
          "(steadier on a shared machine; the encoder may use a second thread)")
    print(f"{'size':>9} {'background':>10} {'end-to-end fps':>15} {'ratio':>6} {'cpu fps':>8} "
          f"{'ratio':>6} {'render-only fps':>16}")
    with tempfile.TemporaryDirectory() as tmp:
        for size in ((320, 240), (640, 480)):
            for background in ("green", "plate"):
                out = os.path.join(tmp, f"bench_{size[0]}_{background}.mp4")
                t0, c0 = time.perf_counter(), time.process_time()
                synthesize(out, frames=n, size=size, background=background, masks=args.masks)
                end_to_end = n / (time.perf_counter() - t0)
                cpu = n / (time.process_time() - c0)
                t0 = time.perf_counter()
                for _frame in render_frames(frames=n, size=size, background=background):
                    pass
                render_only = n / (time.perf_counter() - t0)
                print(f"{size[0]:>4}x{size[1]:<4} {background:>10} {end_to_end:>15.1f} "
                      f"{end_to_end / TARGET_FPS:>6.2f} {cpu:>8.1f} {cpu / TARGET_FPS:>6.2f} "
                      f"{render_only:>16.1f}")


if __name__ == "__main__":
    main()
