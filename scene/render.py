"""Render a baked scene: render settings, PNG frames, an MP4.

Everything is checked before the first frame is rendered: the scene is baked
and its images exist (:func:`.bake.bake_state`), it has a camera, some actor
stands in that camera's view in some frame, and the output folder is
writable (an actor seen edge-on, an upright card under an overhead camera,
is not on show). Frames are rendered into a hidden folder beside the output and moved
into place only once all of them are done, so a failure or a cancel leaves
the output folder as it was; the movie is written under a temporary name and
renamed.

Colour: the sprites are emission, and the view transform is *Standard* (not
AgX or Filmic), so a sprite pixel renders at the colour the footage had.
Cycles: CPU, no denoiser (it smears the sprites' edges), a fixed seed, so the
same file renders the same pixels.
"""

import os
import shutil

import bpy

from ..core.errors import VideoSpritesError
from ..core.io.atomic import make_temp, probe_writable
from ..core.progress import check_cancel, report
from . import actors, plate
from .bake import bake_state

__all__ = ["configure_render", "engine_id", "check_ready", "iter_render", "render_frames", "render_movie", "frame_name"]

_IS_5 = bpy.app.version >= (5, 0, 0)


def engine_id(engine):
    """Blender's engine id for ``"CYCLES"`` or ``"EEVEE"`` (4.2 ``BLENDER_EEVEE_NEXT``, 5.0 ``BLENDER_EEVEE``)."""
    engine = str(engine).upper()
    if engine == "CYCLES":
        return "CYCLES"
    if engine != "EEVEE":
        raise VideoSpritesError(f"unknown render engine {engine!r}; choose CYCLES or EEVEE")
    items = [i.identifier for i in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items]
    for ident in items:
        if "EEVEE" in ident:
            return ident
    raise VideoSpritesError("this Blender has no EEVEE engine")  # pragma: no cover


def frame_name(frame):
    """File name of a rendered frame: ``0001.png`` for frame 1."""
    return f"{int(frame):04d}.png"


def configure_render(scene, engine="CYCLES", samples=16, percentage=100):
    """Set the scene's render settings for sprites over a plate.

    Parameters
    ----------
    scene : bpy.types.Scene
    engine : {"CYCLES", "EEVEE"}
    samples : int
        Samples per pixel (Cycles) or anti-aliasing samples (EEVEE).
    percentage : int
        Resolution percentage (the resolution itself is the camera's image size).
    """
    if not 1 <= int(samples) <= 65536:
        raise VideoSpritesError(f"samples must be at least 1 (got {samples})")
    if not 1 <= int(percentage) <= 1000:
        raise VideoSpritesError(f"the resolution percentage must be 1 to 1000 (got {percentage})")
    r = scene.render
    r.engine = engine_id(engine)
    if r.engine == "CYCLES":
        c = scene.cycles
        c.device = "CPU"
        c.samples = int(samples)
        c.use_denoising = False
        c.seed = 0
        c.use_animated_seed = False
        c.use_adaptive_sampling = False
    else:
        scene.eevee.taa_render_samples = int(samples)
    ground = bpy.data.objects.get(plate.GROUND_OBJECT)
    if ground is not None:
        # EEVEE ignores is_shadow_catcher and would draw the ground opaque grey over the plate.
        ground.hide_render = r.engine != "CYCLES"
    r.resolution_percentage = int(percentage)
    r.film_transparent = True
    r.use_compositing = True
    r.dither_intensity = 0.0
    plate.rebuild(scene)
    view = scene.view_settings
    view.view_transform = "Standard"
    view.look = "None"
    view.exposure = 0.0
    view.gamma = 1.0
    scene.display_settings.display_device = "sRGB"


def _frames(scene, frames):
    if frames is None:
        frames = range(scene.frame_start, scene.frame_end + 1)
    frames = [int(f) for f in frames]
    if not frames:
        raise VideoSpritesError("no frames to render")
    if len(set(frames)) != len(frames):
        raise VideoSpritesError("a frame is asked for twice")
    return frames


#: projected area (render pixels) below which a plane counts as seen edge-on, not shown
_MIN_SHOWN_AREA = 1.0


def _in_view(scene, cam, obj):
    """True when ``obj`` is on show: some face turns a visible area to the camera, some corner in its frame.

    A face is projected into the render (at its resolution); one of less than
    a pixel, such as an upright card under an overhead camera, seen edge-on,
    shows nothing. Objects without faces fall back to their bounding box.
    """
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    mw = obj.matrix_world
    r = scene.render
    scale = r.resolution_percentage / 100.0
    w, h = r.resolution_x * scale, r.resolution_y * scale

    def view(co):
        return world_to_camera_view(scene, cam, mw @ Vector(co))

    def inside(p):
        return p.z > 0 and 0.0 <= p.x <= 1.0 and 0.0 <= p.y <= 1.0

    mesh = obj.data if obj.type == "MESH" else None
    if mesh is None or not mesh.polygons:
        return any(inside(view(c)) for c in obj.bound_box)
    points = [view(v.co) for v in mesh.vertices]
    for poly in mesh.polygons:
        ps = [points[i] for i in poly.vertices]
        if not any(inside(p) for p in ps):
            continue
        area = 0.0
        for a, b in zip(ps, ps[1:] + ps[:1]):
            area += (a.x * w) * (b.y * h) - (b.x * w) * (a.y * h)
        if abs(area) / 2.0 >= _MIN_SHOWN_AREA:
            return True
    return False


