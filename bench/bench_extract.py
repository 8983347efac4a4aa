"""Benchmark: extraction throughput and peak memory (footage -> sprite library).

Renders synthetic 640x480 clips (``core.synth.clip``), then runs ``extract`` on each
in a fresh subprocess, so that each peak RSS is that run's alone, and prints
frames per second end to end (decode, key, correct, write) and the peak memory
for every clip length. Memory must not grow with clip length: compare the
1,000- and 10,000-frame figures.

Run: ``.venv/bin/python bench/bench_extract.py [--frames 1000 10000] [--size 640x480]``
Target on the 2-core development machine: at least 60 frames/s at 640x480.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from core.synth.clip import synthesize  # noqa: E402

_CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, sys.argv[1])
from core.extraction.camera import Camera
from core.extraction.extract import ExtractOptions, extract
truth = json.load(open(sys.argv[2][:-4] + ".json"))
t = time.perf_counter()
r = extract(sys.argv[2], sys.argv[3], camera=Camera.from_json(truth["camera"]),
            options=ExtractOptions(mirror=sys.argv[4] == "1"))
dt = time.perf_counter() - t
print(json.dumps({"seconds": dt, "frames": r.frames, "kept": r.kept[0], "dropped": r.dropped[0],
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--mirror", action="store_true")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    target = 60.0
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-extract-") as tmp:
        for n in args.frames:
            clip = os.path.join(tmp, f"clip{n}.mp4")
            t = time.perf_counter()
            synthesize(clip, frames=n, seed=7, size=(w, h))
            synth_s = time.perf_counter() - t
            out = subprocess.run([sys.executable, "-c", _CHILD, REPO, clip, os.path.join(tmp, f"lib{n}"),
                                  "1" if args.mirror else "0"], capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            fps = r["frames"] / r["seconds"]
            rows.append((n, r, fps))
            print(f"{n:>6} frames {w}x{h}: extract {r['seconds']:.1f} s = {fps:.0f} frames/s "
                  f"({fps / target:.2f}x the {target:.0f}/s target), kept {r['kept']}, "
                  f"dropped {r['dropped']}, peak RSS {r['peak_mb']:.0f} MB  (synth {synth_s:.1f} s)", flush=True)
    if len(rows) > 1:
        (n0, r0, _), (n1, r1, _) = rows[0], rows[-1]
        print(f"peak memory {n1} vs {n0} frames: {r1['peak_mb']:.0f} / {r0['peak_mb']:.0f} MB "
              f"= {r1['peak_mb'] / r0['peak_mb']:.2f}x for {n1 / n0:.0f}x the frames")


if __name__ == "__main__":
    main()
