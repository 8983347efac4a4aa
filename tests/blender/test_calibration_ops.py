"""Calibrating the footage's camera inside Blender: from markers on the plate, or from a matched camera.

Synthetic oblique footage (synth's fixed elevated, tilted camera: exact ground truth) is imported
with defaults, so its library is uncalibrated. Then:

* four or more markers, placed on the plate where known ground points project through the true
  camera, give (Calibrate From Markers) a camera whose focal length and height are within 5% of the
  truth and which reprojects within 1 px; the library is extracted again with it (ground points in
  metres near the truth) and carries its CAMERA.json;
* a Blender camera matched to the synthetic camera the way an artist would (location, rotation,
  focal length) gives (Calibrate From Camera) the same;
* after calibration and Footage Camera, an actor rendered with Cycles stands within 3 px of the true
  ground point and shows at the footage subject's height within 5%;
* bad input is refused with one message naming the marker or value, and nothing is written; a
  cancelled re-calibration leaves the old library as it was.

The plate is seen through an orthographic camera straight down at 1 cm per pixel: its pixels are
known floor points, so a marker put on the floor point under a footage pixel sits on that pixel of
the plate, as an artist puts it by eye in camera view.
"""

import importlib
import json
import math
import os

import cv2
import numpy as np
import pytest

import bpy

pytestmark = pytest.mark.slow

SIZE = (240, 180)
FRAMES = 48
PLATE_MPP = 0.01  # metres per pixel of the top-down view the markers are placed in
GROUND_POINTS = [(-0.6, 0.2), (0.6, 0.2), (0.7, 1.6), (-0.7, 1.6), (0.0, 0.9), (0.3, 0.5)]


def _mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


@pytest.fixture
def clip(addon, tmp_path):
    """A short oblique synthetic clip on a tiled floor, with its truth and true mattes (0.2 s to make)."""
    synth = _mod(addon, "core.synth.clip")
    path = str(tmp_path / "oblique.mp4")
    synth.synthesize(path, frames=FRAMES, seed=1, size=SIZE, background="plate", masks=True)
    return path, synth.load_truth(str(tmp_path / "oblique.json")), np.load(str(tmp_path / "oblique.masks.npy"))


def _true_camera(addon, truth):
    return _mod(addon, "core.extraction.camera").Camera.from_json(truth["camera"])


def _imported(addon, clip, tmp_path):
    """The clip imported with defaults; returns the library folder (active on the scene)."""
    path, _, _ = clip
    assert bpy.ops.video_sprites.import_footage(filepath=path, library_dir=str(tmp_path / "libs")) == {"FINISHED"}
    item, folder = _mod(addon, "scene.libraries").active_library(bpy.context)
    return folder


def _plate_view(addon):
    """An orthographic camera straight down whose frame is the footage's picture at PLATE_MPP."""
    Camera = _mod(addon, "core.extraction.camera").Camera
    top = Camera(SIZE, metres_per_pixel=PLATE_MPP, model="topdown")
    _mod(addon, "scene.camera").camera_from_file(bpy.context.scene, top, name="Plate View")
    return top


def _mark(addon, true_cam, top, points=GROUND_POINTS, by_eye=0.3):
    """Markers with the floor coordinates ``points``, each on the plate where the true camera shows it.

    Put there by eye: off by a seeded ``by_eye`` px (standard deviation) in each direction.
    """
    calibration = _mod(addon, "scene.calibration")
    scene = bpy.context.scene
    rng = np.random.default_rng(7)
    out = []
    for k, g in enumerate(points):
        uv = true_cam.project(np.array([*g, 0.0])) + rng.normal(0.0, by_eye, 2)
        where = top.pixel_to_ground(uv)
        out.append(calibration.add_marker(scene, g, name=f"M{k + 1}", location=(*where, 0.0)))
    return out


def _library(addon, folder):
    return _mod(addon, "core.io.library").load_library(folder)


