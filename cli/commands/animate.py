"""``animate SCENE.blend``: solve every sprite actor (unless solved already), bake, save, and optionally render.

The headless path from an authored scene to pictures, for a terminal or a
render farm. Two ways in, one handler::

    python <add-on folder> animate SCENE.blend [options]        # the bpy module
    blender -b SCENE.blend -c video_sprites animate [options]    # Blender, add-on enabled
    blender -c video_sprites animate SCENE.blend [options]       # the same; the handler opens it

``-c`` consumes every argument after it and runs once Blender has loaded the
files named before it, so a .blend goes before ``-c`` (Blender opens it) or
after the subcommand (the handler opens it). Under the bpy module the add-on
is not installed: the handler registers it from this package for the run, so
the .blend's actor settings read.

Stages, each printed with its time: open, solve (the Solve button's path,
:mod:`scene.solve`: core's optimizer on the spec the scene makes, keyed onto
the actors and stored in the .blend), bake (image sequences into the scene's
Bake Folder, as the Bake button writes them: ``//sprites`` beside the .blend
unless the scene says otherwise), save (a copy written next to the .blend,
then renamed over it), and with ``--render`` the frames (PNG), an MP4 and a
contact sheet.

The solve is skipped when the stored solution is current: it was solved (by
Solve in the sidebar or by ``animate``) for the very spec the scene makes now,
seed and optimizer settings included (:func:`scene.solve.stale_reason`
compares the pieces stored with it). Moving a path curve, an actor or a
target, changing a constraint, the Seed, Time Limit or Patience, or the
library's transitions makes it solve again. ``--solve`` always solves;
``--no-solve`` never does and fails, naming what changed, when the stored
solution is not current. With no solve and the bake up to date, bake and save
are skipped too: the .blend is left as it was.

The render uses what the sidebar's *Bake and Render* panel shows: its Engine
and Samples, and the scene's frame range (Start to End, as the panel's Render
Animation renders it), unless ``--engine``/``--samples``/``--frames`` say
otherwise; the render line says which were used and where they came from.

Nothing is lost on the way: bad input is found before the solve where it can
be (the file, the output folder, the bake folder, the camera), and is one
line and a non-zero exit. The .blend is replaced only by a complete copy,
after the bake; Ctrl-C before that leaves it as it was (exit 130). Ctrl-C
while rendering keeps the saved, solved .blend; the render folder keeps what
it had (frames appear only once all of them are rendered).
"""

import os
import re
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

from ...core.errors import Cancelled, VideoSpritesError
from ...core.io.atomic import make_temp, probe_writable

__all__ = ["HELP", "add_arguments", "run", "animate", "AnimateReport", "parse_frames"]

HELP = ("solve every sprite actor of a .blend (unless its stored solution is current), bake the sprites into its "
        "Bake Folder (//sprites unless the scene sets another), save it, and optionally render frames and an MP4 "
        "with the Render panel's settings")

#: subfolders and files written under ``--render OUT_DIR``
FRAMES_DIR = "frames"
MOVIE_NAME = "animation.mp4"
SHEET_NAME = "contact_sheet.png"
#: frames on the contact sheet, at most (4 rows of 4)
SHEET_FRAMES = 16
#: the engines in the Render panel's words
_ENGINE_WORDS = {"CYCLES": "Cycles", "EEVEE": "EEVEE"}


def parse_frames(text):
    """``"A-B"`` (inclusive, A <= B) or ``"A"`` -> ``(A, B)``; ValueError otherwise."""
    m = re.fullmatch(r"\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*)?", text or "")
    if not m:
        raise ValueError(f"frames must look like 1-120 (got {text!r})")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) is not None else a
    if b < a:
        raise ValueError(f"frames {text!r}: the last frame comes before the first")
    return a, b


