"""Sprite actors: Add Sprite Actor, the plane and its material, facing the camera, the preview handler."""

import importlib
import shutil

import numpy as np
import pytest

import bpy

from motion_library import make_motion_library, write_tiny_library

ADDON_PREFIX = "bl_ext.user_default.video_sprites"


def mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


def add_library_row(scene, name, path):
    item = scene.video_sprites.libraries.add()
    item.name, item.path = name, str(path)
    scene.video_sprites.active_library = len(scene.video_sprites.libraries) - 1
    return item


@pytest.fixture
def library(addon, tmp_path):
    """A 32 x 32 library at 1 cm per pixel, ground row 30, listed on the scene; its core Library."""
    path = write_tiny_library(str(tmp_path / "tiny.sprites"), n=30)
    add_library_row(bpy.context.scene, "tiny.sprites", path)
    return mod(addon, "scene.libraries").open_library(path)


def add_camera(location):
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    bpy.context.scene.collection.objects.link(cam)
    cam.location = location
    bpy.context.scene.camera = cam
    return cam


def add_actor(**kw):
    assert bpy.ops.video_sprites.add_actor(**kw) == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def shown(addon, obj):
    return mod(addon, "scene.images").image_to_rgba(mod(addon, "scene.actors").preview_image(obj))


def assert_faces(obj, cam):
    m = obj.matrix_world
    local_z = np.array(m.col[2][:3])
    minus_y = -np.array(m.col[1][:3])
    np.testing.assert_allclose(local_z / np.linalg.norm(local_z), (0, 0, 1), atol=1e-6)
    to_cam = np.array(cam.matrix_world.translation - m.translation)[:2]
    facing = minus_y[:2] / np.linalg.norm(minus_y[:2])
    assert facing @ (to_cam / np.linalg.norm(to_cam)) == pytest.approx(1.0, abs=1e-6)


def test_add_actor_makes_an_upright_plane_of_the_library_size(addon, library):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 5, 80
    scene.cursor.location = (1.0, 2.0, 3.0)
    other = bpy.data.objects.new("Other", None)
    scene.collection.objects.link(other)
    other.select_set(True)
    obj = add_actor()
    assert obj.select_get() and not other.select_get() and obj.name in scene.objects
    settings = obj.video_sprites_actor
    assert settings.is_actor and settings.library == "tiny.sprites"
    assert (settings.frame_start, settings.frame_end) == (5, 80)
    # the 3D cursor, dropped onto the ground
    assert tuple(obj.location) == pytest.approx((1.0, 2.0, 0.0))
    assert tuple(obj.rotation_euler) == (0.0, 0.0, 0.0)
    # 32 x 32 pixels at 0.01 m: 0.32 m square, ground row 30 of 32
    assert tuple(obj.dimensions) == pytest.approx((0.32, 0.0, 0.32))
    co = np.array([v.co[:] for v in obj.data.vertices])
    assert co[:, 0].min() == pytest.approx(-0.16) and co[:, 0].max() == pytest.approx(0.16)
    assert co[:, 2].min() == pytest.approx(-0.02) and co[:, 2].max() == pytest.approx(0.30)
    assert np.all(co[:, 1] == 0.0)
    (poly,) = obj.data.polygons
    assert tuple(poly.normal) == pytest.approx((0.0, -1.0, 0.0))
    # UV (0, 0) at the bottom left as seen from the front (-Y)
    uv = np.array([obj.data.uv_layers.active.data[i].uv[:] for i in poly.loop_indices])
    corners = co[[obj.data.loops[i].vertex_index for i in poly.loop_indices]]
    np.testing.assert_allclose(uv[:, 0], corners[:, 0] > 0)
    np.testing.assert_allclose(uv[:, 1], corners[:, 2] > 0)


def test_actor_material_shows_its_preview_image_with_alpha(addon, library):
    obj = add_actor()
    mat = obj.active_material
    nodes = mat.node_tree.nodes
    tex = nodes["VS Sprite"]
    assert tex.image is mod(addon, "scene.actors").preview_image(obj)
    assert tuple(tex.image.size) == (32, 32)
    assert tex.extension == "CLIP"
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    (surface,) = out.inputs["Surface"].links
    mix = surface.from_node
    assert mix.bl_idname == "ShaderNodeMixShader"
    (fac,) = mix.inputs["Fac"].links
    assert (fac.from_node, fac.from_socket.name) == (tex, "Alpha")
    assert mix.inputs[1].links[0].from_node.bl_idname == "ShaderNodeBsdfTransparent"
    emission = mix.inputs[2].links[0].from_node
    assert emission.bl_idname == "ShaderNodeEmission"
    assert (emission.inputs["Color"].links[0].from_node, emission.inputs["Color"].links[0].from_socket.name) == \
        (tex, "Color")
    assert mat.surface_render_method == "BLENDED" and mat.blend_method == "BLEND"
    # a fresh actor shows sprite 0
    np.testing.assert_array_equal(shown(addon, obj), library.rgba[0])


