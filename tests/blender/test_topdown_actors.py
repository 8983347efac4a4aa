"""Actors that face the camera the footage had, and a Footage Camera for every camera model.

A top-down library's actor lies flat on the ground, its picture fixed to the ground the way the
footage saw it; the Footage Camera of top-down footage is an orthographic camera straight down
that lines the plate up with the footage's ground coordinates. A synthetic top-down library (a
red body centred on the ground point, a green mark on its image right, a blue one on its image
top left, a contact shadow around it) is put at a known ground point, baked and rendered with
Cycles: the body's centroid must land where core's topdown camera projects the ground point, the
marks must show the heading (not mirrored, not turned), and an upright card under that camera,
seen edge-on, must count as not on show. A side-view library's actor, under the side view's
Footage Camera, must stand with its feet on the floor row.
"""

import importlib
import os

import cv2
import numpy as np
import pytest

import bpy

pytestmark = pytest.mark.slow

FPS = 30
SIZE = (320, 240)
PLATE_RGB = (128, 128, 128)
SAMPLES = 4
RED, GREEN, BLUE = (220, 40, 40), (40, 220, 40), (40, 40, 220)

# top-down: a 0.4 m square raster, its ground point (the subject's centroid) at its centre
TOP_RASTER = {"width": 40, "height": 40, "metres_per_pixel": 0.01, "ground_row": 20}
TOP_CAMERA = {"format": "video-sprites-camera", "version": 1, "model": "topdown", "image_size": list(SIZE),
              "metres_per_pixel": 0.005}
TOP_GROUND = (0.23, -0.17)
BODY = (slice(12, 28), slice(12, 28))  # rows, columns: centred on (20, 20)
RIGHT_MARK = (slice(17, 23), slice(28, 34))  # on the image right: world +x
TOP_MARK = (slice(6, 10), slice(12, 18))  # on the image top left: world +y, -x
SHADOW = (slice(6, 34), slice(6, 34))

# side view: the floor is row 200 of the footage
SIDE_RASTER = {"width": 24, "height": 32, "metres_per_pixel": 0.01, "ground_row": 26}
SIDE_CAMERA = {"format": "video-sprites-camera", "version": 1, "model": "side", "image_size": list(SIZE),
               "metres_per_pixel": 0.005, "origin": [160.0, 200.0]}
SIDE_GROUND = (0.1, 0.0)


def _mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


def _centre(raster_slices):
    """Continuous raster centre ``(col, row)`` of a ``(rows, cols)`` block."""
    rows, cols = raster_slices
    return np.array([(cols.start + cols.stop) / 2.0, (rows.start + rows.stop) / 2.0])


def _write_library(addon, dest, raster, camera, paint, n=3):
    LibraryWriter = _mod(addon, "core.io.library_writer").LibraryWriter
    h, w = raster["height"], raster["width"]
    with LibraryWriter(dest, raster, FPS, {"path": "test"}, {"test": "topdown_actors"}, camera=camera) as wr:
        for i in range(n):
            rgba, shadow = paint(h, w)
            wr.add(rgba, shadow, (0.0, 0.0), (0.16, 0.16), i)
        wr.finish(background=np.full((SIZE[1], SIZE[0], 3), PLATE_RGB[::-1], np.uint8))
    return dest


def _paint_top(h, w):
    rgba = np.zeros((h, w, 4), np.uint8)
    for block, colour in ((BODY, RED), (RIGHT_MARK, GREEN), (TOP_MARK, BLUE)):
        rgba[block + (slice(0, 3),)] = colour
        rgba[block + (3,)] = 255
    shadow = np.zeros((h, w), np.uint8)
    shadow[SHADOW] = 150
    return rgba, shadow


def _paint_side(h, w):
    rgba = np.zeros((h, w, 4), np.uint8)
    rgba[4:26, 6:18, :3] = RED
    rgba[4:26, 6:18, 3] = 255
    shadow = np.zeros((h, w), np.uint8)
    shadow[24:30, 3:21] = 150
    return rgba, shadow


def _pixels(path):
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, path
    return cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)