def _frames_arg(text):
    import argparse

    try:
        return parse_frames(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def add_arguments(parser):
    parser.add_argument("blend", nargs="?", metavar="SCENE.blend",
                        help="the scene (default: the file Blender opened, as in blender -b SCENE.blend -c ...)")
    parser.add_argument("--render", metavar="OUT_DIR",
                        help=f"also render: OUT_DIR/{FRAMES_DIR}/####.png, OUT_DIR/{MOVIE_NAME}, "
                             f"OUT_DIR/{SHEET_NAME}")
    parser.add_argument("--frames", type=_frames_arg, metavar="A-B",
                        help="frames to render (inclusive; default the scene's frame range, Start to End, as the "
                             "Render panel's Render Animation)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: the scene's Seed)")
    parser.add_argument("--time-limit", type=float, default=None, metavar="T",
                        help="seconds to optimize (default: the scene's Time Limit; results then depend on "
                             "machine speed)")
    parser.add_argument("--samples", type=int, default=None, metavar="N",
                        help="render samples (default: the Render panel's Samples)")
    parser.add_argument("--engine", choices=("cycles", "eevee"), default=None,
                        help="render engine (default: the Render panel's Engine, Cycles in a new scene)")
    when = parser.add_mutually_exclusive_group()
    when.add_argument("--solve", dest="solve", action="store_const", const=True, default=None,
                      help="solve even when the stored solution is current (default: solve only when the scene "
                           "changed since its last solve)")
    when.add_argument("--no-solve", dest="solve", action="store_const", const=False,
                      help="never solve; fail, naming what changed, when the stored solution is not current")
    parser.add_argument("--quiet", action="store_true", help="only the stage lines, no progress")


@dataclass
class AnimateReport:
    """What :func:`animate` did.

    Attributes
    ----------
    blend : str
        The saved .blend.
    stages : list of (str, float, str)
        ``(stage, seconds, summary)`` in order.
    solution : core.io.solution_file.Solution
        The solution rendered: the new one, or the stored one when the solve was skipped.
    solved : bool
        The solve ran (False: the stored solution was current, or ``--no-solve``).
    why_solved : str
        Why it solved or not: what changed since the last solve, ``"--solve"``,
        or ``"the stored solution is current"``.
    frames : list of str
        Rendered PNGs (empty without rendering).
    render_settings : dict
        ``{"engine": "CYCLES", "samples": 16, "frames": (1, 300)}`` as rendered, with
        ``"from"``: for each, where it came from (the option or the panel).
    movie, sheet : str or None
        The MP4 and the contact sheet.
    saved : bool
        The .blend was written.
    """

    blend: str
    stages: list = field(default_factory=list)
    solution: object = None
    solved: bool = False
    why_solved: str = ""
    frames: list = field(default_factory=list)
    render_settings: dict = field(default_factory=dict)
    movie: str = None
    sheet: str = None
    saved: bool = False

    def seconds(self, stage):
        """Seconds spent in ``stage`` (0 when it did not run)."""
        return sum(s for name, s, _ in self.stages if name == stage)


class _Log:
    """Stage lines on stdout (``[open] ... 0.4 s``); progress on stderr unless quiet."""

    def __init__(self, report, quiet=False, stream=None):
        self.report = report
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stdout
        self.stage = None

    def progress(self):
        if self.quiet:
            return None
        from ...core.progress import TextProgress

        return TextProgress()

    def begin(self, stage, what):
        self.stage = stage
        self._t = time.perf_counter()
        self.stream.write(f"[{stage}] {what}\n")
        self.stream.flush()

    def elapsed(self):
        return time.perf_counter() - self._t

    def end(self, summary):
        dt = self.elapsed()
        self.report.stages.append((self.stage, dt, summary))
        self.stream.write(f"[{self.stage}] {summary} ({dt:.1f} s)\n")
        self.stream.flush()
        self.stage = None


def _fail(message, path=None):
    raise VideoSpritesError(message, path=path)


def _check_blend(path):
    if not os.path.exists(path):
        _fail(f"{path}: no such file", path)
    if not os.path.isfile(path):
        _fail(f"{path}: not a file", path)
    if not path.lower().endswith(".blend"):
        _fail(f"{path}: not a .blend file", path)
    with open(path, "rb") as fh:
        head = fh.read(7)
    # Uncompressed files start with BLENDER; compressed ones (zstd or gzip) cannot be told apart cheaply.
    if head != b"BLENDER" and head[:4] != b"\x28\xb5\x2f\xfd" and head[:2] != b"\x1f\x8b":
        _fail(f"{path}: not a .blend file (it does not start like one)", path)
    folder = os.path.dirname(path)
    try:
        probe_writable(folder)
    except OSError as err:
        _fail(f"{path}: its folder is not writable ({err.strerror}), so the solved scene cannot be saved beside it",
              path)


def _check_output(out_dir):
    """The render folder exists or can be made, and is writable; checked before solving."""
    out = os.path.abspath(out_dir)
    if os.path.exists(out) and not os.path.isdir(out):
        _fail(f"cannot render into {out_dir}: it is a file", out_dir)
    probe = out
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        _fail(f"cannot render into {out_dir}: {probe} is a file, not a folder", out_dir)
    try:
        probe_writable(probe)
    except OSError as err:
        _fail(f"cannot render into {out_dir}: {probe} is not writable ({err.strerror})", out_dir)
    return out


def _open(path):
    import bpy

    try:
        bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    except RuntimeError as err:
        # Blender's message names the file and why (e.g. saved by a newer Blender).
        msg = str(err).strip().splitlines()[-1] if str(err).strip() else "cannot be opened"
        _fail(f"{path}: {msg.removeprefix('Error: ').strip()}", path)
    return bpy.context.scene


def _render_settings(scene, engine, samples, frames):
    """``(engine id, samples, (first, last), sources)``: the options, else what the Render panel shows.

    The panel's Engine and Samples (``scene.video_sprites``), not Blender's own
    render engine (EEVEE in a new file), and the scene's Start to End, which the
    panel's Render Animation renders too. ``sources`` says where each came from.
    """
    settings = scene.video_sprites
    sources = {"engine": "--engine" if engine else "Render panel",
               "samples": "--samples" if samples is not None else "Render panel",
               "frames": "--frames" if frames is not None else "scene Start-End"}
    engine_id = engine.upper() if engine else str(settings.render_engine)
    samples = int(samples) if samples is not None else int(settings.render_samples)
    first, last = frames if frames is not None else (int(scene.frame_start), int(scene.frame_end))
    return engine_id, samples, (first, last), sources


class _Registered:
    """Register the add-on from this package for the run when nothing registered it yet.

    Under Blender with the extension enabled it is registered already (possibly
    as another package, ``bl_ext...``); the scene's properties are read by name,
    so either registration serves.
    """

    def __enter__(self):
        import bpy

        self.mine = not hasattr(bpy.types.Scene, "video_sprites")
        if self.mine:
            from ... import registration

            registration.register()
        return self

    def __exit__(self, *exc):
        if self.mine:
            from ... import registration

            registration.unregister()
        return False


class _SigintRaises:
    """Ctrl-C raises KeyboardInterrupt in Python code for the run (Blender's own handler does not)."""

    def __enter__(self):
        self.previous = None
        if threading.current_thread() is threading.main_thread():
            try:
                self.previous = signal.signal(signal.SIGINT, signal.default_int_handler)
            except (ValueError, OSError):
                self.previous = None
        return self

    def __exit__(self, *exc):
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
        return False


def _save(path):
    """Write the open scene to a copy beside ``path``, then rename it over ``path``."""
    import bpy

    folder, base = os.path.split(path)
    fd, tmp = make_temp(folder, f".{base[:-6]}.animate-", ".blend")
    os.close(fd)
    os.unlink(tmp)  # Blender writes it itself (through its own temporary name)
    try:
        # copy=True: the session keeps the real file name; the same folder keeps '//' paths valid.
        result = bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, relative_remap=True, check_existing=False)
        if result != {"FINISHED"} or not os.path.isfile(tmp):
            _fail(f"{path}: saving the solved scene failed ({result})", path)
        os.replace(tmp, path)
    except RuntimeError as err:
        _fail(f"{path}: saving the solved scene failed: {str(err).strip()}", path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def animate(blend=None, render=None, frames=None, seed=None, time_limit=None, samples=None, engine=None,
            quiet=False, stream=None, solve=None):
    """Solve, bake, save and optionally render a scene; see the module docstring.

    Parameters
    ----------
    blend : str, optional
        The .blend; default the file Blender has open.
    render : str, optional
        Output folder; nothing is rendered without it.
    frames : (int, int), optional
        First and last frame to render (inclusive); default the scene's Start to End.
    seed : int, optional
    time_limit : float, optional
        Override the scene's Seed and Time Limit (they count as part of the
        spec: a different one makes the stored solution stale).
    samples : int, optional
    engine : {"cycles", "eevee"}, optional
        Default: the Render panel's Samples and Engine.
    quiet : bool
        No progress lines, only the stage lines.
    stream : file, optional
        Where the stage lines go (stdout).
    solve : bool, optional
        True: always solve; False: never (fail when the stored solution is not
        current); None: solve only when it is not.

    Returns
    -------
    AnimateReport

    Raises
    ------
    VideoSpritesError
        Bad input, before anything was written where it could be found first;
        with ``solve=False``, a stored solution that is not current (nothing is written).
    KeyboardInterrupt
        Ctrl-C; the .blend is as it was unless the render stage had begun.
    """
    try:
        import bpy
    except ImportError:
        _fail("animate needs Blender: run it with the bpy module (./dev cli animate ...) or as "
              "blender -b SCENE.blend -c video_sprites animate ...")

    if seed is not None and seed < 0:
        _fail(f"--seed must be non-negative, got {seed}")
    if time_limit is not None and not time_limit > 0:
        _fail(f"--time-limit must be positive, got {time_limit}")
    if samples is not None and samples < 1:
        _fail(f"--samples must be at least 1, got {samples}")
    if engine is not None and engine not in ("cycles", "eevee"):
        _fail(f"--engine must be cycles or eevee, got {engine!r}")
    if blend is None:
        if not bpy.data.filepath:
            _fail("no .blend given and none is open: animate SCENE.blend")
        blend = bpy.data.filepath
    blend = os.path.abspath(blend)
    _check_blend(blend)
    out = _check_output(render) if render is not None else None

    report = AnimateReport(blend=blend)
    log = _Log(report, quiet=quiet, stream=stream)
    try:
        with _Registered():
            _stages(blend, out, frames, seed, time_limit, samples, engine, log, report, solve)
    except KeyboardInterrupt as err:
        err.stage, err.saved = log.stage, report.saved
        raise
    return report


def _stages(blend, out, frames, seed, time_limit, samples, engine, log, report, solve=None):
    import bpy

    from ...scene import actors as actor_layer
    from ...scene import apply_solution
    from ...scene import bake as bake_layer
    from ...scene import render as render_layer
    from ...scene import solve as solve_layer

    log.begin("open", blend)
    if os.path.normcase(os.path.abspath(bpy.data.filepath or "")) != os.path.normcase(blend) \
            or bpy.data.is_dirty:
        scene = _open(blend)
    else:
        scene = bpy.context.scene  # blender -b SCENE.blend -c ...: opened just now by Blender
    objs = actor_layer.actor_objects(scene)
    if not objs:
        _fail(f"{blend}: scene {scene.name!r} has no sprite actor; add one (Add Sprite Actor) first", blend)
    if out is not None and scene.camera is None:
        _fail(f"{blend}: scene {scene.name!r} has no camera to render through; add one or set the scene "
              "camera", blend)
    # The Bake button's folder rule, checked now rather than after the solve.
    bake_root = bake_layer.bake_root(scene)
    log.end(f"scene {scene.name!r}: {len(objs)} actor(s), frames {scene.frame_start}-{scene.frame_end}, "
            f"{scene.render.fps / scene.render.fps_base:g} fps")

    if out is not None:
        # Checked now rather than after the solve: an engine or sample count the render would refuse.
        engine_id, _, _, _ = _render_settings(scene, engine, samples, frames)
        render_layer.engine_id(engine_id)

    log.begin("solve", f"{len(objs)} actor(s)")
    # The Solve button's path (scene.solve), headless: every actor, no live preview.
    plan = solve_layer.plan_solve(scene, bpy.context.evaluated_depsgraph_get(), seed=seed, time_limit=time_limit)
    for warning in plan.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    try:
        stale = solve_layer.stale_reason(apply_solution.stored_spec_parts(scene), plan.parts, plan.sources,
                                         [scene.objects[n] for n in plan.objects if n in scene.objects])
        stored = apply_solution.stored_solution(scene) if stale is None else None
    except VideoSpritesError as err:  # a stored solution edited by hand: not current
        stale, stored = str(err), None
    if stale is None and stored is None:
        stale = "no stored solution"
    if solve is False and stale is not None:
        _fail(f"{blend}: --no-solve, but the stored solution is not current ({stale}): run animate without "
              "--no-solve, or Solve in the sidebar and save", blend)
    if solve is True or stale is not None:
        report.why_solved = "--solve" if solve is True else stale
        log.stream.write(f"[solve] solving: {report.why_solved}\n")
        # The scene's settings in the panels' words, the time limit as this command's flag.
        solution = solve_layer.run_solve(plan, progress=log.progress(),
                                         words=lambda text: solve_layer.blender_words(text, flags=True))
        solve_layer.apply_solve(scene, plan, solution)
        report.solved = True
        unmet = f", unmet: {'; '.join(solution.unmet)}" if solution.unmet else ", every constraint met"
        log.end(f"total cost {solution.total_cost:.6g} after {solution.stats.get('iterations', 0)} iterations"
                f" (seed {solution.seed}){unmet}")
    else:
        solution = stored
        report.why_solved = "the stored solution is current"
        early = " (stopped early in the sidebar)" if scene.video_sprites.solve_stopped == "cancelled" else ""
        log.end(f"skipped: the stored solution is current for the scene{early} (total cost "
                f"{solution.total_cost:.6g}, seed {solution.seed}); --solve solves again")
    report.solution = solution

    log.begin("bake", f"image sequences into {bake_layer.scene_bake_folder(scene)} ({bake_root})")
    baked = not report.solved and bake_layer.bake_state(scene) is None
    if baked:
        log.end("skipped: baked and up to date")
    else:
        records = bake_layer.bake_scene(scene, progress=log.progress())
        log.end(f"{len(records)} actor(s), {sum(r.count for r in records)} images")

    log.begin("save", blend)
    if baked:
        log.end("skipped: nothing changed, the .blend is as it was")
    else:
        _save(blend)
        report.saved = True
        log.end("saved (solved and baked)")

    if out is not None:
        _render(scene, out, frames, samples, engine, log, report)


def _render(scene, out, frames, samples, engine, log, report):
    from ...core.pictures import contact_sheet
    from ...scene import render as render_layer

    engine_id, samples, (first, last), sources = _render_settings(scene, engine, samples, frames)
    render_layer.configure_render(scene, engine=engine_id, samples=samples,
                                  percentage=int(scene.render.resolution_percentage))
    report.render_settings = {"engine": engine_id, "samples": samples, "frames": (first, last), "from": sources}
    frame_list = list(range(first, last + 1))
    r = scene.render
    size = (r.resolution_x * r.resolution_percentage // 100, r.resolution_y * r.resolution_percentage // 100)
    os.makedirs(out, exist_ok=True)
    frames_dir = os.path.join(out, FRAMES_DIR)

    log.begin("render", f"{len(frame_list)} frame(s) {first}-{last} ({sources['frames']}), {size[0]}x{size[1]}, "
                        f"{_ENGINE_WORDS.get(engine_id, engine_id)} ({sources['engine']}) {samples} samples "
                        f"({sources['samples']}) -> {frames_dir}")
    pngs = render_layer.render_frames(scene, frames_dir, frames=frame_list, progress=log.progress())
    report.frames = list(pngs)
    log.end(f"{len(pngs)} frame(s), {log.elapsed() / max(len(pngs), 1):.2f} s per frame")

    movie = os.path.join(out, MOVIE_NAME)
    log.begin("movie", movie)
    report.movie = render_layer.render_movie(scene, movie, pngs=pngs) or movie
    log.end(f"MP4 H.264, {len(frame_list)} frames at {scene.render.fps / scene.render.fps_base:g} fps")

    sheet = os.path.join(out, SHEET_NAME)
    log.begin("contact sheet", sheet)
    chosen = _sheet_frames(pngs)
    contact_sheet.write_contact_sheet(sheet, chosen)
    report.sheet = sheet
    log.end(f"{len(chosen)} of the {len(pngs)} frames, evenly spaced")


def _sheet_frames(pngs, most=SHEET_FRAMES):
    """At most ``most`` frames, evenly spaced, first and last included."""
    if len(pngs) <= most:
        return list(pngs)
    step = (len(pngs) - 1) / (most - 1)
    return [pngs[int(round(k * step))] for k in range(most)]


def run(args):
    """The command's handler (see :func:`cli.main`)."""
    started = time.perf_counter()
    try:
        with _SigintRaises():
            report = animate(args.blend, render=args.render, frames=args.frames, seed=args.seed,
                             time_limit=args.time_limit, samples=args.samples, engine=args.engine,
                             quiet=args.quiet, solve=args.solve)
    except (KeyboardInterrupt, Cancelled) as err:
        stage = getattr(err, "stage", None)
        where = f" in the {stage} stage" if stage else ""
        if getattr(err, "saved", False):
            sys.stderr.write(f"video_sprites animate: interrupted{where}; the .blend was saved solved and baked "
                             "before rendering; the render folder is as it was\n")
        else:
            sys.stderr.write(f"video_sprites animate: interrupted{where}; the .blend is as it was\n")
        return 130
    total = time.perf_counter() - started
    print(f"done in {total:.1f} s: {report.blend}")
    for path in (report.movie, report.sheet):
        if path:
            print(f"  {path}")
    return 0
