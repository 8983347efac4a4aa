"""Benchmark: transitions of a 30,000-sprite library (the paper's hamster scale).

Writes a procedural library (15,000 walking-animal sprites at 48 x 64 with a
periodic gait, heading and speed that drift, lighting that changes from run to
run, plus their mirrors), then finds its transitions and prints the time, the
peak memory, the stage-1 rejection ratio and the counts. At N = 5,000 it also
times stage 2 on every pair (block by block) against the two-stage method.

Run: ``.venv/bin/python bench/bench_transitions.py [--sprites 30000] [--small-n 5000]``
Targets on the 2-core development machine: 30,000 sprites in <= 60 s and <= 4 GB.
"""

import argparse
import os
import resource
import shutil
import sys
import tempfile
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from core.transitions.classifier import train_default  # noqa: E402
from core.transitions.features import compute_features  # noqa: E402
from core.io.library import load_library  # noqa: E402
from core.io.library_writer import LibraryWriter  # noqa: E402
from core.transitions.find import find_transitions, stage1_candidates, stage2_differences  # noqa: E402

W, H = 48, 64
RASTER = {"width": W, "height": H, "metres_per_pixel": 0.004, "ground_row": 60}


def draw_sprite(phase, heading, colour, stretch):
    """One side-view animal: body, head, four legs swinging with the gait phase."""
    img = np.zeros((H, W, 4), np.uint8)
    facing = 1 if np.cos(heading) >= 0 else -1
    # seen end-on the body looks shorter
    half_len = int(round(8 + 8 * abs(np.cos(heading)) * stretch))
    cx, cy = W // 2, 40
    col = tuple(int(c) for c in colour) + (255,)
    cv2.ellipse(img, (cx, cy), (half_len, 7), 0, 0, 360, col, -1, cv2.LINE_AA)
    cv2.circle(img, (cx + facing * (half_len + 3), cy - 5), 5, col, -1, cv2.LINE_AA)
    dark = tuple(int(c * 0.6) for c in colour) + (255,)
    for k, off in enumerate((-0.7, -0.4, 0.4, 0.7)):
        swing = 7 * np.sin(phase + (np.pi if k % 2 else 0.0))
        x0 = cx + int(off * half_len)
        cv2.line(img, (x0, cy + 4), (int(x0 + swing), RASTER["ground_row"]), dark, 3, cv2.LINE_AA)
    return img