def _check_camera(addon, cam, true_cam, label):
    """Focal length and height within 5% of the truth; ground points reproject within 1 px."""
    f, f0 = cam.K[0, 0], true_cam.K[0, 0]
    z, z0 = cam.centre[2], true_cam.centre[2]
    g = np.array([(x, y, 0.0) for x in np.linspace(-0.8, 0.8, 5) for y in np.linspace(0.1, 1.8, 5)])
    err = np.hypot(*(cam.project(g) - true_cam.project(g)).T)
    print(f"\n{label}: focal {f:.2f} px (truth {f0:.2f}), height {z:.4f} m (truth {z0:.4f}), "
          f"ground points reproject within {err.max():.3f} px")
    assert abs(f / f0 - 1) < 0.05 and abs(z / z0 - 1) < 0.05
    assert err.max() < 1.0


def test_markers_on_the_plate_calibrate_the_camera_and_extract_again(addon, clip, tmp_path):
    _, truth, _ = clip
    folder = _imported(addon, clip, tmp_path)
    before = _library(addon, folder)
    assert before.camera["model"] != "pinhole"
    true_cam = _true_camera(addon, truth)
    top = _plate_view(addon)
    _mark(addon, true_cam, top)
    assert bpy.ops.video_sprites.calibrate_from_markers() == {"FINISHED"}
    lib = _library(addon, folder)
    Camera = _mod(addon, "core.extraction.camera").Camera
    cam = Camera.from_json(lib.camera)
    assert cam.model == "pinhole"
    _check_camera(addon, cam, true_cam, "from markers")
    # the library's own CAMERA.json, the same camera
    with open(os.path.join(folder, "CAMERA.json"), encoding="utf-8") as fh:
        assert json.load(fh) == cam.to_json()
    # extracted again with it and the recorded options: what core's extract gives with that camera
    direct = str(tmp_path / "direct.sprites")
    opts = _mod(addon, "core.extraction.calibration").recalibrated_options(before.manifest["params"])
    _mod(addon, "core.extraction.extract").extract(clip[0], direct, camera=cam, options=opts)
    ref = _library(addon, direct)
    assert len(lib) == len(ref) and lib.raster == ref.raster
    np.testing.assert_array_equal(np.asarray(lib.ground), np.asarray(ref.ground))
    assert not np.allclose(np.asarray(lib.ground[:len(before)]), np.asarray(before.ground[:len(lib)]))
    report = bpy.context.scene.video_sprites.calibration_report
    assert report.startswith("from markers: reprojects within") and "over 6 markers (worst: M" in report
    rms = float(report.split("within ")[1].split(" px")[0])
    assert rms < 1.0
    # calibrating a calibrated library again replaces its camera
    _mark(addon, true_cam, top, [(-0.3, 1.2), (0.4, 1.0)], by_eye=0.0)
    assert bpy.ops.video_sprites.calibrate_from_markers() == {"FINISHED"}
    again = Camera.from_json(_library(addon, folder).camera)
    _check_camera(addon, again, true_cam, "from 8 markers, again")
    assert "over 8 markers" in bpy.context.scene.video_sprites.calibration_report


def test_a_camera_matched_by_eye_calibrates_the_same(addon, clip, tmp_path):
    _, truth, _ = clip
    folder = _imported(addon, clip, tmp_path)
    true_cam = _true_camera(addon, truth)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    # as an artist types them: where the camera stands, where it points, its field of view
    synth_scene = _mod(addon, "core.synth.scene")
    data = bpy.data.cameras.new("Matched")
    obj = bpy.data.objects.new("Matched", data)
    scene.collection.objects.link(obj)
    data.sensor_fit, data.sensor_width = "AUTO", 36.0
    data.lens = 18.0 / math.tan(math.radians(synth_scene.HFOV_DEG) / 2)
    eye, target = np.array(synth_scene.EYE), np.array(synth_scene.TARGET)
    from mathutils import Vector

    obj.location = Vector(eye)
    obj.rotation_euler = Vector(target - eye).to_track_quat("-Z", "Y").to_euler()
    bpy.context.view_layer.objects.active = obj  # selected, as the artist leaves it
    assert bpy.ops.video_sprites.calibrate_from_camera() == {"FINISHED"}
    cam = _mod(addon, "core.extraction.camera").Camera.from_json(_library(addon, folder).camera)
    _check_camera(addon, cam, true_cam, "from a matched camera")
    assert os.path.isfile(os.path.join(folder, "CAMERA.json"))
    assert scene.video_sprites.calibration_report == "from camera Matched: no calibration markers to check it against"


