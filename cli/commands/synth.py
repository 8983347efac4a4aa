"""``synth``: render synthetic footage of a walking creature with its ground truth."""

import argparse
import re

from ...core.progress import TextProgress
from ...core.synth.clip import BACKGROUNDS, output_paths, synthesize

HELP = "render synthetic footage (a walking creature) with exact ground truth: OUT.mp4 + OUT.json"


def _size(text):
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"size must look like 320x240 (got {text!r})")
    return int(m.group(1)), int(m.group(2))


def add_arguments(parser):
    parser.add_argument("-o", "--output", required=True, metavar="OUT.mp4",
                        help="video to write; the truth goes to OUT.json beside it (existing files "
                             "of these names are replaced)")
    parser.add_argument("--frames", type=int, default=300, help="number of frames (default 300)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--size", type=_size, default=(320, 240), metavar="WxH",
                        help="image size, even numbers (default 320x240)")
    parser.add_argument("--background", choices=BACKGROUNDS, default="green",
                        help="green paper, or a static tiled floor plate (default green)")
    parser.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    parser.add_argument("--masks", action="store_true",
                        help="also write the true alpha (OUT.masks.npy) and shadow opacity "
                             "(OUT.shadow.npy), (N, H, W) uint8")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def run(args):
    truth = synthesize(args.output, frames=args.frames, seed=args.seed, size=args.size,
                       background=args.background, fps=args.fps, masks=args.masks,
                       progress=None if args.quiet else TextProgress())
    rows = truth["frames"]
    states = {s: sum(r["state"] == s for r in rows) for s in ("walk", "run", "stop")}
    inside = sum(r["inside"] for r in rows)
    paths = output_paths(args.output)
    written = [paths["video"], paths["truth"]] + ([paths["masks"], paths["shadow"]] if args.masks else [])
    w, h = truth["image_size"]
    print(f"wrote {', '.join(written)}")
    print(f"{len(rows)} frames {w}x{h} at {truth['fps']:g} fps, {truth['background']} background, "
          f"seed {truth['seed']}; walk {states['walk']}, run {states['run']}, stop {states['stop']} "
          f"frames; fully inside in {inside}")
    return 0