def _mask(img, colour, tol=60):
    return np.all(np.abs(img[..., :3].astype(int) - colour) < tol, axis=2)


def _centroid(mask):
    ys, xs = np.nonzero(mask)
    assert xs.size, "colour not found"
    return np.array([xs.mean(), ys.mean()])


def _scene_with(addon, tmp_path, name, raster, camera, paint):
    """A scene with the library listed and active, a plate, and the library's Footage Camera."""
    lib_path = _write_library(addon, str(tmp_path / f"{name}.sprites"), raster, camera, paint)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    scene.frame_start, scene.frame_end = 1, 2
    item = _mod(addon, "scene.libraries").add_library(scene, lib_path)
    scene.video_sprites.active_library = list(scene.video_sprites.libraries).index(item)
    assert bpy.ops.video_sprites.camera_from_file(from_library=True) == {"FINISHED"}
    plate_png = str(tmp_path / "plate.png")
    cv2.imwrite(plate_png, np.full((SIZE[1], SIZE[0], 3), PLATE_RGB[::-1], np.uint8))
    assert _mod(addon, "scene.plate").set_plate(scene, plate_png) == []
    return scene, item, lib_path


def _stand_and_bake(addon, tmp_path, scene, item, lib_path, name, ground):
    """An actor of ``item`` standing on ``ground`` for frames 1-2 (sprite 0), solved, baked."""
    obj = _mod(addon, "scene.actors").create_actor(bpy.context, item, name=name, location=(*ground, 0.0))
    steps = [{"frame": f, "sprite": 0, "position": list(ground), "velocity": [0.0, 0.0], "mirrored": False}
             for f in (1, 2)]
    sol = _mod(addon, "core.io.solution_file").Solution.from_dict(
        {"format": "video-sprites-solution", "version": 1, "fps": float(FPS), "total_cost": 0.0,
         "actors": [{"name": obj.name, "library": lib_path, "library_index": 0, "first_frame": 1,
                     "length": 2, "frames": steps}]})
    apply = _mod(addon, "scene.apply_solution")
    apply.apply_tracks(scene, sol.actors)
    apply.store_solution(scene, sol)
    records = _mod(addon, "scene.bake").bake_scene(scene, folder=str(tmp_path / "baked"))
    assert len(records) == 1
    _mod(addon, "scene.render").configure_render(scene, "CYCLES", samples=SAMPLES, percentage=100)
    return obj