def test_add_marker_and_rectangle_put_markers_on_the_footage_frame(addon, clip, tmp_path):
    folder = _imported(addon, clip, tmp_path)
    scene = bpy.context.scene
    calibration = _mod(addon, "scene.calibration")
    assert scene.camera is None
    assert bpy.ops.video_sprites.add_calibration_marker(floor_x=0.5, floor_y=1.25) == {"FINISHED"}
    # no scene camera: a view straight down that shows the footage's frame, at the footage's size
    assert scene.camera.name == calibration.CALIBRATION_VIEW and scene.camera.data.type == "ORTHO"
    assert (scene.render.resolution_x, scene.render.resolution_y) == SIZE
    assert bpy.ops.video_sprites.add_calibration_rectangle(width=2.0, depth=0.75) == {"FINISHED"}
    markers = calibration.marker_objects(scene)
    assert [m.users_collection[0].name for m in markers] == [calibration.MARKER_COLLECTION] * 5
    floor = [(m.video_sprites_marker.floor_x, m.video_sprites_marker.floor_y) for m in markers]
    assert floor == [(0.5, 1.25), (0.0, 0.0), (2.0, 0.0), (2.0, 0.75), (0.0, 0.75)]
    # each lands on the picture, apart from the others, for the artist to move onto its point
    uv = calibration.marker_pixels(scene, markers, SIZE)
    assert np.all((uv > 0) & (uv < np.array(SIZE) - 1)), uv
    assert min(np.hypot(*(uv[a] - uv[b])) for a in range(5) for b in range(a + 1, 5)) > 5
    # the footage behind the camera's view, to place them on
    bg = scene.camera.data.background_images
    assert scene.camera.data.show_background_images and len(bg) == 1
    assert os.path.samefile(bpy.path.abspath(bg[0].image.filepath), os.path.join(folder, "background.png"))
    scene.video_sprites.active_marker = 0
    assert bpy.ops.video_sprites.remove_calibration_marker() == {"FINISHED"}
    assert len(calibration.marker_objects(scene)) == 4


def test_blender_camera_roundtrip(addon):
    """core -> Blender (Footage Camera) -> core gives the camera back, off-centre and portrait too."""
    Camera = _mod(addon, "core.extraction.camera").Camera
    cameras = _mod(addon, "scene.camera")
    look_at = _mod(addon, "core.extraction.camera").look_at
    scene = bpy.context.scene
    R, t = look_at((0.4, -2.0, 1.7), (0.1, 0.9, 0.0))
    for size, cx, cy in (((320, 240), 150.3, 131.0), ((180, 320), 95.0, 150.5)):
        K = [[410.0, 0, cx], [0, 410.0, cy], [0, 0, 1]]
        cam = Camera(size, K=K, R=R, t=t)
        obj = cameras.camera_from_file(scene, cam, name="Roundtrip")
        back = cameras.core_camera_from_blender(scene, obj, size)
        np.testing.assert_allclose(back.K, cam.K, atol=1e-6)
        np.testing.assert_allclose(back.R, cam.R, atol=1e-6)
        np.testing.assert_allclose(back.t, cam.t, atol=1e-6)
        # a vertical sensor fit frames the same picture when its sensor height spans the height
        obj.data.sensor_fit, obj.data.sensor_height = "VERTICAL", 27.0
        obj.data.lens = 410.0 * 27.0 / size[1]
        obj.data.shift_x *= max(size) / size[1]
        obj.data.shift_y *= max(size) / size[1]
        np.testing.assert_allclose(cameras.core_camera_from_blender(scene, obj, size).K, cam.K, atol=1e-6)


def _card_library(addon, dest, camera):
    """A library of one red card standing on its ground point, CARD_H metres tall, seen by ``camera``."""
    LibraryWriter = _mod(addon, "core.io.library_writer").LibraryWriter
    h, w = CARD_RASTER["height"], CARD_RASTER["width"]
    rgba = np.zeros((h, w, 4), np.uint8)
    top = CARD_RASTER["ground_row"] - round(CARD_H / CARD_RASTER["metres_per_pixel"])
    rgba[top:CARD_RASTER["ground_row"], CARD_COLS, :3] = (220, 40, 40)  # RGB red
    rgba[top:CARD_RASTER["ground_row"], CARD_COLS, 3] = 255
    with LibraryWriter(dest, CARD_RASTER, 30.0, {"path": "test"}, {"test": "calibration"}, camera=camera) as wr:
        for i in range(3):
            wr.add(rgba, np.zeros((h, w), np.uint8), (0.0, 0.0), (0.12, CARD_H), i)
        wr.finish(background=np.full((SIZE[1], SIZE[0], 3), 128, np.uint8))
    return dest


