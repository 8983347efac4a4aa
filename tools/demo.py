"""The main job: synthetic footage to a rendered video of three directed creatures.

On the bundled default (no download, no external data) it runs the whole
pipeline and prints each stage with its time:

1. ``synth``: footage of the procedural creature walking over a tiled floor,
   with its camera (``camera.json``);
2. ``extract``: the sprite library (and the footage's background plate);
3. ``transitions``: which sprite may follow which;
4. scene: a .blend made with the add-on's scene layer, as an artist would in
   the sidebar: the library, the footage camera, the plate, and three actors:
   *Walker* walks a Bezier circle, *Crosser* walks a line across it while
   keeping away from both others, *Follower* keeps its place beside Walker;
5. ``animate``: solve, bake, save, render (Cycles, few samples, the footage's
   320x240), an MP4 and a contact sheet.

Everything goes to ``out/demo/`` (or ``--out``); a re-run replaces it. The
saved ``scene.blend`` opens in Blender 5.0 ready to tweak; the last line
printed is the one command that re-solves and re-renders it.

    ./dev demo [--out DIR] [--frames N] [--seed S] [--time-limit T] [--samples N] [--docs]
"""

import argparse
import json
import os
import shutil
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: the animation: 10 s at the footage's 30 fps, once round the circle at a walk
SCENE_FRAMES = 300
#: centre and radius of Walker's circle (metres on the ground, in view of the footage camera); the
#: synthetic creature's own runs turn no tighter than about 0.6 m
CIRCLE_CENTRE, CIRCLE_RADIUS = (0.0, 1.3), 0.8
#: Crosser's line, from and to: across the circle, from the front left to the back right (the
#: footage has few sprites walking towards the camera, so lines that way are hard to walk)
CROSS_FROM, CROSS_TO = (-1.7, 0.6), (1.7, 2.0)
#: Follower's place: 0.9 m to Walker's left (world -X), all the way round
FOLLOW_OFFSET = (-0.9, 0.0)
#: how close Crosser may come to the others (centre to centre)
KEEP_AWAY = 0.6


def _package():
    """This folder as the package ``video_sprites`` (as ``python <repo>`` loads it)."""
    if "video_sprites" in sys.modules:
        return sys.modules["video_sprites"]
    import importlib.util
    spec = importlib.util.spec_from_file_location("video_sprites", os.path.join(REPO, "__init__.py"),
                                                  submodule_search_locations=[REPO])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules["video_sprites"] = pkg
    spec.loader.exec_module(pkg)
    return pkg


class Stages:
    """``== stage: what`` lines, each closed by its time; the times kept for the summary."""

    def __init__(self):
        self.times = []

    def run(self, title, what, fn):
        print(f"\n== {title}: {what}", flush=True)
        t = time.perf_counter()
        value = fn()
        dt = time.perf_counter() - t
        self.times.append((title, dt))
        print(f"   ({dt:.1f} s)", flush=True)
        return value


def _cli_step(cli, argv):
    def fn():
        rc = cli.main(argv)
        if rc != 0:
            print(f"demo: 'video_sprites {' '.join(argv)}' failed with exit status {rc}", file=sys.stderr)
            sys.exit(rc)
    return fn


def _line_curve(collection, name, a, b):
    import bpy

    curve = bpy.data.curves.new(name, "CURVE")
    curve.dimensions = "3D"
    spline = curve.splines.new("BEZIER")
    spline.bezier_points.add(1)
    for bp, p in zip(spline.bezier_points, (a, b)):
        bp.co = (p[0], p[1], 0.0)
        bp.handle_left_type = bp.handle_right_type = "VECTOR"
    obj = bpy.data.objects.new(name, curve)
    collection.objects.link(obj)
    return obj