def _camera_projects_like(addon, scene, cam_obj, core_cam, pts):
    """Blender's camera puts world points where the core camera does, to a hundredth of a pixel."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    for p, (u, v) in zip(pts, core_cam.project(np.asarray(pts, float))):
        q = world_to_camera_view(scene, cam_obj, Vector(p))
        # Blender: x right from the left edge, y up from the bottom, in [0, 1]; pixel centres at half-integers
        got = (q.x * SIZE[0] - 0.5, (1.0 - q.y) * SIZE[1] - 0.5)
        assert abs(got[0] - u) < 0.01 and abs(got[1] - v) < 0.01, (p, got, (u, v))


def test_topdown_footage_camera_is_orthographic_straight_down_and_matches_the_map(addon, tmp_path):
    Camera = _mod(addon, "core.extraction.camera").Camera
    cameras = _mod(addon, "scene.camera")
    scene = bpy.context.scene
    for origin in (None, (100.0, 70.0)):
        d = dict(TOP_CAMERA) if origin is None else dict(TOP_CAMERA, origin=list(origin))
        core_cam = Camera.from_json(d)
        obj = cameras.camera_from_file(scene, core_cam)
        assert scene.camera == obj and obj.data.type == "ORTHO"
        assert (scene.render.resolution_x, scene.render.resolution_y) == SIZE
        assert obj.data.ortho_scale == pytest.approx(SIZE[0] * 0.005)
        np.testing.assert_allclose(np.array(obj.matrix_world.to_3x3()), np.eye(3), atol=1e-6)
        assert cameras.camera_summary(obj) == "orthographic top-down, 1.6 m across"
        _camera_projects_like(addon, scene, obj, core_cam,
                              [(0, 0, 0), (0.5, -0.3, 0), (-0.7, 0.55, 0), TOP_GROUND + (0.0,)])
    # the picture's corners are the map's corners: the plate lines up with the ground coordinates
    core_cam = Camera.from_json(TOP_CAMERA)
    obj = cameras.camera_from_file(scene, core_cam)
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    corner = core_cam.pixel_to_ground(np.array([-0.5, -0.5]))  # the top-left pixel's outer corner
    q = world_to_camera_view(scene, obj, Vector((*corner, 0.0)))
    assert abs(q.x) < 1e-6 and abs(q.y - 1.0) < 1e-6


def test_side_footage_camera_is_level_and_puts_the_floor_on_its_row(addon, tmp_path):
    Camera = _mod(addon, "core.extraction.camera").Camera
    cameras = _mod(addon, "scene.camera")
    scene = bpy.context.scene
    core_cam = Camera.from_json(SIDE_CAMERA)
    obj = cameras.camera_from_file(scene, core_cam)
    assert obj.data.type == "ORTHO" and obj.data.ortho_scale == pytest.approx(1.6)
    assert cameras.camera_summary(obj) == "orthographic side view, 1.6 m across"
    # looking along +y, image up world +z
    m = np.array(obj.matrix_world.to_3x3())
    np.testing.assert_allclose(-m[:, 2], (0, 1, 0), atol=1e-6)
    np.testing.assert_allclose(m[:, 1], (0, 0, 1), atol=1e-6)
    # depth does not matter (core's side model has none): y = 0, 0.5 and -0.3 project alike
    _camera_projects_like(addon, scene, obj, core_cam,
                          [(0, 0, 0), (0.4, 0.5, 0), (-0.6, -0.3, 0.2), (0.1, 0.0, 0.45)])


def test_topdown_actor_lies_flat_at_its_ground_point_with_its_heading(addon, tmp_path):
    """The rendered body's centroid within 3 px of the core camera's projection of its ground point; the
    marks on its image right and top left land on world +x and +y; its shadow around it."""
    scene, item, lib_path = _scene_with(addon, tmp_path, "top", TOP_RASTER, TOP_CAMERA, _paint_top)
    actors = _mod(addon, "scene.actors")
    render = _mod(addon, "scene.render")
    errors = _mod(addon, "core.errors")
    core_cam = _mod(addon, "core.extraction.camera").Camera.from_json(TOP_CAMERA)
    obj = _stand_and_bake(addon, tmp_path, scene, item, lib_path, "bug", TOP_GROUND)
    # flat on the ground, facing up, no Locked Track
    assert actors.lies_flat(obj) and obj.constraints.get(actors.FACE_CAMERA) is None
    normal = obj.matrix_world.to_3x3() @ obj.data.polygons[0].normal
    np.testing.assert_allclose(tuple(normal), (0, 0, 1), atol=1e-6)
    # Face Camera keeps it flat
    assert bpy.ops.video_sprites.face_camera() == {"FINISHED"}
    assert obj.constraints.get(actors.FACE_CAMERA) is None

    render.check_ready(scene, [1])  # on show: no error
    (path,) = render.render_frames(scene, str(tmp_path / "render"), frames=[1])
    img = _pixels(path)
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    assert np.all(np.abs(img[2, 2, :3].astype(int) - PLATE_RGB) <= 2), img[2, 2]
    want = core_cam.project(np.array([*TOP_GROUND, 0.0]))
    scale = TOP_RASTER["metres_per_pixel"] / TOP_CAMERA["metres_per_pixel"]  # render px per raster px
    body = _centroid(_mask(img, RED))
    err = float(np.hypot(*(body - want)))
    print(f"\ntop-down: body centroid {body.round(2)}, ground point projects to {want.round(2)}: {err:.2f} px")
    assert err <= 3, (body, want)
    # the heading: each mark where the picture had it, relative to the body (not mirrored, not turned)
    for block, colour in ((RIGHT_MARK, GREEN), (TOP_MARK, BLUE)):
        offset = (_centre(block) - _centre(BODY)) * scale
        got = _centroid(_mask(img, colour)) - body
        assert np.hypot(*(got - offset)) <= 3, (colour, got, offset)
    # the contact shadow lies around it, on the ground: raster (8.5, 30.5) is shadow only
    u, v = np.round(want + (np.array([8.5, 30.5]) - 20) * scale).astype(int)
    assert np.all(img[v, u, :3] < PLATE_RGB[0] - 40), img[v, u]

    # an upright card under the overhead camera is seen edge-on: not on show
    obj.rotation_euler = (0.5 * np.pi, 0.0, 0.0)
    with pytest.raises(errors.VideoSpritesError, match="edge-on"):
        render.check_ready(scene, [1])
    obj.rotation_euler = (0.0, 0.0, 0.0)
    render.check_ready(scene, [1])


def test_upright_actor_under_a_topdown_camera_is_not_on_show(addon, tmp_path):
    """A side-view library's actor (upright, Locked Track) under the top-down Footage Camera is edge-on."""
    scene, item, _ = _scene_with(addon, tmp_path, "top", TOP_RASTER, TOP_CAMERA, _paint_top)
    actors = _mod(addon, "scene.actors")
    render = _mod(addon, "scene.render")
    errors = _mod(addon, "core.errors")
    side_path = _write_library(addon, str(tmp_path / "side.sprites"), SIDE_RASTER, SIDE_CAMERA, _paint_side)
    side_item = _mod(addon, "scene.libraries").add_library(scene, side_path)
    card = _stand_and_bake(addon, tmp_path, scene, side_item, side_path, "card", (0.1, 0.2))
    assert not actors.lies_flat(card) and card.constraints[actors.FACE_CAMERA].target == scene.camera
    with pytest.raises(errors.VideoSpritesError, match="edge-on"):
        render.check_ready(scene, [1])
    # switching the card to the top-down library lays it down and drops its Locked Track
    card.video_sprites_actor.library = item.name
    assert actors.lies_flat(card) and card.constraints.get(actors.FACE_CAMERA) is None
    assert len(card.data.vertices) == 4
    # and back: upright, facing the camera again
    card.video_sprites_actor.library = side_item.name
    assert not actors.lies_flat(card) and card.constraints[actors.FACE_CAMERA].target == scene.camera


