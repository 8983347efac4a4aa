"""``calibrate``: write CAMERA.json from a checkerboard or marked ground points."""

from ...core.errors import VideoSpritesError
from ...core.extraction.calibration import calibrate_checkerboard, calibrate_ground_points, read_ground_points
from ...core.extraction.footage import open_footage

HELP = "write a ground-calibrated CAMERA.json from checkerboard views or marked ground points"


def _pair(text, what):
    try:
        a, b = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise VideoSpritesError(f"{what} {text!r}: expected two numbers like 9x6") from None
    return a, b


def add_arguments(p):
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkerboard", metavar="SOURCE", help="images, folder or video showing a checkerboard")
    src.add_argument("--points", metavar="POINTS.csv", help="CSV of u,v,x,y: pixel and ground metres, 4 or more")
    p.add_argument("--board", default="9x6", help="inner corners per row x per column (default 9x6)")
    p.add_argument("--square", type=float, default=0.025, help="checkerboard square size, metres (default 0.025)")
    p.add_argument("--ground-view", type=int, default=0,
                   help="which detected board view lies on the floor (default 0, the first)")
    p.add_argument("--footage", help="(with --points) the clip, for the image size")
    p.add_argument("--size", help="(with --points) image size WxH, instead of --footage")
    p.add_argument("-o", "--output", required=True, metavar="CAMERA.json")


def run(args):
    if args.checkerboard:
        cam, rms = calibrate_checkerboard(args.checkerboard, _pair(args.board, "--board"), args.square,
                                          ground_view=args.ground_view)
    else:
        if args.size:
            size = _pair(args.size, "--size")
        elif args.footage:
            size = open_footage(args.footage).size
        else:
            raise VideoSpritesError("--points needs the image size: give --footage or --size WxH")
        uv, xy = read_ground_points(args.points)
        cam, rms = calibrate_ground_points(uv, xy, size)
    cam.save(args.output)
    print(f"wrote {args.output}: {cam.model} camera, {cam.image_size[0]}x{cam.image_size[1]}, "
          f"focal {cam.K[0, 0]:.1f} px, height {cam.centre[2]:.3f} m, reprojection error {rms:.2f} px")
    return 0
