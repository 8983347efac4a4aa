"""Calibrating the footage's camera inside Blender (paper Section 2.1), the bpy side.

Two routes give a ground-calibrated core :class:`~core.extraction.camera.Camera`:

* **From markers on the plate.** Empties in the *Calibration Markers*
  collection, each with its floor coordinates (``Object.video_sprites_marker``,
  metres), are placed on the footage's picture as seen through the scene
  camera, a camera that shows the whole footage frame (the Footage Camera of
  an uncalibrated import does, with the footage as its background image). A
  marker's footage pixel is its projection through that camera
  (``world_to_camera_view``) scaled to the footage's size; core's
  :func:`~core.extraction.calibration.calibrate_marks` fits the camera.
* **From a Blender camera** the artist matched to the plate by eye (as fSpy
  users do): :func:`scene.camera.core_camera_from_blender`, Blender's
  ``z = 0`` the ground.

Either then extracts the library again with that camera
(:func:`plan_recalibration`, :func:`run_recalibration`): the same footage and
recorded options, into the same folder with overwrite, so the old library
stays until the new one is complete, and writes ``CAMERA.json`` into it
(atomically). Footage Camera then builds the calibrated camera from the
library.
"""

import os
from dataclasses import dataclass, field

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from ..core.errors import VideoSpritesError
from ..core.extraction.calibration import (calibrate_marks, check_sees_ground, describe_fit, marker_errors,
                                           recalibrated_options)
from ..core.extraction.camera import Camera
from ..core.extraction.extract import extract, library_paths
from ..core.io.library import BACKGROUND_PNG
from . import libraries
from .camera import camera_from_file, core_camera_from_blender

__all__ = ["MARKER_COLLECTION", "CAMERA_FILE", "CALIBRATION_VIEW", "calibration_view", "marker_objects", "add_marker",
           "add_rectangle", "footage_size", "marker_pixels", "calibrate_from_markers", "calibrate_from_camera", "Recalibration",
           "plan_recalibration", "run_recalibration", "finish_recalibration"]

MARKER_COLLECTION = "Calibration Markers"
#: the camera a calibration writes into the library folder (the manifest records it too)
CAMERA_FILE = "CAMERA.json"


def marker_objects(scene):
    """The calibration markers: the objects of the *Calibration Markers* collection in ``scene``.

    In the collection's order, as the sidebar lists them (its active row indexes this list).
    """
    coll = bpy.data.collections.get(MARKER_COLLECTION)
    if coll is None or coll not in scene.collection.children_recursive:
        return []
    return list(coll.objects)


def _marker_collection(scene):
    coll = bpy.data.collections.get(MARKER_COLLECTION)
    if coll is None:
        coll = bpy.data.collections.new(MARKER_COLLECTION)
    if coll not in scene.collection.children_recursive:
        scene.collection.children.link(coll)
    return coll


def _place(scene, k):
    """Where the ``k``-th new marker goes: on the floor, seen near the centre of the scene camera's frame.

    Spread on a small ring so new markers do not hide each other; without a
    camera, or where its view misses the floor, at the origin.
    """
    cam = scene.camera
    if cam is None:
        return Vector((0.1 * k, 0.0, 0.0))
    frame = cam.data.view_frame(scene=scene)
    a = 2.0 * np.pi * k / 6.0
    r = 0.25 if k else 0.0
    mid = sum(frame, Vector()) / 4.0  # the frame's centre, camera coordinates
    half_x = max(abs(v.x - mid.x) for v in frame)
    half_y = max(abs(v.y - mid.y) for v in frame)
    local = Vector((mid.x + r * half_x * np.cos(a), mid.y + r * half_y * np.sin(a), mid.z))
    m = cam.matrix_world
    if cam.data.type == "ORTHO":
        origin, direction = m @ local.xy.to_3d(), m.to_3x3() @ Vector((0.0, 0.0, -1.0))
    else:
        origin, direction = m.translation, m.to_3x3() @ local
    if direction.z < -1e-6:
        s = -origin.z / direction.z
        return origin + s * direction
    return origin + direction.normalized() * 3.0