CARD_RASTER = {"width": 40, "height": 110, "metres_per_pixel": 0.01, "ground_row": 105}
CARD_H = 1.0  # metres: rows 5 to 104 (a person's height in the picture: about 50 px, so 5% is 2.5 px)
CARD_COLS = slice(14, 26)
CARD_GROUND = (0.25, 0.9)


def test_calibrated_actor_stands_on_the_true_ground_point_at_the_true_height(addon, clip, tmp_path):
    """Calibrate From Markers, Footage Camera, then a card 0.3 m tall rendered at a ground point: its foot
    within 3 px of where the true camera shows that point, its height within 5% of the true camera's."""
    _, truth, _ = clip
    _imported(addon, clip, tmp_path)
    true_cam = _true_camera(addon, truth)
    _mark(addon, true_cam, _plate_view(addon))
    assert bpy.ops.video_sprites.calibrate_from_markers() == {"FINISHED"}
    assert bpy.ops.video_sprites.camera_from_file(from_library=True) == {"FINISHED"}
    scene = bpy.context.scene
    assert scene.camera.name == "Footage Camera" and scene.camera.data.type == "PERSP"
    libraries = _mod(addon, "scene.libraries")
    calibrated = libraries.footage_library(scene).camera
    card = _card_library(addon, str(tmp_path / "card.sprites"), calibrated)
    item = libraries.add_library(scene, card)
    scene.render.fps, scene.render.fps_base = 30, 1.0
    scene.frame_start, scene.frame_end = 1, 2
    obj = _mod(addon, "scene.actors").create_actor(bpy.context, item, name="card", location=(*CARD_GROUND, 0.0))
    steps = [{"frame": f, "sprite": 0, "position": list(CARD_GROUND), "velocity": [0.0, 0.0], "mirrored": False}
             for f in (1, 2)]
    sol = _mod(addon, "core.io.solution_file").Solution.from_dict(
        {"format": "video-sprites-solution", "version": 1, "fps": 30.0, "total_cost": 0.0,
         "actors": [{"name": obj.name, "library": card, "library_index": 0, "first_frame": 1,
                     "length": 2, "frames": steps}]})
    apply = _mod(addon, "scene.apply_solution")
    apply.apply_tracks(scene, sol.actors)
    apply.store_solution(scene, sol)
    _mod(addon, "scene.bake").bake_scene(scene, folder=str(tmp_path / "baked"))
    render = _mod(addon, "scene.render")
    render.configure_render(scene, "CYCLES", samples=4, percentage=100)
    (path,) = render.render_frames(scene, str(tmp_path / "render"), frames=[1])
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    red = (img[..., 2].astype(int) > 150) & (img[..., 0].astype(int) < 100) & (img[..., 1].astype(int) < 100)
    ys, xs = np.nonzero(red)
    assert xs.size > 100, "the card is not on show"
    # to a fraction of a pixel: the film is transparent, so the alpha down the card's middle column is
    # its coverage; OpenCV's pixel row r spans r - 0.5 to r + 0.5
    col = int(round(xs.mean()))
    alpha = img[:, col, 3].astype(float) / 255.0
    rows = np.nonzero(alpha > 0.02)[0]
    height = float(alpha.sum())
    foot = np.array([xs.mean(), rows.max() - 0.5 + alpha[rows.max()]])  # its bottom edge, under its centre
    want_foot, want_top = true_cam.project(np.array([[*CARD_GROUND, 0.0], [*CARD_GROUND, CARD_H]]))
    off = float(np.hypot(*(foot - want_foot)))
    want_h = float(want_foot[1] - want_top[1])
    print(f"\ncard: foot {foot.round(2)}, true ground point at {want_foot.round(2)}: {off:.2f} px; height "
          f"{height:.2f} px, true {want_h:.2f} px")
    assert off <= 3.0
    assert abs(height / want_h - 1) <= 0.05