def write_library(dest, originals, seed=0):
    """A procedural library of ``originals`` sprites plus mirrors; returns seconds taken.

    One animal in an arena lit from one side: it rests, walks or runs in bouts,
    turns gradually, and is sometimes lost by the tracker (a new run starts).
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    shadow = np.zeros((H, W), np.uint8)
    fur = np.array([170.0, 120.0, 80.0])
    with LibraryWriter(dest, RASTER, 30.0, {"path": "procedural"}, {"seed": seed}, overwrite=True) as w:
        frame, made = 0, 0
        pos, heading, phase, speed = np.zeros(2), 0.0, 0.0, 0.0
        while made < originals:
            run = int(min(rng.integers(100, 600), originals - made))
            new_run = True
            while run > 0:
                bout = int(min(rng.integers(20, 120), run))
                target = rng.choice([0.002, 0.012, 0.03], p=[0.2, 0.5, 0.3]) * rng.uniform(0.7, 1.3)
                turn = rng.normal(0, 0.04)
                for _ in range(bout):
                    speed += 0.1 * (target - speed)
                    heading += turn + rng.normal(0, 0.02)
                    phase += 0.05 + 14.0 * speed
                    pos = np.clip(pos + speed * np.array([np.cos(heading), np.sin(heading)]), -3, 3)
                    light = 0.75 + 0.25 * (pos[0] + 3) / 6  # lamp on the +x side
                    w.add(draw_sprite(phase, heading, fur * light, 1.0 + 4 * speed), shadow, pos,
                          (0.1, 0.06), frame, new_run=new_run)
                    new_run = False
                    frame += 1
                run -= bout
                made += bout
            frame += 10
        w.finish(mirror=True, camera_right=(1.0, 0.0))
    return time.perf_counter() - t0


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def full_stage2_seconds(features, classifier, block_rows=256):
    """Stage 2 on every pair ``i < j``, block by block; returns (seconds, pairs, kept)."""
    n = len(features)
    t0 = time.perf_counter()
    pairs = kept = 0
    for r0 in range(0, n, block_rows):
        r1 = min(r0 + block_rows, n)
        ii = np.repeat(np.arange(r0, r1), n - 1 - np.arange(r0, r1))
        jj = np.concatenate([np.arange(r + 1, n) for r in range(r0, r1)])
        _, ok = stage2_differences(features, classifier, ii, jj)
        pairs += len(ii)
        kept += int(ok.sum())
    return time.perf_counter() - t0, pairs, kept


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sprites", type=int, default=30000, help="total sprites (half originals, half mirrors)")
    ap.add_argument("--small-n", type=int, default=5000, help="library size for the full stage-2 comparison")
    ap.add_argument("--keep", action="store_true", help="keep the generated libraries (printed paths)")
    args = ap.parse_args()
    root = tempfile.mkdtemp(prefix="bench_transitions_")
    try:
        big = os.path.join(root, "big")
        gen = write_library(big, args.sprites // 2, seed=1)
        print(f"generated {args.sprites} sprites in {gen:.1f} s ({big})")
        rss0 = peak_rss_mb()
        t0 = time.perf_counter()
        res = find_transitions(big, seed=0)
        total = time.perf_counter() - t0
        s = res.stats
        print(f"\n== N = {s['sprites']} ==")
        print(f"total seconds: {total:.2f}  (" + ", ".join(f"{k} {v:.2f}" for k, v in s["seconds"].items()) + ")")
        print(f"peak RSS: {peak_rss_mb():.0f} MB (before transitions: {rss0:.0f} MB)")
        print(f"pairs considered: {s['pairs_considered']}, passed stage 1: {s['stage1_passed']}")
        print(f"stage-1 rejection ratio: {s['stage1_rejection_ratio']:.5f} "
              f"(1 in {s['pairs_considered'] / max(s['stage1_passed'], 1):.0f} pairs reaches stage 2)")
        print(f"stage 2 kept: {s['stage2_kept']}, capped sprites: {s['stage1_capped_sprites']}")
        print(f"transitions kept: {s['transitions']}, mean per frame: {s['mean_per_frame']:.2f}, "
              f"frames with none: {s['frames_with_none']}")
        print(f"targets: <= 60 s -> {'OK' if total <= 60 else 'MISSED'}, "
              f"<= 4096 MB -> {'OK' if peak_rss_mb() <= 4096 else 'MISSED'}")
        del res

        small = os.path.join(root, "small")
        write_library(small, args.small_n // 2, seed=2)
        lib = load_library(small)
        feats = compute_features(lib, align="vertical")  # as find_transitions does
        clf = train_default(feats, np.asarray(lib.successor), seed=0)
        t0 = time.perf_counter()
        a, b, _ = stage1_candidates(feats, clf.stage1)
        _, ok2 = stage2_differences(feats, clf, a, b)
        two = time.perf_counter() - t0
        full, pairs, kept_full = full_stage2_seconds(feats, clf)
        print(f"\n== N = {len(lib)}: two-stage vs stage 2 on every pair ==")
        print(f"two-stage (stage 1 + stage 2 on {len(a)} pairs): {two:.3f} s, kept {int(ok2.sum())}")
        print(f"stage 2 on all {pairs} pairs: {full:.2f} s, kept {kept_full}")
        print(f"speed-up: {full / two:.1f}x (paper: about 100x); "
              f"two-stage finds {int(ok2.sum()) / max(kept_full, 1) * 100:.1f}% of the pairs stage 2 alone keeps")
        print(f"peak RSS: {peak_rss_mb():.0f} MB")
    finally:
        if args.keep:
            print(f"kept {root}")
        else:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
