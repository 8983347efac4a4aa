"""The footage's calibrated camera as a Blender camera, so sprites stand in the plate's perspective.

A core :class:`~core.extraction.camera.Camera` (``CAMERA.json``) follows OpenCV: x right,
y down, z forward, world to camera ``x_c = R X + t``. A Blender camera looks
along its local -Z with +Y up, so its local axes are OpenCV's with Y and Z
flipped: ``matrix_world = [R^T diag(1, -1, -1) | C]`` with the centre
``C = -R^T t``.

Intrinsics: the sensor fit is AUTO (the larger image side spans
``sensor_width``), so the focal length is ``lens = f_x * sensor_width /
max(W, H)``; the principal point becomes the lens shift, in units of the
larger side. OpenCV puts pixel centres at integer coordinates, Blender at
half-integers, so OpenCV's ``c_x`` is Blender's ``c_x + 0.5``. Distortion and
an ``f_y`` unlike ``f_x`` are left out (Blender's camera is an ideal pinhole
with square pixels).
"""

import os

import bpy
import numpy as np
from mathutils import Matrix

from ..core.errors import VideoSpritesError
from ..core.extraction.camera import Camera, load_camera
from . import actors

__all__ = ["camera_from_file", "camera_matrix_world", "SENSOR_WIDTH"]

#: sensor width (mm) given to cameras made from a calibration; only the ratio to the lens matters
SENSOR_WIDTH = 36.0


def camera_matrix_world(camera):
    """Blender's ``matrix_world`` (4 x 4 nested lists) for a pinhole core Camera."""
    rot = camera.R.T @ np.diag([1.0, -1.0, -1.0])
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = camera.centre
    return m


def _core_camera(camera):
    if isinstance(camera, Camera):
        cam = camera
    elif isinstance(camera, (str, os.PathLike)):
        cam = load_camera(bpy.path.abspath(os.fspath(camera)))
    else:
        raise VideoSpritesError(f"camera_from_file: expected a camera JSON path or a core Camera, got {camera!r}")
    if cam.model != "pinhole":
        raise VideoSpritesError("the camera is a top-down map scale, not a calibrated camera; calibrate the "
                                "footage (CAMERA.json with K, R, t) or place a scene camera by hand")
    # Blender cameras are ideal pinholes with square pixels: distortion and an f_y unlike f_x are
    # left out (calibrated footage has both near zero and equal).
    if np.any(np.abs(cam.dist) > 1e-6) or abs(cam.K[1, 1] - cam.K[0, 0]) > 0.01 * abs(cam.K[0, 0]):
        print("Video Sprites: the camera's lens distortion and non-square pixels are ignored")
    return cam


def camera_from_file(scene, camera, name="Footage Camera"):
    """Make (or update) a Blender camera with ``camera``'s pose and lens, and make it the scene camera.

    Parameters
    ----------
    scene : bpy.types.Scene
    camera : str or core.extraction.camera.Camera
        A ``CAMERA.json`` path (``//`` relative allowed) or a core Camera (pinhole).
    name : str
        Name of the object (and its camera data); an existing camera object of
        that name is updated in place.

    Returns
    -------
    bpy.types.Object
        The camera object: the scene camera, linked into the scene's collection.
        The render resolution becomes the camera's image size (the resolution
        percentage is kept) and every actor's Locked Track targets it.

    Raises
    ------
    VideoSpritesError
        An unreadable or top-down camera; nothing changes then.
    """
    cam = _core_camera(camera)
    w, h = cam.image_size
    fx, fy = float(cam.K[0, 0]), float(cam.K[1, 1])
    cx, cy = float(cam.K[0, 2]), float(cam.K[1, 2])
    if not (fx > 0 and fy > 0 and w > 0 and h > 0):
        raise VideoSpritesError(f"the camera's focal lengths ({fx}, {fy}) or image size {w}x{h} are not positive")
    obj = bpy.data.objects.get(name)
    if obj is not None and obj.type != "CAMERA":
        raise VideoSpritesError(f"an object named {name!r} exists and is not a camera; rename it or pick "
                                "another name")
    if obj is None:
        obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
    if obj.name not in scene.collection.all_objects:
        scene.collection.objects.link(obj)
    data = obj.data
    data.type = "PERSP"
    data.sensor_fit = "AUTO"
    data.sensor_width = SENSOR_WIDTH
    side = max(w, h)
    data.lens = fx * SENSOR_WIDTH / side
    data.shift_x = (w / 2.0 - (cx + 0.5)) / side
    data.shift_y = ((cy + 0.5) - h / 2.0) / side
    data.clip_start = 0.01
    centre = cam.centre
    data.clip_end = max(100.0, 10.0 * float(np.linalg.norm(centre)))
    obj.matrix_world = Matrix(camera_matrix_world(cam).tolist())
    obj.rotation_mode = "XYZ"
    render = scene.render
    render.resolution_x, render.resolution_y = int(w), int(h)
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    scene.camera = obj
    for actor in actors.actor_objects(scene):
        actors.face_camera(actor, obj)
    return obj
