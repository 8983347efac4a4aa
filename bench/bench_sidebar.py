"""Benchmark: solving a scene from the sidebar against ``solve`` on its exported spec.

The sidebar's Solve adds the scene export, live snapshots keyed onto the actors
a few times a second, and storing the result in the .blend. This prints both
wall times (median of ``--repeat`` runs each, alternating, after one warm-up
that fills the shortest-path cache), their ratio (target: at most 1.10) and
whether both found the same total (same spec and seed, same result).

Runs on Blender as a Python module with the add-on registered from this
checkout; the operator runs synchronously (``execute``), so the live updates
are paid on the same thread, as the worst case of the modal operator.

Usage::

    .venv/bin/python bench/bench_sidebar.py [--sprites 3000] [--actors 1] [--repeat 3]
"""

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "tests", "core"))

os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="video-sprites-bench-user-")

import bpy  # noqa: E402

from bench_live import load_addon  # noqa: E402
from motion_library import WALK_SPEED, make_motion_library  # noqa: E402


def build_scene(pkg, library, actors, frames, patience):
    from video_sprites.scene import libraries

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0
    libraries.add_library(scene, library)
    scene.video_sprites.patience, scene.video_sprites.seed = patience, 1
    radius = 0.8 * frames / 30.0 * WALK_SPEED / (2 * math.pi)
    for i in range(actors):
        scene.cursor.location = (3.0 * radius * i, 0.0, 0.0)
        bpy.ops.video_sprites.add_actor()
        obj = bpy.context.active_object
        obj.name = f"walker{i}"
        obj.video_sprites_actor.frame_start, obj.video_sprites_actor.frame_end = 1, frames
        obj.video_sprites_actor.min_length = frames // 2
        bpy.ops.video_sprites.add_path(shape="CIRCLE", size=radius)
    return scene


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sprites", type=int, default=3000)
    ap.add_argument("--actors", type=int, default=1)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--patience", type=int, default=600)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    pkg = load_addon()
    from video_sprites import cli

    work = tempfile.mkdtemp(prefix="video-sprites-bench-sidebar-")
    library = os.path.join(work, "walk.sprites")
    t = time.perf_counter()
    make_motion_library(library, args.sprites, seed=0)
    print(f"library: {args.sprites} sprites in {time.perf_counter() - t:.1f} s")
    scene = build_scene(pkg, library, args.actors, args.frames, args.patience)
    spec = os.path.join(work, "scene.json")
    out = os.path.join(work, "solution.json")
    bpy.ops.video_sprites.export_spec(filepath=spec)

    def sidebar():
        t0 = time.perf_counter()
        bpy.ops.video_sprites.solve()
        dt = time.perf_counter() - t0
        return dt, json.loads(bpy.data.texts[scene.video_sprites.solution_text].as_string())["total_cost"]

    def command_line():
        t0 = time.perf_counter()
        rc = cli.main(["solve", "--spec", spec, "-o", out, "--quiet"])
        dt = time.perf_counter() - t0
        assert rc == 0
        with open(out, encoding="utf-8") as fh:
            return dt, json.load(fh)["total_cost"]

    command_line()  # warm-up: shortest paths computed once and cached in the library
    side, cmd = [], []
    for _ in range(args.repeat):
        side.append(sidebar())
        cmd.append(command_line())
    ts, tc = statistics.median(t for t, _ in side), statistics.median(t for t, _ in cmd)
    same = len({round(c, 9) for _, c in side + cmd}) == 1
    print(f"{args.actors} actor(s) x {args.frames} frames, patience {args.patience}, {args.repeat} runs each")
    print(f"sidebar Solve:     {ts:7.2f} s  (runs {', '.join(f'{t:.2f}' for t, _ in side)})")
    print(f"solve on the spec: {tc:7.2f} s  (runs {', '.join(f'{t:.2f}' for t, _ in cmd)})")
    print(f"ratio sidebar / command line: {ts / tc:.3f} (target <= 1.10); same total: {same} "
          f"({side[0][1]:.6g} vs {cmd[0][1]:.6g})")


if __name__ == "__main__":
    main()