def test_show_sprite_writes_the_library_pixels_bottom_row_first(addon, library):
    actors = mod(addon, "scene.actors")
    obj = add_actor()
    assert actors.show_sprite(obj, library, 17)
    image = actors.preview_image(obj)
    px = np.empty(32 * 32 * 4, np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(32, 32, 4)
    np.testing.assert_allclose(px[0], library.rgba[17][-1] / 255.0, atol=1e-6)
    np.testing.assert_allclose(px[::-1], library.rgba[17] / 255.0, atol=1e-6)
    assert not np.array_equal(library.rgba[17], library.rgba[12])
    # the same sprite again is not rewritten; another one is
    assert not actors.show_sprite(obj, library, 17)
    assert actors.show_sprite(obj, library, 12)
    np.testing.assert_array_equal(shown(addon, obj), library.rgba[12])
    with pytest.raises(mod(addon, "core.errors").VideoSpritesError, match="outside its library"):
        actors.show_sprite(obj, library, len(library))


def test_actor_faces_the_camera_turning_about_z(addon, library):
    cam = add_camera((3.0, -4.0, 1.5))
    bpy.context.scene.cursor.location = (0.5, 0.5, 0.0)
    obj = add_actor()
    con = obj.constraints["VS Face Camera"]
    assert (con.type, con.target, con.track_axis, con.lock_axis) == \
        ("LOCKED_TRACK", cam, "TRACK_NEGATIVE_Y", "LOCK_Z")
    bpy.context.scene.frame_set(1)
    assert_faces(obj, cam)
    cam.location = (-2.0, 1.0, 4.0)
    bpy.context.scene.frame_set(2)
    assert_faces(obj, cam)
    assert tuple(obj.rotation_euler) == (0.0, 0.0, 0.0)


def test_face_camera_retargets_actors_made_before_the_camera(addon, library):
    obj = add_actor()
    assert "VS Face Camera" not in obj.constraints
    assert not bpy.ops.video_sprites.face_camera.poll()
    cam = add_camera((0.0, -5.0, 1.0))
    assert bpy.ops.video_sprites.face_camera() == {"FINISHED"}
    assert obj.constraints["VS Face Camera"].target is cam
    other = add_camera((5.0, 0.0, 1.0))
    assert bpy.ops.video_sprites.face_camera() == {"FINISHED"}
    assert len(obj.constraints) == 1 and obj.constraints["VS Face Camera"].target is other
    bpy.context.scene.frame_set(3)
    assert_faces(obj, other)


def test_add_actor_needs_a_listed_library(addon):
    assert not bpy.ops.video_sprites.add_actor.poll()


def test_add_actor_named_library_and_unknown_name(addon, library, tmp_path):
    lib2 = make_motion_library(str(tmp_path / "motion.sprites"), n_sprites=40, transitions=False)
    add_library_row(bpy.context.scene, "motion.sprites", lib2.path)
    obj = add_actor(library="tiny.sprites")
    assert obj.video_sprites_actor.library == "tiny.sprites"
    assert tuple(obj.dimensions) == pytest.approx((0.32, 0.0, 0.32))
    obj2 = add_actor()  # the active row
    assert obj2.video_sprites_actor.library == "motion.sprites"
    assert tuple(obj2.dimensions) == pytest.approx((0.08, 0.0, 0.08))
    with pytest.raises(RuntimeError, match="no sprite library named 'nope'"):
        bpy.ops.video_sprites.add_actor(library="nope")


def test_add_actor_with_a_deleted_library_folder_changes_nothing(addon, library):
    shutil.rmtree(library.path)
    counts = (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.materials), len(bpy.data.images))
    with pytest.raises(RuntimeError, match="no such folder.*relink"):
        bpy.ops.video_sprites.add_actor()
    assert (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.materials), len(bpy.data.images)) == counts


def test_set_library_resizes_plane_and_image(addon, library, tmp_path):
    actors = mod(addon, "scene.actors")
    lib2 = make_motion_library(str(tmp_path / "motion.sprites"), n_sprites=40, transitions=False)
    item2 = add_library_row(bpy.context.scene, "motion.sprites", lib2.path)
    obj = add_actor(library="tiny.sprites")
    obj.video_sprites_actor.sprite = 50  # beyond the new library's 40
    actors.set_library(obj, item2)
    assert obj.video_sprites_actor.library == "motion.sprites"
    co = np.array([v.co[:] for v in obj.data.vertices])
    # 4 x 4 pixels at 0.02 m, ground row 3
    assert co[:, 0].min() == pytest.approx(-0.04) and co[:, 2].max() == pytest.approx(0.06)
    assert co[:, 2].min() == pytest.approx(-0.02)
    assert tuple(actors.preview_image(obj).size) == (4, 4)
    np.testing.assert_array_equal(shown(addon, obj), lib2.rgba[39])