# -- bad input: one message naming the marker or value, nothing written ---------------------------

def _snapshot(folder):
    return sorted((name, os.stat(os.path.join(folder, name)).st_mtime_ns) for name in os.listdir(folder))


def _refused(match, op, **kw):
    with pytest.raises(RuntimeError, match=match):
        op(**kw)


def test_bad_markers_and_cameras_are_refused_and_nothing_is_written(addon, clip, tmp_path):
    _, truth, _ = clip
    folder = _imported(addon, clip, tmp_path)
    before = _snapshot(folder)
    true_cam = _true_camera(addon, truth)
    top = _plate_view(addon)
    scene = bpy.context.scene
    calibration = _mod(addon, "scene.calibration")
    ops = bpy.ops.video_sprites

    # fewer than four
    markers = _mark(addon, true_cam, top, GROUND_POINTS[:3])
    _refused(r"at least 4 markers on the floor, 3 given \(M1, M2, M3\); add 1 more", ops.calibrate_from_markers)
    # four on one floor line
    for m in markers:
        bpy.data.objects.remove(m)
    line = [(-0.6, 0.5), (-0.2, 0.5), (0.2, 0.5), (0.6, 0.5)]
    markers = _mark(addon, true_cam, top, line)
    _refused(r"floor coordinates lie on one line \(M1, M2, M3, M4\)", ops.calibrate_from_markers)
    # one off the plate, named
    for m in markers:
        bpy.data.objects.remove(m)
    markers = _mark(addon, true_cam, top)
    markers[2].location.x += SIZE[0] * PLATE_MPP  # a picture's width to the right
    _refused(r"marker 'M3' is off the footage frame", ops.calibrate_from_markers)
    markers[2].location.x -= SIZE[0] * PLATE_MPP
    # two markers given one floor point
    markers[4].video_sprites_marker.floor_x, markers[4].video_sprites_marker.floor_y = GROUND_POINTS[0]
    _refused(r"markers 'M1' and 'M5' have the same floor coordinates", ops.calibrate_from_markers)
    markers[4].video_sprites_marker.floor_x, markers[4].video_sprites_marker.floor_y = GROUND_POINTS[4]
    # a typed floor coordinate that fits no camera: the worst marker named
    markers[1].video_sprites_marker.floor_x = 3.0
    _refused(r"do not fit one camera.*check 'M", ops.calibrate_from_markers)
    markers[1].video_sprites_marker.floor_x = GROUND_POINTS[1][0]
    # the scene camera's frame not the footage's aspect
    scene.render.resolution_x = SIZE[0] * 2
    _refused(r"frames a 480x180 render, but the footage is 240x180; set the Resolution to 240 x 180",
             ops.calibrate_from_markers)
    scene.render.resolution_x = SIZE[0]
    # a known rectangle of zero width
    _refused(r"rectangle's Width is 0 m", ops.add_calibration_rectangle, width=0.0, depth=1.0)
    assert len(calibration.marker_objects(scene)) == len(GROUND_POINTS)

    # a Blender camera that looks up, one at the horizon, one below the floor, an orthographic one
    data = bpy.data.cameras.new("Up")
    cam = bpy.data.objects.new("Up", data)
    scene.collection.objects.link(cam)
    bpy.context.view_layer.objects.active = cam
    cam.location = (0.0, -3.0, 1.5)
    cam.rotation_euler = (math.radians(100), 0.0, 0.0)  # 10 degrees above the horizon
    _refused(r"camera 'Up' does not see the ground: the centre of its view points 10.0 degrees above the horizon",
             ops.calibrate_from_camera, camera="Up")
    cam.rotation_euler = (math.radians(90), 0.0, 0.0)
    _refused(r"camera 'Up' does not see the ground: the centre of its view points level with the horizon",
             ops.calibrate_from_camera, camera="Up")
    cam.rotation_euler = (math.radians(60), 0.0, 0.0)
    cam.location.z = -0.5
    _refused(r"camera 'Up' is below the ground", ops.calibrate_from_camera, camera="Up")
    cam.location.z = 1.5
    data.type = "ORTHO"
    _refused(r"camera 'Up' is orthographic, not perspective", ops.calibrate_from_camera, camera="Up")
    data.type = "PERSP"
    # its frame not the footage's aspect
    scene.render.resolution_y = SIZE[1] * 2
    _refused(r"camera 'Up' frames a 240x360 render \(aspect 0.667\), but the footage is 240x180 \(aspect 1.333\)",
             ops.calibrate_from_camera, camera="Up")
    scene.render.resolution_y = SIZE[1]

    assert _snapshot(folder) == before
    assert not os.path.exists(os.path.join(folder, "CAMERA.json"))
    assert scene.video_sprites.calibration_report == ""