def _show_footage(scene):
    """Show the footage's background picture behind the scene camera's view, where it shows none yet."""
    cam = scene.camera
    if cam is None or cam.data.background_images:
        return
    try:
        lib = libraries.footage_library(scene)
    except VideoSpritesError:
        return
    path = os.path.join(lib.path, BACKGROUND_PNG)
    if not os.path.isfile(path):
        return
    bg = cam.data.background_images.new()
    bg.image = bpy.data.images.load(path, check_existing=True)
    bg.frame_method = "FIT"
    cam.data.show_background_images = True


#: the camera made for placing markers when the scene has none: straight down, the footage's frame
CALIBRATION_VIEW = "Calibration View"
_VIEW_MPP = 0.01  # metres per footage pixel of that view (any scale shows the frame; 1 cm reads well)


def calibration_view(scene):
    """The scene camera, or (without one) a *Calibration View* camera that shows the footage's frame.

    The view is orthographic, straight down (:func:`scene.camera.camera_from_file` of a top-down
    camera of the footage's size): a marker's pixel is where it sits on that frame. Returns None when
    there is no library to take the footage's size from.
    """
    if scene.camera is not None:
        return scene.camera
    try:
        size = footage_size(libraries.footage_library(scene))
    except VideoSpritesError:
        return None
    return camera_from_file(scene, Camera(size, metres_per_pixel=_VIEW_MPP, model="topdown"), name=CALIBRATION_VIEW)


def add_marker(scene, floor_xy=(0.0, 0.0), name="Marker", location=None):
    """A calibration marker: an empty in *Calibration Markers* carrying its floor coordinates.

    Parameters
    ----------
    scene : bpy.types.Scene
    floor_xy : (float, float)
        Where the marked point is on the real floor, metres.
    name : str
    location : (float, float, float), optional
        Where the empty goes; default: on the floor near the centre of the
        scene camera's view (move it onto the picture's point in camera view).
        Without a scene camera, a *Calibration View* is made first
        (:func:`calibration_view`).

    Returns
    -------
    bpy.types.Object
    """
    calibration_view(scene)
    coll = _marker_collection(scene)
    k = len(coll.objects)
    obj = bpy.data.objects.new(name, None)
    obj.empty_display_type = "SPHERE"
    obj.empty_display_size = 0.03
    obj.show_name = True
    obj.location = location if location is not None else _place(scene, k)
    obj.video_sprites_marker.floor_x, obj.video_sprites_marker.floor_y = (float(v) for v in floor_xy)
    coll.objects.link(obj)
    _show_footage(scene)
    return obj


def add_rectangle(scene, width, depth, name="Corner"):
    """Four markers at the corners of a known floor rectangle ``width`` x ``depth`` metres.

    Its corners' floor coordinates are ``(0, 0)``, ``(width, 0)``,
    ``(width, depth)`` and ``(0, depth)``: move each onto its corner of the
    picture.

    Raises
    ------
    VideoSpritesError
        A width or depth that is not positive, naming it; nothing is added then.
    """
    for label, value in (("Width", width), ("Depth", depth)):
        if not (value > 0 and np.isfinite(value)):
            raise VideoSpritesError(f"the rectangle's {label} is {value:g} m; give the real floor rectangle's "
                                    f"{label.lower()}, more than 0")
    corners = ((0.0, 0.0), (width, 0.0), (width, depth), (0.0, depth))
    k0 = len(marker_objects(scene))
    return [add_marker(scene, xy, name=f"{name} {i + 1}", location=_place(scene, k0 + i))
            for i, xy in enumerate(corners)]


