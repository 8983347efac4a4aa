"""Benchmark: one frame of a baked scene rendered by EEVEE and by Cycles, and how far apart they are.

Opens a baked .blend (default: the main job's ``out/demo/scene.blend``; run
``./dev demo`` first), renders ``--frame`` with each engine at the scene's
resolution, and prints each engine's time and the per-pixel difference of the
two frames (mean and 99th percentile, grey levels 0-255, RGBA). EEVEE runs
on software OpenGL here (no GPU): its first frame includes compiling the
shaders.

Run: ``nice -n 10 .venv/bin/python bench/bench_eevee.py [--blend FILE] [--frame N]``
"""

import argparse
import os
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blend", default=os.path.join(REPO, "out", "demo", "scene.blend"))
    ap.add_argument("--frame", type=int, default=84)
    ap.add_argument("--cycles-samples", type=int, default=8)
    ap.add_argument("--eevee-samples", type=int, default=4)
    args = ap.parse_args()
    if not os.path.isfile(args.blend):
        sys.exit(f"{args.blend} not found: run ./dev demo first, or pass --blend")
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="vs_bench_eevee_"))
    sys.path.insert(0, os.path.join(REPO, "tools"))
    import cv2
    import numpy as np

    import demo
    pkg = demo._package()
    import bpy
    pkg.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
    from video_sprites.scene import render
    scene = bpy.context.scene
    frames = {}
    with tempfile.TemporaryDirectory() as tmp:
        for engine, samples in (("EEVEE", args.eevee_samples), ("CYCLES", args.cycles_samples)):
            render.configure_render(scene, engine, samples=samples)
            t = time.perf_counter()
            (path,) = render.render_frames(scene, os.path.join(tmp, engine), frames=[args.frame])
            sec = time.perf_counter() - t
            frames[engine] = cv2.imread(path, cv2.IMREAD_UNCHANGED).astype(np.int64)
            print(f"{engine:6s} ({scene.render.engine}, {samples} samples, "
                  f"{scene.render.resolution_x * scene.render.resolution_percentage // 100} x "
                  f"{scene.render.resolution_y * scene.render.resolution_percentage // 100}): {sec:.1f} s")
    d = np.abs(frames["EEVEE"] - frames["CYCLES"])
    print(f"frame {args.frame}: EEVEE against Cycles, per pixel and channel: mean {d.mean():.3f}, "
          f"99% {np.percentile(d, 99):.1f}, max {d.max()} grey levels")


if __name__ == "__main__":
    main()