def test_preview_handler_shows_the_keyframed_sprite(addon, library):
    keyframes = mod(addon, "scene.keyframes")
    obj = add_actor()
    keyframes.set_keys(obj, "video_sprites_actor.sprite", 0, [1, 5, 10], [3, 8, 12])
    scene = bpy.context.scene
    for frame, sprite in ((6, 8), (1, 3), (9, 8), (20, 12), (5, 8)):
        scene.frame_set(frame)
        assert obj.video_sprites_actor.sprite == sprite
        np.testing.assert_array_equal(shown(addon, obj), library.rgba[sprite])


def test_preview_handler_skips_an_actor_whose_library_is_gone(addon, library, tmp_path, capsys):
    keyframes = mod(addon, "scene.keyframes")
    preview = mod(addon, "scene.preview")
    obj = add_actor()
    keyframes.set_keys(obj, "video_sprites_actor.sprite", 0, [1, 5], [3, 8])
    scene = bpy.context.scene
    scene.frame_set(1)
    shutil.rmtree(library.path)
    capsys.readouterr()
    for frame in (5, 6, 1, 5):
        scene.frame_set(frame)  # would raise from the handler, or print on every frame
    assert preview.refresh(scene) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "Video Sprites" in ln]
    assert len(lines) == 1 and "is gone" in lines[0]
    # still showing the last sprite it could
    np.testing.assert_array_equal(shown(addon, obj), library.rgba[3])


def test_preview_after_reopening_the_file(addon, library, tmp_path):
    keyframes = mod(addon, "scene.keyframes")
    preview = mod(addon, "scene.preview")
    name = add_actor().name
    keyframes.set_keys(bpy.data.objects[name], "video_sprites_actor.sprite", 0, [1, 5], [3, 8])
    bpy.context.scene.frame_set(7)
    path = str(tmp_path / "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    # The preview image's pixels are not in the file: without the load handler it comes back blank.
    preview.unregister()
    try:
        bpy.ops.wm.open_mainfile(filepath=path)
        assert not np.array_equal(shown(addon, bpy.data.objects[name]), library.rgba[8])
    finally:
        preview.register()
    bpy.ops.wm.open_mainfile(filepath=path)
    np.testing.assert_array_equal(shown(addon, bpy.data.objects[name]), library.rgba[8])


def handler_count():
    return [sum(1 for h in hs if h.__module__.startswith(ADDON_PREFIX))
            for hs in (bpy.app.handlers.frame_change_post, bpy.app.handlers.load_post)]


def test_preview_register_adds_and_unregister_removes_its_handlers(addon):
    preview = mod(addon, "scene.preview")
    assert handler_count() == [1, 1]
    try:
        preview.register()  # again: still one of each
        assert handler_count() == [1, 1]
        preview.unregister()
        assert handler_count() == [0, 0]
    finally:
        preview.register()
    assert handler_count() == [1, 1]


def test_choosing_another_library_in_the_panel_resizes_the_plane(addon, tmp_path):
    scene = bpy.context.scene
    libs = importlib.import_module(addon.__name__ + ".scene.libraries")
    small = libs.add_library(scene, str(write_tiny_library(str(tmp_path / "small.sprites"), n=20)))
    assert bpy.ops.video_sprites.add_actor(library=small.name) == {"FINISHED"}
    obj = bpy.context.active_object
    width = obj.dimensions.x
    big_path = tmp_path / "big.sprites"
    core_writer = importlib.import_module(addon.__name__ + ".core.io.library_writer")
    raster = {"width": 16, "height": 16, "metres_per_pixel": 0.05, "ground_row": 15}
    with core_writer.LibraryWriter(str(big_path), raster, 30.0, {"path": "big"}, {}) as w:
        for t in range(4):
            w.add(np.full((16, 16, 4), 200, np.uint8), np.zeros((16, 16), np.uint8), (0.0, 0.0), (0.5, 0.5), t)
        w.finish()
    big = libs.add_library(scene, str(big_path))
    obj.video_sprites_actor.library = big.name  # what the panel's library field does
    bpy.context.view_layer.update()
    assert obj.dimensions.x == pytest.approx(16 * 0.05) != pytest.approx(width)