def test_side_actor_stands_with_its_feet_on_the_floor_row(addon, tmp_path):
    scene, item, lib_path = _scene_with(addon, tmp_path, "side", SIDE_RASTER, SIDE_CAMERA, _paint_side)
    actors = _mod(addon, "scene.actors")
    render = _mod(addon, "scene.render")
    core_cam = _mod(addon, "core.extraction.camera").Camera.from_json(SIDE_CAMERA)
    obj = _stand_and_bake(addon, tmp_path, scene, item, lib_path, "walker", SIDE_GROUND)
    assert not actors.lies_flat(obj) and obj.constraints[actors.FACE_CAMERA].target == scene.camera
    (path,) = render.render_frames(scene, str(tmp_path / "render"), frames=[1])
    img = _pixels(path)
    body = _mask(img, RED)
    ys, xs = np.nonzero(body)
    assert ys.size, "the actor is not in the render"
    u, v = core_cam.project(np.array([*SIDE_GROUND, 0.0]))
    assert v == pytest.approx(SIDE_CAMERA["origin"][1])  # the ground point is on the floor row
    feet = ys.max() + 0.5  # the lowest opaque row's bottom edge
    print(f"\nside view: feet at row {feet:.2f}, floor row {v:.2f}: {abs(feet - v):.2f} px; "
          f"body centre column {xs.mean():.2f}, ground point {u:.2f}: {abs(xs.mean() - u):.2f} px")
    assert abs(feet - v) <= 3, (feet, v)
    assert abs(xs.mean() - u) <= 3, (xs.mean(), u)
    # full width, as the level footage camera saw it: 12 raster px at 2 render px each
    width = xs.max() - xs.min() + 1
    assert abs(width - 24) <= 2, width
    # and full height: 22 raster px
    assert abs(ys.max() - ys.min() + 1 - 44) <= 2
    assert os.path.isfile(path)
