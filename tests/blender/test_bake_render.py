"""Bake and render: a small solved scene rendered with Cycles over a plate, checked pixel by pixel.

Two libraries of visible sprites (a red and a blue walker: an opaque body, a
stripe on the side it walks towards whose colour codes the sprite's index, a
contact-shadow band around and below its feet) walk along world x; a camera
made from a core Camera looks down at the ground at an angle. After solve,
bake, plate and camera, the rendered frames (at the camera's full resolution)
must show at each frame the very sprite the solution plays there, with its
feet where its solved ground position projects, its shadow darkening the plate
under it, and the nearer actor hiding the farther one where the two overlap;
the saved .blend, moved with its whole project folder, must render the same in
a process without the add-on.
"""

import importlib
import json
import os
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
import scipy.sparse as sp

import bpy

from unwritable import read_only

pytestmark = pytest.mark.slow

FPS = 30
SPEED = 1.2  # m/s along the run: 0.04 m per frame
RASTER = {"width": 24, "height": 32, "metres_per_pixel": 0.02, "ground_row": 26}
PLATE_RGB = (128, 128, 128)
SIZE, PERCENT = (640, 360), 25  # PERCENT: cheap renders (160 x 90) where no geometry is checked
FULL = 100  # the baked scene renders at the camera's own 640 x 360: a body is 55-60 px tall there
SAMPLES = 8
N_RUN = 60  # sprites in a run (the library holds them and their mirrored copies)
STRIPE_ROWS, STRIPE_COLS = slice(8, 20), slice(14, 17)  # in the raster; the body is rows 4:26, cols 6:18
FRAMES = (1, 16)
COLOURS = {"red": (220, 40, 40), "blue": (40, 70, 230)}


def _mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


def VideoSpritesError(addon):
    return _mod(addon, "core.errors").VideoSpritesError