def build_scene(blend, library, camera_json, frames=SCENE_FRAMES, seed=0, time_limit=None):
    """Make the example scene with the add-on's scene layer and save it to ``blend``.

    Returns
    -------
    list of str
        Warnings (e.g. a plate fitted to the render size).
    """
    import bpy

    pkg = _package()
    from video_sprites.core.playback.bake import plate_path
    from video_sprites.scene import actors, camera, constraint_rows, libraries, plate

    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "video_sprites"):
        pkg.register()
    # Saved first, so the library, the plate and the baked sprites are stored relative to it.
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    context = bpy.context
    scene = context.scene
    scene.name = "Video Sprites Demo"
    item = libraries.add_library(scene, library)
    lib = libraries.open_library(libraries.library_abspath(item))
    scene.render.fps, scene.render.fps_base = int(round(lib.fps)), 1.0
    scene.frame_start, scene.frame_end = 1, frames
    settings = scene.video_sprites
    settings.seed = seed
    settings.patience = 1000
    settings.time_limit = float(time_limit or 0.0)

    camera.camera_from_file(scene, camera_json)
    warnings = []
    background = plate_path(lib)
    if background is not None:
        warnings += plate.set_plate(scene, background)
    else:
        warnings.append(f"library {item.name} has no background plate: the sprites render on transparent black")

    coll = scene.collection
    cx, cy = CIRCLE_CENTRE
    start = (cx, cy - CIRCLE_RADIUS)

    walker = actors.create_actor(context, item, name="Walker", location=(start[0], start[1], 0.0))
    row = constraint_rows.add_constraint(walker, "PATH", name="Circle")
    row.curve = constraint_rows.make_path_curve(coll, start, shape="CIRCLE", size=CIRCLE_RADIUS,
                                                name="Walker Path")
    # Footage turns are gentle and displacements jitter with the gait: hold the path hard. And
    # walk it whole: the circle's last part heads toward the camera, where the footage has few
    # sprites, and at 3000 per metre left the solve kept 0.6 m of it unwalked (walking it costs
    # more distance from the curve: 0.05 m against 0.02 m on average, within the tolerance).
    row.distance_strength, row.remaining_strength, row.tolerance = 5000.0, 20000.0, 0.1

    crosser = actors.create_actor(context, item, name="Crosser", location=(CROSS_FROM[0], CROSS_FROM[1], 0.0))
    row = constraint_rows.add_constraint(crosser, "PATH", name="Across")
    row.curve = _line_curve(coll, "Crosser Path", CROSS_FROM, CROSS_TO)
    row.distance_strength, row.remaining_strength, row.tolerance = 5000.0, 20000.0, 0.1

    follower = actors.create_actor(context, item, name="Follower",
                                   location=(start[0] + FOLLOW_OFFSET[0], start[1] + FOLLOW_OFFSET[1], 0.0))
    row = constraint_rows.add_constraint(follower, "FOLLOW", name="Behind Walker")
    # A world offset: with offsets in Walker's heading the solver kept the place for a
    # quarter of the circle at best (see the report of issue 12).
    row.leader, row.offset, row.offset_frame = walker, FOLLOW_OFFSET, "WORLD"
    row.strength, row.tolerance = 2000.0, 0.15

    for other in (walker, follower):
        row = constraint_rows.add_constraint(crosser, "AVOID", name=f"Avoid {other.name}")
        row.other, row.d_min, row.strength = other, KEEP_AWAY, 500.0

    for obj in (walker, crosser, follower):
        # Some slack in the length: the footage's runs end, and a walk that must fill an exact
        # number of frames may find no chain of transitions that does.
        obj.video_sprites_actor.min_length = int(0.75 * frames)
        obj.video_sprites_actor.max_length = int(1.25 * frames)
    camera.camera_from_file(scene, camera_json)  # again: the actors made since face it too
    scene.frame_set(scene.frame_start)
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    return warnings


