"""The footage's camera as a Blender camera, so sprites stand in the plate's perspective.

One camera per core camera model (:mod:`core.extraction.camera`); each maps
the ground to the render's pixels exactly as the core camera maps it to the
footage's, so the plate (the footage's own picture, at the render size) and the
sprites line up.

Calibrated (``pinhole``)
------------------------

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

Top-down (``topdown``)
----------------------

Core: pixel ``(u, v)`` (OpenCV, pixel centres at integers) is the ground point
``((u - u0) m, -(v - v0) m)``, ``m`` metres per pixel, ``(u0, v0)`` the origin.
Blender: an orthographic camera straight down (rotation 0: image right is
world +x, image up world +y), Ortho Scale ``W m`` across (sensor fit
horizontal), at :data:`TOPDOWN_HEIGHT` (or more, for a wide map) over the
ground point of the picture's centre: corner-based ``(W / 2, H / 2)``, which
is OpenCV's ``(W / 2 - 0.5, H / 2 - 0.5)``.

Oblique, uncalibrated (``oblique``)
-----------------------------------

Core: the picture of the floor at one scale, as for top-down (the feet's
pixel is the ground point), heights up the picture: world ``(x, y, z)`` maps
to ``((x / m) + u0, v0 - (y + z) / m)``. Blender: the top-down camera over
that map, and actors that lie flat in it with the picture's up along +y (see
:mod:`scene.actors`), so plate and actors line up in the Footage Camera; true
sizes need a calibrated camera.

Side view (``side``)
--------------------

Core: a level camera far enough away for one scale: world ``(x, y, z)`` maps
to ``u = x / m + u0``, ``v = -z / m + v0`` whatever ``y`` (no depth), so the
floor is the row ``v0`` and every ground point lies on ``y = 0``. Blender: an
orthographic level camera looking along +y (rotation 90 degrees about x: image
right world +x, image up world +z), Ortho Scale ``W m`` across, centred on the
picture's centre, ``(x, z) = ((W / 2 - 0.5 - u0) m, (v0 - H / 2 + 0.5) m)``,
and :data:`SIDE_DISTANCE` in front of the floor line (``y`` of minus that).
Orthographic, a distance changes nothing in the picture; a far one keeps the
actors' Locked Tracks (they turn to the camera's position) within a
thousandth of a degree of facing straight along +y for actors metres apart,
so they show at full width as the footage's level camera saw them.
"""

import os

import bpy
import numpy as np
from mathutils import Euler, Matrix

from ..core.errors import VideoSpritesError
from ..core.extraction.camera import Camera, load_camera
from . import actors

__all__ = ["camera_from_file", "camera_matrix_world", "core_camera_from_blender", "camera_summary", "SENSOR_WIDTH",
           "TOPDOWN_HEIGHT", "SIDE_DISTANCE"]

#: sensor width (mm) given to cameras made from a calibration; only the ratio to the lens matters
SENSOR_WIDTH = 36.0
#: metres above the ground of a top-down footage camera (orthographic: only the clipping cares)
TOPDOWN_HEIGHT = 10.0
#: metres in front of the floor line of a side-view footage camera (orthographic; see above)
SIDE_DISTANCE = 1000.0
#: the models whose footage camera looks straight down on the ground as a map of the picture
FLAT_MODELS = ("topdown", "oblique")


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
        return cam
    # Blender cameras are ideal pinholes with square pixels: distortion and an f_y unlike f_x are
    # left out (calibrated footage has both near zero and equal).
    if np.any(np.abs(cam.dist) > 1e-6) or abs(cam.K[1, 1] - cam.K[0, 0]) > 0.01 * abs(cam.K[0, 0]):
        print("Video Sprites: the camera's lens distortion and non-square pixels are ignored")
    return cam


def _ortho_pose(cam):
    """``(location, rotation_euler, ortho_scale)`` of the orthographic camera for an uncalibrated ``cam``."""
    w, h = cam.image_size
    m = cam.metres_per_pixel
    u0, v0 = (float(c) for c in cam.origin)
    x = (w / 2.0 - 0.5 - u0) * m
    across = w * m
    if cam.model in FLAT_MODELS:
        y = -(h / 2.0 - 0.5 - v0) * m  # cam.pixel_to_ground of the centre
        return (x, y, max(TOPDOWN_HEIGHT, across)), (0.0, 0.0, 0.0), across
    z = (v0 - h / 2.0 + 0.5) * m
    return (x, -SIDE_DISTANCE, z), (0.5 * np.pi, 0.0, 0.0), across


def camera_summary(obj):
    """A few words on a camera made here: "orthographic top-down, 0.64 m across", "perspective, 35 mm lens"."""
    data = obj.data
    kind = obj.get("video_sprites_model", "")
    if data.type == "ORTHO":
        view = {"topdown": "orthographic top-down", "side": "orthographic side view",
                "oblique": "orthographic over the picture (oblique, uncalibrated)"}.get(kind, "orthographic")
        return f"{view}, {data.ortho_scale:.3g} m across"
    return f"perspective, {data.lens:.3g} mm lens"