def _stripe_colour(i):
    """The colour coding sprite ``i`` of a run (0 <= i < 64): red and blue steps of 25, full green."""
    return (30 + 25 * (i // 8), 255, 30 + 25 * (i % 8))


def _decode_stripe(rgb):
    """The sprite index :func:`_stripe_colour` gave ``rgb``, or None when it is no stripe colour."""
    a, b = (float(rgb[0]) - 30) / 25, (float(rgb[2]) - 30) / 25
    ra, rb = round(a), round(b)
    if rgb[1] < 235 or abs(a - ra) > 0.3 or abs(b - rb) > 0.3 or not (0 <= ra < 8 and 0 <= rb < 8):
        return None
    return 8 * ra + rb


def _write_library(core, dest, colour, n=N_RUN):
    """One run walking +x at SPEED with a 10-frame gait, mirrored; loops back a gait period.

    Sprite ``i``'s front stripe has colour ``_stripe_colour(i)`` (its mirrored copy ``n + i`` too,
    on the other side), so a render shows which sprite it is. It records the footage camera and a
    flat grey background, as extraction would.
    """
    LibraryWriter = core("io.library_writer").LibraryWriter
    h, w = RASTER["height"], RASTER["width"]
    with LibraryWriter(dest, RASTER, FPS, {"path": "test"}, {"test": "bake_render"},
                       camera=_core_camera(core).to_json()) as wr:
        for i in range(n):
            rgba = np.zeros((h, w, 4), np.uint8)
            bob = i % 2
            rgba[4 + bob:26, 6:18, :3] = colour
            rgba[4 + bob:26, 6:18, 3] = 255
            rgba[STRIPE_ROWS, STRIPE_COLS, :3] = _stripe_colour(i)  # on its front (+x, image right)
            shadow = np.zeros((h, w), np.uint8)
            shadow[22:31, 2:22] = 170
            wr.add(rgba, shadow, (SPEED / FPS * i, 0.0), (0.24, 0.44), i)
        wr.finish(mirror=True, camera_right=(1.0, 0.0),
                  background=np.full((SIZE[1], SIZE[0], 3), PLATE_RGB[::-1], np.uint8))
    lib = core("io.library").load_library(dest)
    m = len(lib)
    succ = lib.successor.astype(np.int64)
    rows, cols, vals = [], [], []
    for i in range(m):
        if succ[i] >= 0:
            rows.append(i), cols.append(int(succ[i])), vals.append(0.0)
        base = i % n
        if base >= 9:  # back one gait period, same phase: walk on for ever
            rows.append(i), cols.append(i - 9), vals.append(0.05)
    costs = sp.csr_matrix((np.array(vals, np.float32), (rows, cols)), shape=(m, m))
    core("io.transition_store").save_transitions(dest, costs, {"generator": "tests/blender/test_bake_render.py"})
    return lib


def _core_camera(core):
    camera = core("extraction.camera")
    R, t = camera.look_at((0.0, -4.0, 2.4), (0.0, 0.5, 0.2))
    K = [[700.0, 0, 319.5], [0, 700.0, 179.5], [0, 0, 1]]
    return camera.Camera(SIZE, K=K, R=R, t=t)


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    return tmp_path_factory.mktemp("bake_render")


def _build_scene(addon, root):
    """Libraries, two actors crossing, a plate, the footage camera; solved and baked; saved."""
    core = lambda name: _mod(addon, "core." + name)
    libs = {c: os.path.join(root, f"{c}.sprites") for c in COLOURS}
    for c, path in libs.items():
        if not os.path.isdir(path):
            _write_library(core, path, COLOURS[c])
    plate_png = os.path.join(root, "plate.png")
    cv2.imwrite(plate_png, np.full((SIZE[1], SIZE[0], 3), PLATE_RGB[::-1], np.uint8))
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    scene.frame_start, scene.frame_end = FRAMES
    scene.video_sprites.patience = 60
    scene.video_sprites.seed = 2
    libraries = _mod(addon, "scene.libraries")
    rows = {c: libraries.add_library(scene, p) for c, p in libs.items()}
    _mod(addon, "scene.camera").camera_from_file(scene, _core_camera(core))
    constraint_rows = _mod(addon, "scene.constraint_rows")
    made = {}
    # red walks right in front, blue walks left behind it: they cross in the middle
    for name, colour, start, goal in (("near", "red", (-0.35, 0.0), (0.25, 0.0)),
                                      ("far", "blue", (0.35, 0.6), (-0.25, 0.6))):
        scene.video_sprites.active_library = list(rows).index(colour)
        scene.cursor.location = (*start, 0.0)
        assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
        obj = bpy.context.active_object
        obj.name = name
        obj.video_sprites_actor.library = rows[colour].name
        obj.video_sprites_actor.frame_start, obj.video_sprites_actor.frame_end = FRAMES
        row = constraint_rows.add_constraint(obj, "LOCATION")
        row.target_mode, row.point, row.at_frame, row.strength, row.tolerance = "POINT", goal, FRAMES[1], \
            20.0, 0.05
        made[name] = obj
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    blend = os.path.join(root, "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    return scene, blend, plate_png


def _pixels(path):
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, path
    return cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)


def _uv(cam, xy, percent=PERCENT):
    """Where ground point ``xy`` lands in a render at ``percent`` (OpenCV pixel coordinates)."""
    uv = cam.project(np.array([[xy[0], xy[1], 0.0]]))[0]
    return (uv + 0.5) * percent / 100.0 - 0.5


def _sprite_point(cam, xy, col, row, percent=FULL):
    """Where raster point ``(col, row)`` of a sprite standing on ground point ``xy`` lands in a render.

    The sprite's plane stands upright on ``xy``, turned about z to face the camera (its Locked
    Track); raster column 12 and row 26 (``ground_row``) are its ground point, one raster pixel is
    ``metres_per_pixel``. Continuous raster coordinates: pixel ``(c, r)`` spans ``[c, c + 1)``.
    """
    mpp = RASTER["metres_per_pixel"]
    centre = -cam.R.T @ cam.t
    towards = centre[:2] - np.asarray(xy, float)
    towards /= np.linalg.norm(towards)
    right = np.array([-towards[1], towards[0]])  # image right on the plane, seen from the camera
    ground = np.asarray(xy, float) + (col - 12) * mpp * right
    uv = cam.project(np.array([[ground[0], ground[1], (RASTER["ground_row"] - row) * mpp]]))[0]
    return (uv + 0.5) * percent / 100.0 - 0.5


def _scale_at(cam, xy, percent=FULL):
    """Render pixels per raster pixel, vertically, of a sprite standing on ground point ``xy``."""
    return (_sprite_point(cam, xy, 12, 4, percent)[1] - _sprite_point(cam, xy, 12, 26, percent)[1]) / -22


def _body_box(cam, xy, percent=FULL):
    """The projected box of a body (raster columns 6:18, rows 4:26) standing on ``xy``: ``(x0, x1, y0, y1)``."""
    corners = np.array([_sprite_point(cam, xy, c, r, percent) for c in (6, 18) for r in (4, 26)])
    return corners[:, 0].min(), corners[:, 0].max(), corners[:, 1].min(), corners[:, 1].max()


def _shown_sprite(img, cam, xy, mirrored, percent=FULL):
    """The run index of the sprite standing on ``xy`` in ``img``, read from its stripe's colour.

    The stripe is on the image right of an unmirrored sprite, on the left of a mirrored one; the
    other side must be plain body. Returns None when no stripe is where it should be.
    """
    def patch(col):
        x0, y0 = _sprite_point(cam, xy, col - 0.7, 11, percent)
        x1, y1 = _sprite_point(cam, xy, col + 0.7, 17, percent)
        win = img[int(round(min(y0, y1))):int(round(max(y0, y1))) + 1,
                  int(round(min(x0, x1))):int(round(max(x0, x1))) + 1, :3]
        assert win.size, (xy, col)
        return np.median(win.reshape(-1, 3), axis=0)

    front, back = (15.5, 8.5) if not mirrored else (8.5, 15.5)
    code, body = _decode_stripe(patch(front)), patch(back)
    if _decode_stripe(body) is not None or body[1] > 150:  # the other side shows a stripe too
        return None
    return code


def _mask(img, colour, tol=60):
    return np.all(np.abs(img[..., :3].astype(int) - colour) < tol, axis=2)


@pytest.fixture
def baked(addon, project):
    """The solved scene, baked and with its plate, rendering settings set: (scene, blend, solution)."""
    scene, blend, plate_png = _build_scene(addon, str(project))
    records = _mod(addon, "scene.bake").bake_scene(scene)
    assert len(records) == 2
    warnings = _mod(addon, "scene.plate").set_plate(scene, plate_png)
    assert warnings == []
    _mod(addon, "scene.render").configure_render(scene, "CYCLES", samples=SAMPLES, percentage=FULL)
    bpy.ops.wm.save_as_mainfile(filepath=blend, relative_remap=True)
    sol = _mod(addon, "scene.apply_solution").stored_solution(scene)
    return scene, blend, sol


def test_baked_frames_show_each_sprite_on_its_ground_point_with_its_shadow(addon, baked, project):
    """At full resolution: the sprite the solution plays at each frame, its feet within 3 px (a body
    is 55-60 px tall, a frame's walk ~6 px) of its solved ground point, its shadow; the near actor
    hides the far one where their projected bodies overlap."""
    scene, blend, sol = baked
    render = _mod(addon, "scene.render")
    cam = _core_camera(lambda n: _mod(addon, "core." + n))
    near, far = sol.actor("near"), sol.actor("far")
    # the frame where they overlap most on screen, the first and the last
    gap = [abs(_uv(cam, near.positions[k], FULL)[0] - _uv(cam, far.positions[k], FULL)[0])
           for k in range(near.length)]
    cross = int(near.frames[int(np.argmin(gap))])
    frames = sorted({FRAMES[0], cross, FRAMES[1]})
    t0 = time.perf_counter()
    paths = render.render_frames(scene, str(project / "render"), frames=frames)
    print(f"\nCycles {SIZE[0] * FULL // 100}x{SIZE[1] * FULL // 100}, {SAMPLES} samples: "
          f"{(time.perf_counter() - t0) / len(frames):.2f} s per frame")
    assert [os.path.basename(p) for p in paths] == [f"{f:04d}.png" for f in frames]
    assert sorted(os.listdir(project / "render")) == [os.path.basename(p) for p in paths]
    for path, frame in zip(paths, frames):
        img = _pixels(path)
        assert img.shape[:2] == (SIZE[1] * FULL // 100, SIZE[0] * FULL // 100)
        # where no sprite is, the plate
        assert np.all(np.abs(img[2, 2, :3].astype(int) - PLATE_RGB) <= 2), img[2, 2]
        for track, colour in ((near, COLOURS["red"]), (far, COLOURS["blue"])):
            if track is far and frame == cross:
                continue  # partly behind the near one: checked below
            k = frame - track.first_frame
            xy = track.positions[k]
            u, v = _uv(cam, xy, FULL)
            s = _scale_at(cam, xy)
            assert s > 2, s  # the premise: 3 px is at most about a raster pixel (a body is 22)
            # the sprite the solution plays at this frame, no other: the stripe's colour names it
            played = int(track.sprites[k])
            assert bool(track.mirrored[k]) == (played >= N_RUN)
            shown = _shown_sprite(img, cam, xy, bool(track.mirrored[k]))
            assert shown == played % N_RUN, (track.name, frame, "shows sprite", shown, "plays", played)
            body = _mask(img, colour)
            cols = np.arange(max(int(u) - 2, 0), min(int(u) + 3, img.shape[1]))
            ys = np.nonzero(body[:, cols].any(axis=1))[0]
            assert ys.size, f"{track.name} not found in frame {frame}"
            # the feet: the lowest opaque row, on the ground point (its bottom edge at v + 0.5)
            assert abs(ys.max() + 0.5 - (v + 0.5)) <= 3, (track.name, frame, ys.max(), v)
            xs = np.nonzero(body[ys.max() - 2])[0]
            assert abs(xs.mean() - u) <= 3, (track.name, frame, xs.mean(), u)
            # the contact shadow (raster rows 22:31, columns 2:22) darkens the plate just below the
            # feet, and beside the body (columns 6:18) too
            for col, row in ((12, 28), (20, 25)):
                x, y = np.round(_sprite_point(cam, xy, col + 0.5, row + 0.5)).astype(int)
                shade = img[y, x, :3].astype(int)
                assert np.all(shade < np.array(PLATE_RGB) - 25), (track.name, frame, (col, row), shade)
    # the near actor hides the far one where they overlap: first, that they do overlap on screen,
    # by several raster pixels each way
    img = _pixels(paths[frames.index(cross)])
    red, blue = _mask(img, COLOURS["red"]), _mask(img, COLOURS["blue"])
    k = cross - near.first_frame
    assert k == cross - far.first_frame
    box_n, box_f = _body_box(cam, near.positions[k]), _body_box(cam, far.positions[k])
    x0, x1 = max(box_n[0], box_f[0]), min(box_n[1], box_f[1])
    y0, y1 = max(box_n[2], box_f[2]), min(box_n[3], box_f[3])
    s_f = _scale_at(cam, far.positions[k])
    assert x1 - x0 > 6 * s_f and y1 - y0 > 6 * s_f, ("the test scene should make the bodies overlap",
                                                     box_n, box_f)
    assert box_f[3] < box_n[3] - 3  # the far one stands higher in the picture
    # inside the overlap (less a raster pixel at its edges) the near body shows, never the far one
    inner = (slice(int(np.ceil(y0 + s_f)), int(y1 - s_f)), slice(int(np.ceil(x0 + s_f)), int(x1 - s_f)))
    assert not blue[inner].any(), int(blue[inner].sum())
    assert red[inner].mean() > 0.8, red[inner].mean()  # the rest is the near one's stripe
    # the far one still shows above and beside the near one, where they do not overlap
    outside = blue.copy()
    outside[int(box_n[2]):int(np.ceil(box_n[3])) + 1, int(box_n[0]):int(np.ceil(box_n[1])) + 1] = False
    assert outside.sum() > 100, int(outside.sum())


REOPEN = r"""
import os, sys
import bpy
blend, out, frame, folder = sys.argv[1], sys.argv[2], int(sys.argv[3]), os.path.realpath(sys.argv[4])
bpy.ops.wm.open_mainfile(filepath=blend)
import addon_utils
assert not any(m.__name__.endswith("video_sprites") for m in addon_utils.modules() if addon_utils.check(m.__name__)[1])
scene = bpy.context.scene
assert not hasattr(scene, "video_sprites"), "the add-on is enabled"
# every image is stored relative to the .blend and found in the moved folder
files = sorted(bpy.data.images, key=lambda i: i.name)
files = [i for i in files if i.source in {"FILE", "SEQUENCE", "MOVIE"} and i.filepath]
for image in files:
    assert image.filepath.startswith("//"), (image.name, image.filepath)
    path = os.path.realpath(bpy.path.abspath(image.filepath))
    assert path.startswith(folder + os.sep) and os.path.isfile(path), (image.name, image.filepath, path)
print("images", sorted(os.path.relpath(bpy.path.abspath(i.filepath), folder) for i in files))
scene.frame_set(frame)
scene.render.filepath = out
scene.render.use_file_extension = False
bpy.ops.render.render(write_still=True)
print("rendered", out)
"""


def test_the_saved_blend_renders_the_same_without_the_addon(addon, baked, project, tmp_path):
    """The whole project folder moves (the original is gone): every path stored in the .blend is
    ``//`` relative and resolves in the new place, and it renders the same without the add-on."""
    scene, blend, sol = baked
    frame = 9
    here = _mod(addon, "scene.render").render_frames(scene, str(tmp_path / "here"), frames=[frame])[0]
    # what the .blend stores (saved by the fixture): the plate, both baked sequences, both libraries
    images = sorted((i.name, i.filepath) for i in bpy.data.images
                    if i.source in {"FILE", "SEQUENCE", "MOVIE"} and i.filepath)  # not the convergence plot
    assert sorted(p for _, p in images) == ["//plate.png", "//sprites/far/0001.png", "//sprites/near/0001.png"], \
        images
    assert sorted(row.path for row in scene.video_sprites.libraries) == ["//blue.sprites", "//red.sprites"]
    moved = tmp_path / "moved"
    script = tmp_path / "reopen.py"
    script.write_text(REOPEN)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "no_addons"))
    out = tmp_path / "there.png"
    bpy.ops.wm.read_homefile(use_empty=True)  # nothing of the project stays open here
    os.rename(project, moved)  # the project moves as a whole: its old folder is gone
    try:
        res = subprocess.run([sys.executable, str(script), str(moved / "scene.blend"), str(out), str(frame),
                              str(moved)], env=env, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr[-2000:]
        assert "images ['plate.png', 'sprites/far/0001.png', 'sprites/near/0001.png']" in res.stdout, res.stdout
        # and with the add-on: the libraries are found in the new place, the bake is up to date
        bpy.ops.wm.open_mainfile(filepath=str(moved / "scene.blend"))
        moved_scene = bpy.context.scene
        for row in moved_scene.video_sprites.libraries:
            path = os.path.realpath(bpy.path.abspath(row.path))
            assert path.startswith(os.path.realpath(moved) + os.sep) and os.path.isdir(path), (row.path, path)
        for name in ("near", "far"):
            _mod(addon, "scene.libraries").actor_library(moved_scene.objects[name], scene=moved_scene)
        assert _mod(addon, "scene.bake").bake_state(moved_scene) is None
    finally:
        bpy.ops.wm.read_homefile(use_empty=True)
        os.rename(moved, project)
    a, b = _pixels(here).astype(int), _pixels(out).astype(int)
    assert a.shape == b.shape
    assert np.abs(a - b).max() <= 2, np.abs(a - b).max()
    assert (np.abs(a[..., :3] - PLATE_RGB).max(axis=2) > 40).sum() > 50  # sprites are in it, not just plate


def test_render_refuses_bad_input_and_writes_nothing(addon, project, tmp_path):
    render = _mod(addon, "scene.render")
    bake = _mod(addon, "scene.bake")
    plate = _mod(addon, "scene.plate")
    scene, blend, plate_png = _build_scene(addon, str(project))
    out = tmp_path / "out"
    with pytest.raises(VideoSpritesError(addon), match="not baked: bake first"):
        render.render_frames(scene, str(out), frames=[1])
    assert not out.exists()

    bake.bake_scene(scene, folder=str(tmp_path / "sprites"))
    assert bake.bake_state(scene) is None
    # baked images moved away
    os.rename(tmp_path / "sprites", tmp_path / "elsewhere")
    with pytest.raises(VideoSpritesError(addon), match="missing or moved"):
        render.render_frames(scene, str(out), frames=[1])
    os.rename(tmp_path / "elsewhere", tmp_path / "sprites")
    assert bake.bake_state(scene) is None

    # an unwritable output folder
    ro = tmp_path / "ro"
    ro.mkdir()
    with read_only(ro):
        with pytest.raises(VideoSpritesError(addon), match="not writable"):
            render.render_frames(scene, str(ro / "frames"), frames=[1])
    assert os.listdir(ro) == []

    # a camera looking away from the actors
    cam = scene.camera
    keep = cam.matrix_world.copy()
    cam.rotation_euler = (0.0, 0.0, 0.0)  # straight down from above the camera's place: no actor there
    cam.location = (30.0, -30.0, 3.0)
    with pytest.raises(VideoSpritesError(addon), match="looks away from every actor"):
        render.render_frames(scene, str(out), frames=[1, 8])
    cam.matrix_world = keep

    # no camera
    scene.camera = None
    with pytest.raises(VideoSpritesError(addon), match="no camera"):
        render.render_frames(scene, str(out), frames=[1])
    assert not out.exists()
    scene.camera = cam

    # a plate of another size is fitted, with a warning; a missing plate changes nothing
    big = tmp_path / "big.png"
    cv2.imwrite(str(big), np.full((300, 300, 3), 90, np.uint8))
    warnings = plate.set_plate(scene, str(big))
    assert len(warnings) == 1 and "300x300" in warnings[0] and "640x360" in warnings[0] and "cropped" in warnings[0]
    with pytest.raises(VideoSpritesError(addon), match="no such file"):
        plate.set_plate(scene, str(tmp_path / "none.png"))
    assert os.path.basename(plate.plate_image(scene).filepath) == "big.png"
    render.configure_render(scene, "CYCLES", samples=4, percentage=10)
    (path,) = render.render_frames(scene, str(out), frames=[1])
    img = _pixels(path)
    assert img.shape[:2] == (36, 64)
    assert np.all(np.abs(img[1, 1, :3].astype(int) - 90) <= 2)  # the plate fills the frame to its corners
    assert np.all(np.abs(img[-2, -2, :3].astype(int) - 90) <= 2)


def test_bake_refuses_without_a_solution_and_rebake_keeps_strangers(addon, project, tmp_path):
    bake = _mod(addon, "scene.bake")
    scene = bpy.context.scene
    with pytest.raises(VideoSpritesError(addon), match="solve first"):
        bake.bake_scene(scene, folder=str(tmp_path / "s"))
    assert "solve" in bake.bake_state(scene)
    scene, blend, _ = _build_scene(addon, str(project))
    folder = tmp_path / "s"
    bake.bake_scene(scene, folder=str(folder))
    near = scene.objects["near"]
    (folder / "near" / "grade.txt").write_text("artist")
    rec = json.loads((folder / "near" / "bake.json").read_text())
    assert rec["count"] == FRAMES[1] - FRAMES[0] + 1 and rec["first_frame"] == FRAMES[0]
    # hidden outside its frames; the material shows the sequence from its first frame
    scene.frame_set(FRAMES[0] - 1)
    assert near.hide_render
    scene.frame_set(FRAMES[0])
    assert not near.hide_render
    node = _mod(addon, "scene.materials").sequence_node(near.material_slots[0].material)
    assert node.image.source == "SEQUENCE" and node.image_user.frame_start == FRAMES[0]
    assert node.image_user.frame_duration == rec["count"]
    assert near.video_sprites_actor.baked
    # a failing re-bake (a library gone) changes nothing, on disk or in the scene
    before = sorted(os.listdir(folder / "near"))
    lib_row = scene.video_sprites.libraries[1]
    keep_path = lib_row.path
    lib_row.path = str(tmp_path / "gone")
    with pytest.raises(VideoSpritesError(addon), match="far"):
        bake.bake_scene(scene, folder=str(folder))
    lib_row.path = keep_path
    assert sorted(os.listdir(folder / "near")) == before
    assert sorted(os.listdir(folder)) == ["far", "near"]
    # a cancelled re-bake leaves the old sequences too
    with pytest.raises(_mod(addon, "core.errors").Cancelled):
        bake.bake_scene(scene, folder=str(folder), cancel=lambda: True)
    assert sorted(os.listdir(folder)) == ["far", "near"]
    bake.bake_scene(scene, folder=str(folder))
    assert (folder / "near" / "grade.txt").read_text() == "artist"
    # Dissolve Jumps is part of what a bake is: switched, the bake is out of date until baked again
    assert bake.bake_state(scene) is None
    scene.video_sprites.dissolve_jumps = True
    assert "Dissolve Jumps" in bake.bake_state(scene)
    bake.bake_scene(scene, folder=str(folder))
    assert bake.bake_state(scene) is None
    assert json.loads((folder / "near" / "bake.json").read_text())["dissolve"] is True
    scene.video_sprites.dissolve_jumps = False
    # solving again shows the live preview instead of the old bake, which must be baked anew
    near.video_sprites_actor.frame_end = FRAMES[1] - 2
    near.video_sprites_actor.constraints[0].at_frame = FRAMES[1] - 2
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    assert not near.video_sprites_actor.baked and near.material_slots[0].link == "DATA"
    assert "is not baked" in bake.bake_state(scene)  # both were solved again
    with pytest.raises(VideoSpritesError(addon), match="not baked"):
        _mod(addon, "scene.render").render_frames(scene, str(tmp_path / "r"), frames=[1])
    assert not (tmp_path / "r").exists()


def test_camera_from_file_projects_like_the_calibration(addon, tmp_path):
    from bpy_extras.object_utils import world_to_camera_view

    core_cam = _core_camera(lambda n: _mod(addon, "core." + n))
    # an off-centre principal point, from a JSON file
    core_cam.K[0, 2], core_cam.K[1, 2] = 300.0, 200.0
    path = tmp_path / "CAMERA.json"
    core_cam.save(str(path))
    scene = bpy.context.scene
    cam = _mod(addon, "scene.camera").camera_from_file(scene, str(path))
    assert scene.camera == cam and (scene.render.resolution_x, scene.render.resolution_y) == SIZE
    pts = np.array([[0, 0, 0], [1.0, 2.0, 0], [-1.5, 0.5, 0.7], [0.3, 3.0, 1.5]], float)
    want = core_cam.project(pts)
    from mathutils import Vector
    for p, (u, v) in zip(pts, want):
        q = world_to_camera_view(scene, cam, Vector(p))
        # Blender: x right from the left edge, y up from the bottom, in [0, 1]; pixel centres at half-integers
        got_u, got_v = q.x * SIZE[0] - 0.5, (1.0 - q.y) * SIZE[1] - 0.5
        assert abs(got_u - u) < 0.05 and abs(got_v - v) < 0.05, (p, (got_u, got_v), (u, v))
    # a top-down map scale makes an orthographic camera straight down (tests/blender/test_topdown_actors.py)
    topdown = _mod(addon, "core.extraction.camera").Camera(SIZE, metres_per_pixel=0.01)
    other = _mod(addon, "scene.camera").camera_from_file(scene, topdown, name="Other")
    assert scene.camera == other and other.data.type == "ORTHO"


def test_shadow_catcher_darkens_the_plate_under_a_3d_object(addon, tmp_path):
    scene = bpy.context.scene
    _mod(addon, "scene.camera").camera_from_file(scene, _core_camera(lambda n: _mod(addon, "core." + n)))
    plate_png = tmp_path / "plate.png"
    cv2.imwrite(str(plate_png), np.full((SIZE[1], SIZE[0], 3), PLATE_RGB[::-1], np.uint8))
    plate = _mod(addon, "scene.plate")
    plate.set_plate(scene, str(plate_png))
    ground = plate.set_shadow_catcher(scene, True)
    assert ground.is_shadow_catcher and plate.shadow_catcher(scene)
    bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0.0, 0.5, 0.2))
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.0, 0.8, 0.0)  # light towards -x: the shadow falls left of the cube
    scene.collection.objects.link(sun)
    render = _mod(addon, "scene.render")
    render.configure_render(scene, "CYCLES", samples=16, percentage=PERCENT)
    scene.render.filepath = str(tmp_path / "c.png")
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    img = _pixels(tmp_path / "c.png").astype(int)
    cam = _core_camera(lambda n: _mod(addon, "core." + n))

    def at(x, y):
        u, v = _uv(cam, (x, y))
        return img[int(round(v)), int(round(u)), :3]

    assert np.all(at(-0.4, 0.5) < np.array(PLATE_RGB) * 0.8), at(-0.4, 0.5)  # in the shadow
    # lit ground beside the cube: the plate, a little brighter (the pass goes above 1 where the cube
    # bounces light onto the ground; BLENDER-API.md section 4)
    assert np.all(np.abs(at(0.6, 0.5) - PLATE_RGB) <= 16), at(0.6, 0.5)
    assert np.all(np.abs(at(0.3, 1.8) - PLATE_RGB) <= 8)
    assert img[..., 3].min() == 255  # the ground itself is not drawn: the plate shows everywhere
    # EEVEE has no shadow catcher: the ground is hidden from it, the compositor drops the pass
    render.configure_render(scene, "EEVEE", samples=1, percentage=PERCENT)
    assert ground.hide_render
    render.configure_render(scene, "CYCLES", samples=1, percentage=PERCENT)
    assert not ground.hide_render
    plate.set_shadow_catcher(scene, False)
    assert plate.GROUND_OBJECT not in bpy.data.objects