def footage_size(lib):
    """The footage's ``(width, height)`` as the library recorded it."""
    size = (lib.manifest.get("source") or {}).get("size") or (lib.camera or {}).get("image_size")
    if not size:
        raise VideoSpritesError(f"library {os.path.basename(lib.path)} records no footage size; import the "
                                "footage again")
    return int(size[0]), int(size[1])


def _check_frame(scene, cam, size):
    """The scene camera must frame the footage: same aspect, square pixels."""
    if cam is None:
        raise VideoSpritesError("the scene has no camera to place the markers through; Add Marker makes one "
                                "(Calibration View), or set the Footage Camera")
    w, h = size
    render = scene.render
    rx, ry = render.resolution_x, render.resolution_y
    if abs(render.pixel_aspect_x - render.pixel_aspect_y) > 1e-6 or abs((rx / ry) / (w / h) - 1.0) > 0.005:
        raise VideoSpritesError(f"the scene camera {cam.name!r} frames a {rx}x{ry} render, but the footage is "
                                f"{w}x{h}; set the Resolution to {w} x {h} (Output Properties > Format) so the "
                                "camera's frame is the footage's")


def marker_pixels(scene, markers, size, cam=None):
    """Footage pixels ``(N, 2)`` (OpenCV: pixel centres at integers) of ``markers`` seen through ``cam``.

    A marker behind the camera gets NaN (core names it). ``cam`` defaults to
    the scene camera, whose render frame must have the footage's aspect.
    """
    cam = scene.camera if cam is None else cam
    _check_frame(scene, cam, size)
    w, h = size
    uv = np.full((len(markers), 2), np.nan)
    for k, obj in enumerate(markers):
        q = world_to_camera_view(scene, cam, obj.matrix_world.translation)
        if q.z > 0:
            # Blender: x right from the left edge, y up from the bottom, in [0, 1] over the frame
            uv[k] = (q.x * w - 0.5, (1.0 - q.y) * h - 0.5)
    return uv


def _marks(scene, size):
    markers = marker_objects(scene)
    names = [m.name for m in markers]
    ground = np.array([(m.video_sprites_marker.floor_x, m.video_sprites_marker.floor_y) for m in markers],
                      float).reshape(-1, 2)
    return names, ground, marker_pixels(scene, markers, size)


def calibrate_from_markers(scene, size):
    """``(Camera, errors, summary)`` fitted to the scene's calibration markers, for footage of ``size``.

    Raises
    ------
    VideoSpritesError
        Fewer than four markers, markers off the footage frame or behind the
        camera, floor coordinates on one line, or markers that fit no camera,
        naming the marker.
    """
    names, ground, uv = _marks(scene, size)
    return calibrate_marks(uv, ground, size, names=names, what="marker")


def calibrate_from_camera(scene, obj, size):
    """``(Camera, errors, summary)`` of the Blender camera ``obj`` matched to the footage by eye.

    ``errors`` and ``summary`` measure it against the calibration markers when
    there are any (empty and a note otherwise).

    Raises
    ------
    VideoSpritesError
        Not a perspective camera, the render's aspect not the footage's, or a
        camera that does not look down at the floor.
    """
    cam = core_camera_from_blender(scene, obj, size)
    check_sees_ground(cam, f"camera {obj.name!r}")
    markers = marker_objects(scene)
    if not markers:
        return cam, np.zeros(0), "no calibration markers to check it against"
    names, ground, _ = _marks(scene, size)
    # the markers' pixels through the matched camera itself: where the artist sees them on the plate
    uv = marker_pixels(scene, markers, size, cam=obj)
    ok = np.all(np.isfinite(uv), axis=1)
    if not ok.any():
        return cam, np.zeros(0), "the calibration markers are all behind it"
    errors = marker_errors(cam, ground[ok], uv[ok])
    return cam, errors, describe_fit(errors, [n for n, keep in zip(names, ok) if keep])


@dataclass
class Recalibration:
    """Plain data for extracting a library again with a calibrated camera (see :func:`run_recalibration`)."""

    camera: Camera
    footage: str
    dest: str
    options: object
    libraries: list  # absolute folders replaced (one per subject)
    summary: str
    route: str
    rows: list = field(default_factory=list)  # the scene's library row names, for the report


