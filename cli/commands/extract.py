"""``extract FOOTAGE -o LIBRARY``: footage to sprite library."""

import os

from ...core.errors import VideoSpritesError
from ...core.extraction.extract import ExtractOptions, extract
from ...core.progress import TextProgress

HELP = "turn footage (video, image folder or printf pattern) into a sprite library"


def _rgb(text):
    parts = text.replace("#", "").strip()
    try:
        if "," in parts:
            vals = tuple(int(p) for p in parts.split(","))
        elif len(parts) == 6:
            vals = tuple(int(parts[i:i + 2], 16) for i in (0, 2, 4))
        else:
            raise ValueError
    except ValueError:
        raise VideoSpritesError(f"--key-colour {text!r}: give R,G,B (0-255) or a hex colour like 00ff00") from None
    return vals


def add_arguments(p):
    p.add_argument("footage", help="video file, folder of images, or printf pattern (shots/f_%%04d.png)")
    p.add_argument("-o", "--output", required=True, metavar="LIBRARY", help="library folder to create")
    p.add_argument("--key", choices=("auto", "chroma", "difference", "alpha"), default="auto",
                   help="keying: chroma (green screen), difference (background subtraction), alpha (RGBA "
                        "images), or auto (decide from the footage; default)")
    p.add_argument("--key-colour", metavar="RGB", help="chroma-key colour, R,G,B or hex (default: estimated)")
    p.add_argument("--mirror", action="store_true", help="add a mirrored copy of every sprite")
    p.add_argument("--turns", choices=("auto", "1", "2", "4"), default="auto",
                   help="seen from above: 4 adds copies of every sprite turned by 90, 180 and 270 degrees with "
                        "their motion, 2 the half turn, 1 none; auto (default): 4 where the footage is seen from "
                        "above (top-down), else 1 (refused where the subject stands upright)")
    p.add_argument("--camera", metavar="CAMERA.json",
                   help="ground-calibrated camera (see 'calibrate'); default: an uncalibrated view "
                        "(--camera-model)")
    p.add_argument("--camera-model", choices=("auto", "topdown", "side", "oblique"), default="auto",
                   help="without --camera: topdown (seen from above), side (a level side view: ground from the "
                        "lowest point, motion across the picture only), oblique (an elevated, tilted camera: "
                        "positions in the picture, sizes unknown until calibrated), or auto (decide from the "
                        "footage; default)")
    p.add_argument("--scale", type=float, metavar="M_PER_PX",
                   help="metres per pixel without --camera (default: from --known-length or --subject-height, "
                        "else 1 mm per pixel is assumed)")
    p.add_argument("--known-length", type=float, metavar="METRES",
                   help="a length in the footage (an arena's diameter, say) that sets the scale; with --between")
    p.add_argument("--between", metavar="X1,Y1,X2,Y2", help="the pixels the known length lies between")
    p.add_argument("--subject-height", type=float, metavar="METRES",
                   help="the subject's height: sets a side view's scale (implies a side view)")
    p.add_argument("--register", choices=("auto", "on", "off"), default="auto",
                   help="register frames to the background when the camera moves (auto: when the footage "
                        "shows it moving; default)")
    p.add_argument("--clean-plate", metavar="IMAGE_OR_FRAME",
                   help="key against this background instead of the median of sampled frames: an image of the "
                        "empty scene (the footage's size), or the number of a frame where the subject is away; "
                        "for a subject that sits still most of the clip")
    p.add_argument("--subjects", type=int, default=1, metavar="N",
                   help="track N subjects, each into its own library LIBRARY_1 .. LIBRARY_N (default 1)")
    p.add_argument("--min-motion", type=float, default=0.0, metavar="M_PER_S",
                   help="drop frames whose subject moves slower than this (default 0: keep all)")
    p.add_argument("--smooth", type=float, default=6.0, metavar="FRAMES",
                   help="smooth each run's ground track over this many frames (Gaussian sigma; 0: off; default 6)")
    p.add_argument("--raster-height", type=int, metavar="PX", help="billboard raster height (default: native)")
    p.add_argument("--range", metavar="START:STOP", help="use only frames START <= i < STOP")
    p.add_argument("--fps", type=float, help="frame rate of an image sequence (default 30)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing library")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")


def _range(text):
    if not text:
        return 0, None
    try:
        a, b = text.split(":")
        return int(a or 0), (int(b) if b else None)
    except ValueError:
        raise VideoSpritesError(f"--range {text!r}: expected START:STOP frame numbers, e.g. 0:500") from None


def _between(text):
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(","))
        if len(vals) != 4:
            raise ValueError
    except ValueError:
        raise VideoSpritesError(f"--between {text!r}: expected four pixel numbers X1,Y1,X2,Y2") from None
    return vals


def _clean_plate(text):
    """An image path, or a frame number (digits that are not an existing file)."""
    if text is None:
        return None
    if text.strip().isdigit() and not os.path.exists(text):
        return int(text)
    return text


def run(args):
    start, stop = _range(args.range)
    opts = ExtractOptions(start=start, stop=stop, key=args.key, key_colour=_rgb(args.key_colour) if args.key_colour else None,
                          mirror=args.mirror, subjects=args.subjects, min_motion=args.min_motion,
                          raster_height=args.raster_height, scale=args.scale, fps=args.fps, smooth=args.smooth,
                          camera_model=args.camera_model, known_length=args.known_length,
                          between=_between(args.between), subject_height=args.subject_height,
                          register=args.register,
                          turns=args.turns if args.turns == "auto" else int(args.turns), clean_plate=_clean_plate(args.clean_plate))
    result = extract(args.footage, args.output, camera=args.camera, options=opts, overwrite=args.overwrite,
                     progress=None if args.quiet else TextProgress())
    for line in result.summary():
        print(line)
    return 0
