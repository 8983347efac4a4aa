"""Benchmark: the default transition rule on real footage, fast-changing and slow (issue 13).

Prints, at the default settings (strictness 1, no labels):

- the Kenney walk cycle with every second pose dropped, holds and turns,
  played as 600 frames of footage and mirrored (1,200 sprites): transitions
  per sprite, the share of kept non-natural transitions that lead to the
  right pose and facing (target >= 95%), the share of sprites that keep at
  least one right transition (target >= 70%);
- ``openfield_mouse.mp4``, all 2,330 frames, mirrored (4,660 sprites):
  transitions per sprite, the share of sprites with none, repeats ``i -> i``
  of moving sprites (sliding freezes);
- the threshold's two scales (frame step, near-duplicate level) on each.

Needs ``../shared/footage``. The mouse library is extracted once into
``--cache`` (default ``/tmp/vs13``) and reused.

Run: ``nice -n 10 .venv/bin/python bench/bench_transitions_footage.py [--cache DIR]``
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "core"))

from core.extraction.extract import ExtractOptions, extract  # noqa: E402
from core.io.library import load_library  # noqa: E402
from core.transitions.find import find_transitions  # noqa: E402
from test_transitions_footage import FOOTAGE, slow_figures, walk_figures, write_fast_walk  # noqa: E402


def scales(res):
    info = res.classifier.info
    return (f"threshold {res.classifier.stage2.threshold:.4g} (frame-step scale {info['frame_step_scale']:.4g}, "
            f"near-duplicate scale {info['near_duplicate_scale']:.4g})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default="/tmp/vs13", help="folder for the generated libraries")
    args = ap.parse_args()
    if not os.path.isdir(FOOTAGE):
        sys.exit(f"footage not found at {FOOTAGE}")
    os.makedirs(args.cache, exist_ok=True)

    walk = os.path.join(args.cache, "bench_fastwalk")
    pose, facing = write_fast_walk(walk, frames=600)
    lib = load_library(walk)
    t = time.perf_counter()
    res = find_transitions(lib, write=False)
    precision, with_right = walk_figures(lib, res.costs, pose, facing)
    print(f"== fast walk cycle: {len(lib)} sprites ({time.perf_counter() - t:.1f} s) ==")
    print(f"transitions per sprite: {res.stats['mean_per_frame']:.2f}")
    print(f"right pose and facing: {precision * 100:.1f}% of kept (target >= 95%) -> "
          f"{'OK' if precision >= 0.95 else 'MISSED'}")
    print(f"sprites with a right transition: {with_right * 100:.1f}% (target >= 70%) -> "
          f"{'OK' if with_right >= 0.7 else 'MISSED'}")
    print(scales(res))

    mouse = os.path.join(args.cache, "bench_mouse")
    if not os.path.isdir(mouse):
        t = time.perf_counter()
        extract(os.path.join(FOOTAGE, "openfield_mouse.mp4"), mouse, options=ExtractOptions(mirror=True))
        print(f"\nextracted the mouse in {time.perf_counter() - t:.1f} s")
    lib = load_library(mouse)
    t = time.perf_counter()
    res = find_transitions(lib, write=False)
    none, moving = slow_figures(lib, res.costs)
    print(f"\n== openfield mouse: {len(lib)} sprites ({time.perf_counter() - t:.1f} s) ==")
    print(f"transitions per sprite: {res.stats['mean_per_frame']:.2f}")
    print(f"sprites with none: {none * 100:.1f}%")
    print(f"moving repeats kept: {moving} (dropped {res.stats['moving_repeats_dropped']})")
    print(scales(res))
    print(f"ratio of threshold to the frame-step scale: mouse "
          f"{res.classifier.stage2.threshold / res.classifier.info['frame_step_scale']:.2f}")


if __name__ == "__main__":
    main()
