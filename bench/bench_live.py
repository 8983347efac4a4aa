"""Benchmark: one live-solve update of the scene, against its 20 ms budget.

A live solve hands the scene a snapshot of every actor's track a few times a
second (:func:`scene.apply_solution.apply_tracks`): 64 actors x 300 frames of
``delta_location`` x, y and sprite keys, then the preview images of the
actors whose current sprite changed. Prints the median of 20 updates in
milliseconds and its ratio to the budget, for an update that only moves the
actors and for one that also changes every shown sprite; then the preview
refresh alone (64 sprites rewritten, as after a frame change) and a whole
``frame_set`` (depsgraph plus the handler).

Runs on Blender as a Python module (``bpy``), with the add-on registered from
this checkout; Blender's user folders point at a temporary folder.

Usage::

    .venv/bin/python bench/bench_live.py [--actors 64] [--frames 300] [--raster 128] [--repeat 20]
"""

import argparse
import importlib.util
import os
import shutil
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)

_USER = tempfile.mkdtemp(prefix="video-sprites-bench-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER

import numpy as np  # noqa: E402

import bpy  # noqa: E402

from core.io.library_writer import LibraryWriter  # noqa: E402

BUDGET_MS = 20.0


def load_addon():
    """This checkout as the package ``video_sprites``, registered."""
    spec = importlib.util.spec_from_file_location("video_sprites", os.path.join(REPO, "__init__.py"),
                                                  submodule_search_locations=[REPO])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules["video_sprites"] = pkg
    spec.loader.exec_module(pkg)
    pkg.register()
    return pkg


def write_library(dest, raster, n=120, seed=0):
    """``n`` sprites of a ``raster`` x ``raster`` billboard: noisy discs of changing size."""
    import cv2

    rng = np.random.default_rng(seed)
    meta = {"width": raster, "height": raster, "metres_per_pixel": 0.4 / raster, "ground_row": raster - 8}
    with LibraryWriter(dest, meta, 30.0, {"path": "bench"}, {}, overwrite=True) as w:
        for t in range(n):
            img = np.zeros((raster, raster, 4), np.uint8)
            r = int(raster * (0.2 + 0.15 * np.sin(2 * np.pi * t / 12)))
            cv2.circle(img, (raster // 2, raster // 2), r, (200, 120, 60, 255), -1)
            img[..., :3] = np.clip(img[..., :3] + rng.normal(0, 8, (raster, raster, 3)), 0, 255).astype(np.uint8)
            w.add(img, np.zeros((raster, raster), np.uint8), (0.01 * t, 0.0), (0.2, 0.3), t)
        w.finish()
    return dest


class Track:
    def __init__(self, name, frames, sprites, positions):
        self.name, self.frames, self.sprites, self.positions = name, frames, sprites, positions


def tracks_for(names, n_frames, n_sprites, k):
    """Update ``k`` of a live solve: every position and (shifted by k) every sprite differs."""
    rng = np.random.default_rng(k)
    frames = np.arange(1, n_frames + 1, dtype=np.int64)
    out = []
    for i, name in enumerate(names):
        steps = rng.normal(0, 0.01, (n_frames, 2))
        pos = np.cumsum(steps, axis=0) + (i % 8, i // 8)
        sprites = (np.arange(n_frames) + 7 * i + k) % n_sprites
        out.append(Track(name, frames, sprites.astype(np.int64), pos))
    return out


def median_ms(fn, setups, repeat):
    times = []
    for k in range(repeat):
        arg = setups(k)
        t = time.perf_counter()
        fn(arg)
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actors", type=int, default=64)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--raster", type=int, default=128, help="sprite billboard size in pixels")
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()

    pkg = load_addon()
    actors = importlib.import_module(pkg.__name__ + ".scene.actors")
    apply_solution = importlib.import_module(pkg.__name__ + ".scene.apply_solution")
    preview = importlib.import_module(pkg.__name__ + ".scene.preview")
    libraries = importlib.import_module(pkg.__name__ + ".scene.libraries")

    work = tempfile.mkdtemp(prefix="video-sprites-bench-live-")
    try:
        path = write_library(os.path.join(work, "bench.sprites"), args.raster)
        scene = bpy.context.scene
        item = libraries.add_library(scene, path)
        n_sprites = item.count
        names = [actors.create_actor(bpy.context, item, name=f"A{i:02d}", location=(i % 8, i // 8, 0)).name
                 for i in range(args.actors)]
        scene.frame_set(1)
        apply_solution.apply_tracks(scene, tracks_for(names, args.frames, n_sprites, 0))  # first keys: allocation

        fixed_sprites = tracks_for(names, args.frames, n_sprites, 0)

        def moved_only(k):
            tr = tracks_for(names, args.frames, n_sprites, k + 1)
            for t, f in zip(tr, fixed_sprites):
                t.sprites = f.sprites
            return tr

        t_keys = median_ms(lambda tr: apply_solution.apply_tracks(scene, tr), moved_only, args.repeat)
        t_all = median_ms(lambda tr: apply_solution.apply_tracks(scene, tr),
                          lambda k: tracks_for(names, args.frames, n_sprites, k + 100), args.repeat)

        # A live solve's update: the solve operator passes the dict of what it keyed last, so
        # actors whose track did not change are skipped; here an eighth of them changed.
        previous = {}
        apply_solution.apply_tracks(scene, tracks_for(names, args.frames, n_sprites, 200), previous=previous)

        def some_changed(k):
            tr = tracks_for(names, args.frames, n_sprites, 200)
            changed = tracks_for(names, args.frames, n_sprites, 300 + k)
            return [changed[i] if i % 8 == k % 8 else t for i, t in enumerate(tr)]

        t_some = median_ms(lambda tr: apply_solution.apply_tracks(scene, tr, previous=previous), some_changed,
                           args.repeat)

        # What the solve operator does: at most 16 images an update, the rest on the next ticks.
        limit = 16
        left = set()
        t_limited = median_ms(lambda tr: apply_solution.apply_tracks(scene, tr, image_limit=limit, left=left),
                              lambda k: tracks_for(names, args.frames, n_sprites, k + 500), args.repeat)

        def after_update(k):  # an update just left its images for later (not timed)
            left.clear()
            apply_solution.apply_tracks(scene, tracks_for(names, args.frames, n_sprites, k + 700), image_limit=limit,
                                        left=left)

        t_tick = median_ms(lambda _: preview.refresh_left(scene, left, limit), after_update, args.repeat)

        def step_frame(k):
            scene.frame_current = 2 + k  # no handler: refresh() below does its work
            return scene

        t_refresh = median_ms(preview.refresh, step_frame, args.repeat)
        t_frame_set = median_ms(scene.frame_set, lambda k: 40 + k, args.repeat)
        written = preview.refresh(scene)  # nothing changed since the last frame: nothing written

        n = args.actors
        print(f"{n} actors x {args.frames} frames, {args.raster}x{args.raster} sprites, bpy {bpy.app.version_string}, "
              f"median of {args.repeat}:")
        print(f"  apply_tracks, positions only:      {t_keys:7.2f} ms  ({t_keys / BUDGET_MS:.2f} x the "
              f"{BUDGET_MS:.0f} ms budget)")
        print(f"  apply_tracks, every sprite new:    {t_all:7.2f} ms  ({t_all / BUDGET_MS:.2f} x the budget)")
        print(f"  live update, every sprite new, {limit} images now: {t_limited:7.2f} ms  "
              f"({t_limited / BUDGET_MS:.2f} x the budget; the rest follow on later ticks)")
        print(f"  a later tick, {limit} more images:    {t_tick:7.2f} ms")
        print(f"  live update, {n // 8} of {n} changed:     {t_some:7.2f} ms  ({t_some / BUDGET_MS:.2f} x the budget)")
        print(f"  preview refresh, {n} sprites new:   {t_refresh:7.2f} ms  ({t_refresh / n * 1e3:.0f} us per actor)")
        print(f"  frame_set with the handler:        {t_frame_set:7.2f} ms")
        print(f"  refresh with nothing new: {written} images written")
    finally:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(_USER, ignore_errors=True)


if __name__ == "__main__":
    main()
