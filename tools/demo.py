"""The main job on the bundled default: synthetic footage through the pipeline.

Runs the command line's own subcommands in order, on footage it renders first
(the procedural creature of ``synth``; no download, no external data), and
prints what each step produced. Everything goes to ``out/demo/`` (or
``--out``); a re-run replaces it.

    ./dev demo [--out DIR] [--frames N] [--seed S]
"""

import argparse
import json
import os
import shutil
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _cli():
    sys.path.insert(0, REPO)
    import importlib.util
    spec = importlib.util.spec_from_file_location("video_sprites", os.path.join(REPO, "__init__.py"),
                                                  submodule_search_locations=[REPO])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules["video_sprites"] = pkg
    spec.loader.exec_module(pkg)
    from video_sprites import cli
    from video_sprites.core.cli import COMMANDS
    return cli, COMMANDS


def main(argv=None):
    ap = argparse.ArgumentParser(prog="./dev demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(REPO, "out", "demo"))
    ap.add_argument("--frames", type=int, default=900, help="frames of synthetic footage (default 900)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=30.0, help="seconds for the solver (default 30)")
    args = ap.parse_args(argv)
    cli, commands = _cli()
    out = os.path.abspath(args.out)
    if os.path.isdir(out):
        shutil.rmtree(out)
    os.makedirs(out)
    clip = os.path.join(out, "creature.mp4")
    camera = os.path.join(out, "camera.json")
    library = os.path.join(out, "creature.sprites")

    def step(title, argv_):
        print(f"\n== {title}: video_sprites {' '.join(argv_)}", flush=True)
        t = time.perf_counter()
        rc = cli.main(argv_)
        if rc != 0:
            print(f"demo: step '{title}' failed with exit status {rc}", file=sys.stderr)
            sys.exit(rc)
        print(f"   ({time.perf_counter() - t:.1f} s)")

    step("synthetic footage", ["synth", "-o", clip, "--frames", str(args.frames), "--seed", str(args.seed)])
    with open(clip[:-4] + ".json", encoding="utf-8") as fh:
        truth = json.load(fh)
    with open(camera, "w", encoding="utf-8") as fh:
        json.dump(truth["camera"], fh, indent=2)
    print(f"   camera of the synthetic scene -> {camera}")
    step("sprite extraction", ["extract", clip, "-o", library, "--camera", camera, "--mirror", "-q"])
    produced = [clip, camera, library]
    if "transitions" in commands:
        step("transitions", ["transitions", library])
    if "solve" in commands:
        spec = os.path.join(out, "circle_spec.json")
        with open(spec, "w", encoding="utf-8") as fh:
            json.dump(_circle_spec(library, truth), fh, indent=2)
        solution = os.path.join(out, "solution.json")
        step("optimization", ["solve", library, "--spec", spec, "-o", solution, "--seed", str(args.seed),
                              "--time-limit", str(args.time_limit)])
        produced += [spec, solution]
    print("\nDemo finished. Produced:")
    for p in produced:
        print(f"  {p}")


def _circle_spec(library, truth):
    """A walk once around a circle (the paper's Figure 7a) in the synthetic scene.

    Extracted displacements jitter with the gait and the footage has few long
    turns, so the path is held hard (distance 5000, remaining 3000 per metre,
    as in the footage scenes of ``bench/bench_scenes.py``) and the length is
    about what walking it takes (240-360 frames at 0.45 m/s); a patience of
    1000 tries leaves time in the 30 s for the random-walk start and restarts
    (``init`` ``"both"``).
    """
    import math
    # 0.7 m: the synthetic creature's own runs turn no tighter than about
    # 0.6 m, and a sprite animation can only turn as its footage does.
    c, r = [0.0, 1.0], 0.7
    pts = [[round(c[0] + r * math.cos(a), 4), round(c[1] + r * math.sin(a), 4)]
           for a in (2 * math.pi * k / 24 - math.pi / 2 for k in range(25))]
    return {"actors": [{"name": "creature", "library": 0, "start": pts[0],
                        "length": 300, "min_length": 240, "max_length": 360}],
            "constraints": [{"type": "path", "actor": "creature", "points": pts, "angle_strength": 1.0,
                             "distance_strength": 5000.0, "remaining_strength": 3000.0}],
            "optimizer": {"init": "both", "patience": 1000}}


if __name__ == "__main__":
    main()