def test_a_cancelled_recalibration_keeps_the_old_library(addon, clip, tmp_path):
    _, truth, _ = clip
    folder = _imported(addon, clip, tmp_path)
    before = _snapshot(folder)
    calibration = _mod(addon, "scene.calibration")
    errors = _mod(addon, "core.errors")
    true_cam = _true_camera(addon, truth)
    plan = calibration.plan_recalibration(bpy.context.scene, true_cam, "the truth", "test")
    seen = []

    def progress(fraction, message=""):
        seen.append(fraction)

    with pytest.raises(errors.Cancelled):
        # cancelled once half the frames are keyed: the new library is nearly complete, not yet in place
        calibration.run_recalibration(plan, progress, cancel=lambda: bool(seen) and seen[-1] > 0.5)
    assert _snapshot(folder) == before
    assert _library(addon, folder).camera["model"] != "pinhole"
    parent = os.path.dirname(folder)
    assert [n for n in os.listdir(parent) if n.endswith(".partial")] == []


class _Recorder:
    """Stands in for a panel's layout: records labels, properties, operators and lists drawn."""

    def __init__(self, log):
        self.log, self.enabled = log, True

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"{data.bl_rna.identifier} has no property {name!r}"
        self.log.append(("prop", name))

    def operator(self, idname, **kw):
        module, _, name = idname.partition(".")
        assert hasattr(bpy.types, f"{module.upper()}_OT_{name}"), f"no operator {idname}"
        self.log.append(("operator", idname))

    def template_list(self, list_type, list_id, data, name, active_data, active_name, **kw):
        assert hasattr(bpy.types, list_type) and name in data.bl_rna.properties
        assert active_name in active_data.bl_rna.properties
        self.log.append(("list", list_type))

    def label(self, text="", **kw):
        self.log.append(("label", text))

    def row(self, **kw):
        return self

    column = box = row


def test_sidebar_lists_the_markers_with_editable_floor_coordinates_and_the_fit(addon, clip, tmp_path):
    _, truth, _ = clip
    _imported(addon, clip, tmp_path)
    main = _mod(addon, "panels.main_panel")
    scene = bpy.context.scene
    job = bpy.context.window_manager.video_sprites_job
    log = []
    main.draw_calibration(_Recorder(log), scene.video_sprites, job)
    assert ("label", "Mark four or more floor points on the plate") in log
    assert ("operator", "video_sprites.calibrate_from_markers") in log
    assert ("operator", "video_sprites.calibrate_from_camera") in log
    markers = _mark(addon, _true_camera(addon, truth), _plate_view(addon))
    assert bpy.ops.video_sprites.calibrate_from_markers() == {"FINISHED"}
    log = []
    main.draw_calibration(_Recorder(log), scene.video_sprites, job)
    assert ("list", "VSPRITES_UL_markers") in log
    assert any(kind == "label" and text.startswith("from markers: reprojects within") for kind, text in log)
    row = []
    main.VSPRITES_UL_markers.draw_item(None, bpy.context, _Recorder(row), None, markers[0], 0, None, "", 0)
    assert row == [("prop", "name"), ("prop", "floor_x"), ("prop", "floor_y")]
    # greyed out, saying why: no scene camera to see the markers through, no camera to calibrate from
    scene.camera = None
    bpy.context.view_layer.objects.active = None
    for op in (bpy.ops.video_sprites.calibrate_from_markers, bpy.ops.video_sprites.calibrate_from_camera):
        assert not op.poll()
    with pytest.raises(RuntimeError, match="no camera to see the markers through"):
        bpy.ops.video_sprites.calibrate_from_markers()