def _base_dest(path, subjects):
    """The ``dest`` that :func:`~core.extraction.extract.library_paths` turns into ``path``."""
    if subjects == 1:
        return path
    stem, _, k = path.rpartition("_")
    if not (k.isdigit() and os.path.normpath(library_paths(stem, subjects)[int(k) - 1]) == path):
        raise VideoSpritesError(f"library {os.path.basename(path)} was one of {subjects} subjects, but its folder "
                                "name no longer ends in its number; import the footage again with the camera")
    return stem


def plan_recalibration(scene, camera, summary, route):
    """What to extract again for the scene's active library with ``camera``; checks everything first.

    Raises
    ------
    VideoSpritesError
        No active library, its footage gone, or a camera for another picture
        size; nothing is written then.
    """
    item, path = libraries.active_library(_Context(scene))
    lib = libraries.open_library(path)
    source = lib.manifest.get("source") or {}
    footage = source.get("path")
    if not footage or not os.path.exists(footage):
        raise VideoSpritesError(f"library {item.name!r}: its footage {footage or '(not recorded)'} is gone, so it "
                                "cannot be extracted again; put the clip back there or import it again with the "
                                "camera", path=path)
    if tuple(camera.image_size) != footage_size(lib):
        w, h = footage_size(lib)
        raise VideoSpritesError(f"the calibrated camera is for {camera.image_size[0]}x{camera.image_size[1]} "
                                f"pictures but library {item.name!r}'s footage is {w}x{h}")
    if ((lib.manifest.get("camera_model") or {}).get("registered") or {}).get("frames"):
        raise VideoSpritesError(f"library {item.name!r} was filmed by a moving camera (its frames were registered "
                                "to the background); a calibrated camera stands fixed over the floor, so this "
                                "footage cannot be calibrated; keep it uncalibrated", path=path)
    params = lib.manifest.get("params") or {}
    options = recalibrated_options(params)
    dest = _base_dest(os.path.normpath(path), options.subjects)
    folders = [os.path.normpath(p) for p in library_paths(dest, options.subjects)]
    rows = [r.name for r in scene.video_sprites.libraries if libraries.library_abspath(r) in folders]
    return Recalibration(camera, footage, dest, options, folders, summary, route, rows)


class _Context:
    """Just enough of a context for :func:`libraries.active_library` from a scene."""

    def __init__(self, scene):
        self.scene = scene


def run_recalibration(plan, progress=None, cancel=None):
    """Extract the library again with the plan's camera and write its ``CAMERA.json``; no bpy (a worker thread).

    The extraction replaces the old library only once the new one is
    complete (``overwrite``), so a failure or a cancel leaves it as it was.

    Returns
    -------
    core.extraction.options.ExtractResult
    """
    result = extract(plan.footage, plan.dest, camera=plan.camera, options=plan.options, overwrite=True,
                     progress=progress, cancel=cancel)
    for path in result.libraries:
        plan.camera.save(os.path.join(path, CAMERA_FILE))
    return result


def finish_recalibration(scene, plan, result):
    """Update the scene's library rows and the calibration report; returns the message to report."""
    settings = scene.video_sprites
    active = settings.active_library
    counts = [kept * result.copies for kept in result.kept]
    for path, count in zip(result.libraries, counts):
        libraries.add_library(scene, path, count=count)
    settings.active_library = active
    settings.calibration_report = f"{plan.route}: {plan.summary}"
    cam = plan.camera
    return (f"calibrated {', '.join(plan.rows) or os.path.basename(plan.dest)} {plan.route}: {plan.summary}; "
            f"focal {cam.K[0, 0]:.1f} px, height {cam.centre[2]:.3f} m; extracted again with the camera "
            f"({sum(counts)} sprites); press Footage Camera to use it, and Find Transitions again")