def _save_png(path, rgba):
    import cv2
    import numpy as np

    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.asarray(rgba), cv2.COLOR_RGBA2BGRA),
                           [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise RuntimeError(f"cannot encode {path}")
    with open(path, "wb") as fh:
        fh.write(buf.tobytes())


def pictures(report, out, docs=False):
    """``demo_frame.png`` (a rendered frame where all three are in view) and ``convergence.png``."""
    import cv2

    from video_sprites.core.pictures.plot import convergence_plot

    made = []
    if report.solution is not None and report.solution.history:
        path = os.path.join(out, "convergence.png")
        _save_png(path, convergence_plot(report.solution.history))
        made.append(path)
    if report.frames:
        path = os.path.join(out, "demo_frame.png")
        # The frame where the three stand furthest apart in the picture shows each one best.
        frame = report.frames[_spread_frame(report.solution, len(report.frames))]
        img = cv2.imread(frame, cv2.IMREAD_UNCHANGED)
        if img is not None:
            ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
            with open(path, "wb") as fh:
                fh.write(buf.tobytes())
            made.append(path)
    if docs:
        for path in made:
            shutil.copyfile(path, os.path.join(REPO, "docs", os.path.basename(path)))
    return made


def _spread_frame(solution, n_frames):
    import numpy as np

    if solution is None or len(solution.actors) < 2:
        return n_frames // 2
    # Only frames where every actor is still walking (each has a position of its own there).
    n_frames = min([n_frames] + [len(a.positions) for a in solution.actors])
    best, best_k = -1.0, n_frames // 2
    for k in range(n_frames):
        pts = []
        for a in solution.actors:
            i = min(k, len(a.positions) - 1)
            pts.append(a.positions[i])
        pts = np.array(pts)
        gap = min(np.linalg.norm(pts[i] - pts[j]) for i in range(len(pts)) for j in range(i + 1, len(pts)))
        if gap > best:
            best, best_k = gap, k
    return best_k


def main(argv=None):
    """Run the main job; returns ``(stage times, animate report)``."""
    ap = argparse.ArgumentParser(prog="./dev demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(REPO, "out", "demo"))
    ap.add_argument("--frames", type=int, default=900, help="frames of synthetic footage (default 900)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=45.0, help="seconds for the solver (default 45)")
    ap.add_argument("--samples", type=int, default=8, help="Cycles samples per pixel (default 8)")
    ap.add_argument("--scene-frames", type=int, default=SCENE_FRAMES,
                    help=f"length of the animation in frames (default {SCENE_FRAMES})")
    ap.add_argument("--docs", action="store_true",
                    help="also copy the frame and the convergence plot into docs/ (for the README)")
    args = ap.parse_args(argv)
    started = time.perf_counter()
    _package()
    from video_sprites import cli
    from video_sprites.cli.commands import animate

    out = os.path.abspath(args.out)
    if os.path.isdir(out):
        shutil.rmtree(out)
    os.makedirs(out)
    clip = os.path.join(out, "creature.mp4")
    camera = os.path.join(out, "camera.json")
    library = os.path.join(out, "creature.sprites")
    blend = os.path.join(out, "scene.blend")
    render = os.path.join(out, "render")
    stages = Stages()

    stages.run("synthetic footage", f"video_sprites synth -o {clip}",
               _cli_step(cli, ["synth", "-o", clip, "--frames", str(args.frames), "--seed", str(args.seed),
                               "--background", "plate", "--quiet"]))
    with open(clip[:-4] + ".json", encoding="utf-8") as fh:
        truth = json.load(fh)
    with open(camera, "w", encoding="utf-8") as fh:
        json.dump(truth["camera"], fh, indent=2)
    print(f"   camera of the synthetic scene -> {camera}")
    stages.run("sprite extraction", f"video_sprites extract {clip} -o {library}",
               _cli_step(cli, ["extract", clip, "-o", library, "--camera", camera, "--mirror", "-q"]))
    stages.run("transitions", f"video_sprites transitions {library}",
               _cli_step(cli, ["transitions", library, "--quiet"]))
    warnings = stages.run("scene", f"{blend}: Walker on a circle, Crosser across it, Follower beside Walker",
                          lambda: build_scene(blend, library, camera, frames=args.scene_frames, seed=args.seed,
                                              time_limit=args.time_limit))
    for w in warnings:
        print(f"   note: {w}")

    command = ["animate", blend, "--render", render, "--samples", str(args.samples), "--engine", "cycles"]
    report = stages.run("animate", "video_sprites " + " ".join(command),
                        lambda: animate.animate(blend, render=render, samples=args.samples, engine="cycles",
                                                quiet=True))
    made = stages.run("pictures", "a frame and the convergence plot", lambda: pictures(report, out, args.docs))

    total = time.perf_counter() - started
    print("\nDemo finished in {:.1f} s. Stages:".format(total))
    for title, dt in stages.times:
        print(f"  {title:<18} {dt:7.1f} s")
    for name, dt, _summary in report.stages:
        print(f"    animate {name:<13} {dt:7.1f} s")
    if report.frames:
        print(f"  render per frame   {report.seconds('render') / len(report.frames):7.2f} s")
    print("Produced:")
    for p in [clip, camera, library, blend, report.movie, report.sheet] + made:
        if p:
            print(f"  {p}")
    rel = os.path.relpath(blend, REPO) if blend.startswith(REPO + os.sep) else blend
    rel_render = os.path.relpath(render, REPO) if render.startswith(REPO + os.sep) else render
    print(f"\nOpen {rel} in Blender 5.0 or newer, move 'Walker Path' (or any actor), save, and re-render with:\n"
          f"  ./dev cli animate {rel} --render {rel_render} --samples {args.samples}")
    return stages.times, report


if __name__ == "__main__":
    main()