def check_ready(scene, frames=None):
    """Raise VideoSpritesError unless ``scene`` can be rendered at ``frames``; returns the frames.

    Checks the bake, the camera, and that some actor is in the camera's view
    at some of the frames, turned to it (not edge-on); the scene's current
    frame is put back.
    """
    reason = bake_state(scene)
    if reason is not None:
        raise VideoSpritesError(f"cannot render: {reason}")
    cam = scene.camera
    if cam is None:
        raise VideoSpritesError("cannot render: the scene has no camera; add one or use Camera from File")
    frames = _frames(scene, frames)
    objs = actors.actor_objects(scene)
    keep = scene.frame_current
    seen = False
    try:
        for f in frames:
            scene.frame_set(f)
            if any(not o.hide_render and _in_view(scene, cam, o) for o in objs):
                seen = True
                break
    finally:
        scene.frame_set(keep)
    if not seen:
        raise VideoSpritesError(f"cannot render: the camera {cam.name!r} looks away from every actor in frames "
                                f"{frames[0]}-{frames[-1]} (or sees them edge-on); aim it at them or use "
                                "Camera from File")
    return frames


def _output_folder(out_dir):
    out = os.path.normpath(os.path.abspath(bpy.path.abspath(os.fspath(out_dir))))
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise VideoSpritesError(f"cannot render into {out}: folder {parent} does not exist", path=out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise VideoSpritesError(f"cannot render into {out}: it is a file", path=out)
    where = out if os.path.isdir(out) else parent
    try:
        probe_writable(where)
    except OSError as err:
        raise VideoSpritesError(f"cannot render into {out}: {where} is not writable ({err.strerror})",
                                path=out) from None
    return out


class _Settings:
    """Put back the render settings a render changes (output path, format, frame range)."""

    _IMAGE = ("file_format", "color_mode", "color_depth", "compression")

    def __init__(self, scene):
        self.scene = scene

    def __enter__(self):
        r = self.scene.render
        im = r.image_settings
        self.saved = {"filepath": r.filepath, "use_file_extension": r.use_file_extension,
                      "frame_start": self.scene.frame_start, "frame_end": self.scene.frame_end,
                      "frame_current": self.scene.frame_current,
                      "media_type": getattr(im, "media_type", None),
                      "image": {k: getattr(im, k) for k in self._IMAGE}}
        return self

    def __exit__(self, *exc):
        s, r = self.scene, self.scene.render
        im = r.image_settings
        if self.saved["media_type"] is not None:
            im.media_type = self.saved["media_type"]
        for k, v in self.saved["image"].items():
            try:
                setattr(im, k, v)
            except (TypeError, ValueError):  # an enum of the other media type
                pass
        r.filepath, r.use_file_extension = self.saved["filepath"], self.saved["use_file_extension"]
        s.frame_start, s.frame_end = self.saved["frame_start"], self.saved["frame_end"]
        s.frame_set(self.saved["frame_current"])
        return False


def _png(scene):
    im = scene.render.image_settings
    if _IS_5:
        im.media_type = "IMAGE"
    im.file_format = "PNG"
    im.color_mode = "RGBA"
    im.color_depth = "8"
    im.compression = 15


def _render_still(scene, path):
    scene.render.filepath = path
    scene.render.use_file_extension = False
    result = bpy.ops.render.render(write_still=True, scene=scene.name)
    if "FINISHED" not in result or not os.path.isfile(path):
        raise VideoSpritesError(f"rendering frame {scene.frame_current} failed (nothing was written)")


def iter_render(scene, out_dir, frames=None):
    """Render ``frames`` one at a time: a generator for modal operators.

    Yields ``(done, total, frame)`` after each frame; its return value (the
    ``StopIteration`` value) is the list of PNG paths. The frames go to a hidden
    folder and move into ``out_dir`` only when all are rendered; closing the
    generator early (Esc) removes them, so ``out_dir`` is as it was.
    Checks and errors as :func:`render_frames`.
    """
    frames = check_ready(scene, frames)
    out = _output_folder(out_dir)
    made = not os.path.isdir(out)
    if made:
        os.mkdir(out)
    try:
        tmp = make_temp(out, ".frames.", ".partial", directory=True)
    except OSError as err:
        if made:
            os.rmdir(out)
        raise VideoSpritesError(f"cannot render into {out}: {err.strerror}", path=out) from None
    paths = []
    try:
        with _Settings(scene):
            _png(scene)
            for k, f in enumerate(frames):
                scene.frame_set(f)
                _render_still(scene, os.path.join(tmp, frame_name(f)))
                yield k + 1, len(frames), f
        for f in frames:
            final = os.path.join(out, frame_name(f))
            os.replace(os.path.join(tmp, frame_name(f)), final)
            paths.append(final)
    except BaseException:  # GeneratorExit too: an early close leaves nothing behind
        shutil.rmtree(tmp, ignore_errors=True)
        if made and not os.listdir(out):
            os.rmdir(out)
        raise
    shutil.rmtree(tmp, ignore_errors=True)
    return paths


def render_frames(scene, out_dir, frames=None, progress=None, cancel=None):
    """Render ``frames`` (the scene's range by default) as ``out_dir/0001.png ...``.

    Parameters
    ----------
    scene : bpy.types.Scene
    out_dir : str
        Folder (``//`` relative allowed), made when missing; its parent must exist.
    frames : iterable of int, optional
    progress, cancel : callable, optional
        See :mod:`core.progress`; checked between frames.

    Returns
    -------
    list of str
        The PNG paths, in frame order.

    Raises
    ------
    VideoSpritesError
        See :func:`check_ready`, or an output folder that cannot be written.
        Nothing in ``out_dir`` changes then, nor when cancelled.
    """
    steps = iter_render(scene, out_dir, frames)
    try:
        while True:
            check_cancel(cancel)
            done, total, f = next(steps)
            report(progress, done / total, f"frame {f}")
    except StopIteration as end:
        paths = end.value
    finally:
        steps.close()
    report(progress, 1.0, f"rendered {len(paths)} frames")
    return paths


def _ffmpeg_settings(r):
    im = r.image_settings
    if _IS_5:
        im.media_type = "VIDEO"  # file_format 'FFMPEG' is not an IMAGE format on 5.0
    im.file_format = "FFMPEG"
    im.color_mode = "RGB"
    r.ffmpeg.format = "MPEG4"
    r.ffmpeg.codec = "H264"
    r.ffmpeg.constant_rate_factor = "HIGH"
    r.ffmpeg.ffmpeg_preset = "REALTIME"
    r.use_file_extension = True


def _encode_pngs(scene, pngs, tmp):
    """Encode rendered PNGs (one folder, in frame order) with a throw-away sequencer scene."""
    movie = bpy.data.scenes.new(".VS Movie")
    try:
        r, src = movie.render, scene.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = src.resolution_x, src.resolution_y, \
            src.resolution_percentage
        r.fps, r.fps_base = src.fps, src.fps_base
        movie.view_settings.view_transform = "Standard"  # the PNGs are display colours already
        edit = movie.sequence_editor_create()
        strips = getattr(edit, "strips", None)
        if strips is None:  # Blender 4.2: the strips are "sequences"
            strips = edit.sequences
        strip = strips.new_image("frames", pngs[0], 1, 1)
        for p in pngs[1:]:
            strip.elements.append(os.path.basename(p))
        movie.frame_start, movie.frame_end = 1, len(pngs)
        _ffmpeg_settings(r)
        r.filepath = os.path.join(tmp, "movie_")
        return bpy.ops.render.render(animation=True, scene=movie.name)
    finally:
        bpy.data.scenes.remove(movie)


def render_movie(scene, path, frames=None, pngs=None):
    """An MP4 (H.264) of ``frames`` (a consecutive range; the scene's by default) at ``path``.

    With ``pngs`` (frames already rendered, e.g. by :func:`render_frames`) they
    are encoded as they are, in seconds, instead of rendering every frame again.

    Returns
    -------
    str
        The movie's absolute path. An existing file there is replaced only once
        the new one is complete.
    """
    if pngs is None:
        frames = check_ready(scene, frames)
        if frames != list(range(frames[0], frames[0] + len(frames))):
            raise VideoSpritesError("a movie needs consecutive frames")
    else:
        pngs = [os.path.abspath(p) for p in pngs]
        if not pngs or len({os.path.dirname(p) for p in pngs}) != 1 or not all(map(os.path.isfile, pngs)):
            raise VideoSpritesError("a movie from rendered frames needs their PNGs, all in one folder")
    final = os.path.normpath(os.path.abspath(bpy.path.abspath(os.fspath(path))))
    folder = _output_folder(os.path.dirname(final))
    if not os.path.isdir(folder):
        os.mkdir(folder)
    if not bpy.app.ffmpeg.supported:  # pragma: no cover - the bpy wheels ship ffmpeg
        raise VideoSpritesError("this Blender was built without FFmpeg: render frames instead")
    tmp = make_temp(folder, ".movie.", ".partial", directory=True)
    try:
        if pngs is not None:
            result = _encode_pngs(scene, pngs, tmp)
        else:
            with _Settings(scene):
                _ffmpeg_settings(scene.render)
                scene.render.filepath = os.path.join(tmp, "movie_")
                scene.frame_start, scene.frame_end = frames[0], frames[-1]
                result = bpy.ops.render.render(animation=True, scene=scene.name)
        made = [n for n in os.listdir(tmp) if n.lower().endswith(".mp4")]
        if "FINISHED" not in result or len(made) != 1:
            raise VideoSpritesError(f"rendering the movie {final} failed (nothing was written)", path=final)
        os.replace(os.path.join(tmp, made[0]), final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final