def camera_from_file(scene, camera, name="Footage Camera"):
    """Make (or update) a Blender camera that sees the ground as the footage did; make it the scene camera.

    Parameters
    ----------
    scene : bpy.types.Scene
    camera : str or core.extraction.camera.Camera
        A ``CAMERA.json`` path (``//`` relative allowed) or a core Camera, of
        any model: calibrated (a perspective camera with its pose and lens),
        top-down or side view (orthographic; see the module notes).
    name : str
        Name of the object (and its camera data); an existing camera object of
        that name is updated in place.

    Returns
    -------
    bpy.types.Object
        The camera object: the scene camera, linked into the scene's collection.
        The render resolution becomes the camera's image size (the resolution
        percentage is kept) and every upright actor's Locked Track targets it.
        Its custom property ``video_sprites_model`` names the core model
        (:func:`camera_summary` describes it).

    Raises
    ------
    VideoSpritesError
        An unreadable camera; nothing changes then.
    """
    cam = _core_camera(camera)
    w, h = cam.image_size
    if cam.model == "pinhole":
        fx, fy = float(cam.K[0, 0]), float(cam.K[1, 1])
        cx, cy = float(cam.K[0, 2]), float(cam.K[1, 2])
        if not (fx > 0 and fy > 0 and w > 0 and h > 0):
            raise VideoSpritesError(f"the camera's focal lengths ({fx}, {fy}) or image size {w}x{h} are not "
                                    "positive")
    elif not (w > 0 and h > 0):
        raise VideoSpritesError(f"the camera's image size {w}x{h} is not positive")
    obj = bpy.data.objects.get(name)
    if obj is not None and obj.type != "CAMERA":
        raise VideoSpritesError(f"an object named {name!r} exists and is not a camera; rename it or pick "
                                "another name")
    if obj is None:
        obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
    if obj.name not in scene.collection.all_objects:
        scene.collection.objects.link(obj)
    data = obj.data
    data.shift_x = data.shift_y = 0.0
    if cam.model == "pinhole":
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
    else:
        location, rotation, across = _ortho_pose(cam)
        data.type = "ORTHO"
        data.sensor_fit = "HORIZONTAL"  # Ortho Scale spans the width, whichever side is longer
        data.sensor_width = SENSOR_WIDTH
        data.ortho_scale = across
        distance = location[2] if cam.model in FLAT_MODELS else -location[1]
        data.clip_start = 0.01 if cam.model in FLAT_MODELS else 1.0
        data.clip_end = 2.0 * distance + 100.0
        obj.parent = None
        obj.rotation_mode = "XYZ"
        # matrix_world, not location and rotation: it holds at once, without a depsgraph update
        obj.matrix_world = Matrix.LocRotScale(location, Euler(rotation), None)
    obj["video_sprites_model"] = cam.model
    render = scene.render
    render.resolution_x, render.resolution_y = int(w), int(h)
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    scene.camera = obj
    for actor in actors.actor_objects(scene):
        actors.face_camera(actor, obj)
    return obj


def core_camera_from_blender(scene, obj, image_size):
    """The core pinhole Camera of a Blender camera matched to the footage: the inverse of :func:`camera_from_file`.

    Blender's ``z = 0`` is the ground. The intrinsics come from the lens, the
    sensor fit and size and the shift; the pose from ``matrix_world`` (its
    scale left out). The render's aspect must be the footage's, since the
    camera's frame is the render's.

    Parameters
    ----------
    scene : bpy.types.Scene
        Its render resolution and pixel aspect frame the camera.
    obj : bpy.types.Object
        A perspective camera.
    image_size : (int, int)
        The footage's width and height: the core camera's pixels.

    Returns
    -------
    core.extraction.camera.Camera

    Raises
    ------
    VideoSpritesError
        Not a camera, not perspective, square pixels or the aspect not matching
        the footage's, naming the camera and the values.
    """
    if obj is None or obj.type != "CAMERA":
        raise VideoSpritesError(f"{getattr(obj, 'name', 'nothing')!r} is not a camera; select the camera you "
                                "matched to the footage")
    data = obj.data
    if data.type != "PERSP":
        kind = {"ORTHO": "orthographic", "PANO": "panoramic"}.get(data.type, data.type.lower())
        raise VideoSpritesError(f"camera {obj.name!r} is {kind}, not perspective; a calibrated "
                                "camera is a perspective one (set its Type to Perspective)")
    w, h = int(image_size[0]), int(image_size[1])
    render = scene.render
    rx, ry = render.resolution_x, render.resolution_y
    if abs(render.pixel_aspect_x - render.pixel_aspect_y) > 1e-6:
        raise VideoSpritesError(f"the render's Pixel Aspect is {render.pixel_aspect_x:g}:{render.pixel_aspect_y:g}; "
                                "set it to 1:1 (Output Properties > Format)")
    if abs((rx / ry) / (w / h) - 1.0) > 0.005:
        raise VideoSpritesError(f"camera {obj.name!r} frames a {rx}x{ry} render (aspect {rx / ry:.3f}), but the "
                                f"footage is {w}x{h} (aspect {w / h:.3f}); set the Resolution to {w} x {h} "
                                "(Output Properties > Format) and match the camera to the plate again")
    fit = data.sensor_fit
    horizontal = fit == "HORIZONTAL" or (fit == "AUTO" and w >= h)
    sensor = data.sensor_height if fit == "VERTICAL" else data.sensor_width
    across = float(w if horizontal else h)  # the picture's side the sensor (and the shift) spans
    if not (data.lens > 0 and sensor > 0):
        raise VideoSpritesError(f"camera {obj.name!r}: its Focal Length ({data.lens:g} mm) and sensor size "
                                f"({sensor:g} mm) must be positive")
    f = data.lens / sensor * across
    # the inverse of camera_from_file's shift: Blender centres pixels at half-integers, OpenCV at integers
    cx = w / 2.0 - data.shift_x * across - 0.5
    cy = h / 2.0 + data.shift_y * across - 0.5
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    m = obj.matrix_world
    rot = np.array(m.to_quaternion().to_matrix())  # the rotation alone: an object scale would skew R
    centre = np.array(m.translation)
    R = np.diag([1.0, -1.0, -1.0]) @ rot.T
    return Camera((w, h), K=K, dist=np.zeros(5), R=R, t=-R @ centre)
