"""``tag LIBRARY [NAME --frames RANGES [--remove]]``: name pose groups for frame constraints."""

import numpy as np

from ...core.errors import VideoSpritesError
from ...core.io.library import load_library
from ...core.io.tags import parse_frame_ranges, tag_frames, untag

HELP = "list, add or remove the pose-group tags of a library (for frame constraints)"


def add_arguments(parser):
    parser.add_argument("library", help="sprite library folder")
    parser.add_argument("name", nargs="?", help="tag name, e.g. standing (without it: list the tags)")
    parser.add_argument("--frames", metavar="RANGES",
                        help="source frames of the footage, e.g. 120-180,300 (mirrored sprites included)")
    parser.add_argument("--remove", action="store_true",
                        help="take those frames out of the tag (all of it without --frames)")


def run(args):
    if args.name is None:
        if args.frames or args.remove:
            raise VideoSpritesError("--frames and --remove need a tag NAME")
        lib = load_library(args.library)
        if not lib.tags:
            print(f"{args.library}: no tags")
        for name in sorted(lib.tags):
            frames = np.unique(np.asarray(lib.source_frame)[lib.tags[name]])
            print(f"{name}: {len(lib.tags[name])} sprites from {len(frames)} source frames")
        return 0
    ranges = parse_frame_ranges(args.frames) if args.frames else None
    if args.remove:
        left = untag(args.library, args.name, ranges)
        print(f"{args.name}: {left} sprites left")
        return 0
    if ranges is None:
        raise VideoSpritesError("give --frames RANGES to tag (or --remove)")
    added, total = tag_frames(args.library, args.name, ranges)
    print(f"{args.name}: added {added} sprites, {total} in all")
    return 0