def test_the_operators_bake_set_the_footage_plate_and_camera_and_render(addon, project, tmp_path):
    scene, blend, _ = _build_scene(addon, str(project))
    bake = _mod(addon, "scene.bake")
    scene.camera = None
    bpy.data.objects.remove(bpy.data.objects["Footage Camera"])
    assert bpy.ops.video_sprites.camera_from_file(from_library=True) == {"FINISHED"}
    assert scene.camera.name == "Footage Camera"
    assert all(o.constraints["VS Face Camera"].target == scene.camera
               for o in _mod(addon, "scene.actors").actor_objects(scene))
    assert bpy.ops.video_sprites.set_plate(from_library=True) == {"FINISHED"}
    assert os.path.basename(_mod(addon, "scene.plate").plate_image(scene).filepath) == "background.png"
    with pytest.raises(RuntimeError, match="not baked"):
        bpy.ops.video_sprites.render_animation()
    scene.video_sprites.bake_folder = "//baked"
    assert bpy.ops.video_sprites.bake() == {"FINISHED"}
    assert bake.bake_state(scene) is None
    assert sorted(os.listdir(project / "baked")) == ["far", "near"]
    settings = scene.video_sprites
    settings.render_samples, settings.render_output = 4, str(tmp_path / "frames")
    scene.render.resolution_percentage = 10
    scene.frame_start, scene.frame_end = 1, 3
    assert bpy.ops.video_sprites.render_animation(movie=True) == {"FINISHED"}
    assert sorted(os.listdir(tmp_path / "frames")) == ["0001.png", "0002.png", "0003.png", "animation.mp4",
                                                      "contact_sheet.png"]
    clip = bpy.data.movieclips.load(str(tmp_path / "frames" / "animation.mp4"))
    assert clip.frame_duration == 3
    sheet = _pixels(tmp_path / "frames" / "contact_sheet.png")
    assert sheet.shape[1] == 960 // 3 * 3

    # interactively: a frame per timer tick, Esc between frames leaves the folder as it was
    import types

    op_cls = _mod(addon, "operators.render").VIDEO_SPRITES_OT_render_animation
    reports = []
    shell = types.SimpleNamespace(movie=False, _timer=None, _steps=None,
                                  report=lambda kind, msg: reports.append((set(kind), msg)))
    for name in ("_start", "_finish", "modal", "_end", "cancel"):
        setattr(shell, name, types.MethodType(getattr(op_cls, name), shell))
    before = sorted(os.listdir(tmp_path / "frames"))
    tick, esc = types.SimpleNamespace(type="TIMER", value="NOTHING"), types.SimpleNamespace(type="ESC", value="PRESS")
    shell._start(bpy.context)
    assert shell.modal(bpy.context, tick) == {"RUNNING_MODAL"}
    assert shell.modal(bpy.context, esc) == {"CANCELLED"}
    assert sorted(os.listdir(tmp_path / "frames")) == before
    settings.render_output = str(tmp_path / "frames2")
    shell._start(bpy.context)
    results = [shell.modal(bpy.context, tick) for _ in range(4)]
    assert results == [{"RUNNING_MODAL"}] * 3 + [{"FINISHED"}]
    assert sorted(os.listdir(tmp_path / "frames2")) == ["0001.png", "0002.png", "0003.png", "contact_sheet.png"]


