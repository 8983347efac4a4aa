"""Benchmark: one subject per library (paper Section 2, several subjects).

Renders the synthetic crowds of ``tests/core/test_identities.py``
(:func:`core.synth.crowd.render_crowd`: three creatures whose blobs cross; one
that leaves and another that enters where it left), extracts them with
``--subjects 3`` and ``2``, and prints for every library its purity (the share
of its sprites that come from its most frequent true creature, each sprite
matched by source frame and ground position), the creatures it holds and its
drop counts (``merged``, ``identity``, ...). Then the real two-fly clip
(``../shared/footage/fly_pair.mp4``, first 300 frames, skipped when absent):
kept sprites per library, drops, the share of natural steps over 2 cm (a jump
to the other fly) and the closest the two libraries' flies come in a shared
frame.

Run: ``.venv/bin/python bench/bench_identities.py [--no-flies]``
Target: purity at least 0.99 in every library, merged frames counted.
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

from core.extraction.extract import ExtractOptions, extract  # noqa: E402
from core.io.library import load_library  # noqa: E402
from core.synth.crowd import CROSSING  # noqa: E402
from test_identities import EXIT_ENTER, crowd_clip, extract_crowd, identities, purity  # noqa: E402

FLIES = os.path.join(os.path.dirname(HERE), "..", "shared", "footage", "fly_pair.mp4")


def _crowd(name, tmp, frames, walks, subjects):
    folder = os.path.join(tmp, name)
    rows = crowd_clip(folder, frames=frames, walks=walks)
    t0 = time.perf_counter()
    res = extract_crowd(folder, os.path.join(tmp, name + "_lib"), subjects)
    print(f"{name}: {frames} frames, {subjects} subjects, {time.perf_counter() - t0:.1f} s")
    for path, who, dropped in zip(res.libraries, identities(res, rows), res.dropped):
        counts = np.bincount(who, minlength=len(walks)).tolist()
        why = ", ".join(f"{n} {r}" for r, n in dropped.items() if n) or "none"
        print(f"  {os.path.basename(path)}: {len(who)} sprites, purity {purity(who):.3f}, "
              f"by creature {counts}; dropped: {why}")


def _flies(tmp):
    if not os.path.exists(FLIES):
        print(f"fly_pair: {os.path.abspath(FLIES)} not present, skipped")
        return
    t0 = time.perf_counter()
    res = extract(FLIES, os.path.join(tmp, "fly"), options=ExtractOptions(subjects=2, stop=300))
    print(f"fly_pair: 300 frames, 2 subjects, {time.perf_counter() - t0:.1f} s")
    libs = [load_library(p) for p in res.libraries]
    for path, lib, dropped in zip(res.libraries, libs, res.dropped):
        steps = np.linalg.norm(lib.displacement[lib.successor >= 0], axis=1)
        why = ", ".join(f"{n} {r}" for r, n in dropped.items() if n) or "none"
        print(f"  {os.path.basename(path)}: {len(lib)} sprites; dropped: {why}; "
              f"steps over 2 cm {np.mean(steps > 0.02):.3f}")
    both = np.intersect1d(libs[0].source_frame, libs[1].source_frame)
    g = [dict(zip(lib.source_frame.tolist(), lib.ground)) for lib in libs]
    sep = [np.linalg.norm(g[0][f] - g[1][f]) for f in both]
    print(f"  frames in both: {len(both)}, closest the two flies come: {min(sep) * 1000:.1f} mm")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-flies", action="store_true", help="skip the real two-fly clip")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        _crowd("crossing", tmp, 180, CROSSING, 3)
        _crowd("exit_enter", tmp, 220, EXIT_ENTER, 2)
        if not args.no_flies:
            _flies(tmp)


if __name__ == "__main__":
    main()