def test_a_movie_plate_shows_its_own_frame_at_each_scene_frame(addon, tmp_path):
    """A movie picked as the plate plays along: scene frame k shows the movie's k-th frame."""
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 4
    _mod(addon, "scene.camera").camera_from_file(scene, _core_camera(lambda n: _mod(addon, "core." + n)))
    greys = [40, 100, 160, 220]  # one flat grey per movie frame: what a codec keeps exactly enough
    movie = str(tmp_path / "plate.avi")
    out = cv2.VideoWriter(movie, cv2.VideoWriter_fourcc(*"MJPG"), FPS, SIZE)
    for g in greys:
        out.write(np.full((SIZE[1], SIZE[0], 3), g, np.uint8))
    out.release()
    plate = _mod(addon, "scene.plate")
    assert plate.set_plate(scene, movie) == []
    assert plate.plate_image(scene).source == "MOVIE"
    render = _mod(addon, "scene.render")
    render.configure_render(scene, "CYCLES", samples=1, percentage=PERCENT)
    scene.render.use_file_extension = False
    seen = []
    for k in (1, 3, 4):
        scene.frame_set(k)
        scene.render.filepath = str(tmp_path / f"f{k}.png")
        bpy.ops.render.render(write_still=True)
        seen.append(int(np.median(_pixels(tmp_path / f"f{k}.png")[..., :3])))
    assert all(abs(s - greys[k - 1]) <= 6 for s, k in zip(seen, (1, 3, 4))), seen
