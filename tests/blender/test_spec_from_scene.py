"""scene.spec_from_scene: actors, curves, empties and markers -> the spec dict, checked by hand."""

import importlib
import math
import os
import shutil

import numpy as np
import pytest

import bpy
from mathutils import Matrix, Vector

from motion_library import make_motion_library

LIB = "walk.sprites"


def module(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


@pytest.fixture(scope="session")
def walk_library(tmp_path_factory):
    # 300 sprites at 30 fps with transitions and a "standing" tag; shared, never modified.
    path = tmp_path_factory.mktemp("libs") / LIB
    make_motion_library(str(path), n_sprites=300, fps=30.0, seed=3)
    return str(path)


@pytest.fixture
def scene(addon, walk_library):
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = 30, 1.0
    row = sc.video_sprites.libraries.add()
    row.name, row.path, row.count = LIB, walk_library, 300
    return sc


@pytest.fixture
def export(addon, scene):
    mod = module(addon, "scene.spec_from_scene")

    def run(**kw):
        return mod.spec_from_scene(scene, **kw)

    return run


@pytest.fixture
def error_type(addon):
    return module(addon, "core.errors").VideoSpritesError


def make_actor(scene, name, location=(0.0, 0.0, 0.0), start=1, end=60, fixed="START", library=LIB):
    obj = bpy.data.objects.new(name, None)
    scene.collection.objects.link(obj)
    obj.location = location
    s = obj.video_sprites_actor
    s.is_actor, s.library, s.fixed = True, library, fixed
    s.frame_start, s.frame_end = start, end
    return obj


def add(obj, kind, uid=None, **props):
    con = obj.video_sprites_actor.constraints.add()
    con.kind = kind
    con.uid = uid or f"{obj.name}-{kind.lower()}-{len(obj.video_sprites_actor.constraints)}"
    for key, value in props.items():
        setattr(con, key, value)
    return con


def fcurves(obj):
    act = obj.animation_data.action
    if hasattr(act, "fcurves"):
        return act.fcurves
    from bpy_extras import anim_utils
    return anim_utils.action_get_channelbag_for_slot(act, obj.animation_data.action_slot).fcurves


def key_linear(obj, keys):
    """Location keys ``{frame: (x, y, z)}`` with linear interpolation."""
    for frame, loc in keys.items():
        obj.location = loc
        obj.keyframe_insert("location", frame=frame)
    for fc in fcurves(obj):
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"


def parse_with_core(addon, data):
    """Check the exported dict with core's ``resolve_spec``: it must accept it, ids included."""
    resolved = module(addon, "core.spec.resolve").resolve_spec(data)
    assert [os.path.normpath(p) for p in resolved.paths] == sorted({a["library"] for a in data["actors"]})
    spec = resolved.spec
    assert isinstance(spec, module(addon, "core.spec.types").AnimationSpec)
    assert spec.fps == pytest.approx(data["fps"])
    assert [c.id for c in spec.constraints] == [c["id"] for c in data["constraints"]]
    return spec


# --------------------------------------------------------------------------- actors and the top level


def test_actors_anchors_lengths_and_top_level(addon, scene, export, walk_library):
    scene.frame_set(17)
    parent = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(parent)
    parent.location = (10.0, 0.0, 0.0)
    parent.rotation_euler = (0.0, 0.0, math.pi / 2)
    walker = make_actor(scene, "walker", location=(1.0, 2.0, 0.0), start=5, end=64)
    walker.parent = parent
    walker.video_sprites_actor.max_length = 90
    walker.video_sprites_actor.smoothness = 2.5
    # A solve keys delta_location; the anchor is the object's own location even when a delta is left on.
    walker.delta_location = (0.5, 0.0, 0.0)
    fly = make_actor(scene, "fly", location=(-1.0, 3.0, 0.0), start=1, end=30, fixed="END")
    fly.video_sprites_actor.min_length = 20
    key_linear(fly, {1: (0.0, 0.0, 0.0), 31: (-1.0, 3.0, 0.0)})   # at its End (30) it stands at 29/30 of the way
    made = export(seed=7, time_limit=12.5)
    assert made.objects == ("fly", "walker")
    data = made.data
    assert data["time_unit"] == "frames" and data["fps"] == 30.0 and data["seed"] == 7
    assert data["optimizer"] == {"patience": 3000, "time_limit": 12.5}
    assert data["constraints"] == []
    fly_a, walker_a = data["actors"]
    assert fly_a["name"] == "fly" and os.path.samefile(fly_a["library"], walk_library)
    assert os.path.isabs(fly_a["library"])
    assert fly_a["end_frame"] == 30 and "start" not in fly_a and "start_frame" not in fly_a
    assert fly_a["end"] == pytest.approx([-29 / 30, 3.0 * 29 / 30], abs=1e-6)
    assert fly_a["length"] == 30 and fly_a["min_length"] == 20 and "max_length" not in fly_a
    # parent: rotated a quarter turn about Z and moved 10 m along X
    assert walker_a["start"] == pytest.approx([10.0 - 2.0, 1.0], abs=1e-6)
    assert walker_a["start_frame"] == 5 and walker_a["length"] == 60 and walker_a["max_length"] == 90
    assert walker_a["smoothness"] == 2.5
    assert scene.frame_current == 17
    spec = parse_with_core(addon, data)
    assert [a.name for a in spec.actors] == ["fly", "walker"]
    assert spec.actors[1].frame_range == (5, 95)
    # defaults: the scene's seed and patience, no time limit unless one is set
    scene.video_sprites.seed, scene.video_sprites.patience = 4, 250
    again = export().data
    assert again["seed"] == 4 and again["optimizer"] == {"patience": 250}
    scene.video_sprites.start = "reach"
    assert export().data["optimizer"] == {"patience": 250, "init": "reach"}


def test_fps_mismatch_names_actor_and_library(addon, scene, export, error_type):
    make_actor(scene, "hamster")
    scene.render.fps = 24
    with pytest.raises(error_type) as info:
        export()
    msg = str(info.value)
    assert ("the scene runs at 24 fps but library 'walk.sprites' was filmed at 30 fps: set the scene's frame "
            "rate to 30 fps (Output Properties > Format, or Match Frame Rate in the Video Sprites panel)") in msg
    assert info.value.actor == "hamster" and msg.startswith("actor 'hamster'")
    scene.render.fps, scene.render.fps_base = 25, 1.0
    with pytest.raises(error_type, match="runs at 25 fps"):
        export()
    # NTSC's 29.97 is not 30: a frame of drift every 1,000 frames
    scene.render.fps, scene.render.fps_base = 30, 1.001
    with pytest.raises(error_type, match="runs at 29.97 fps"):
        export()
    # the same rate written another way agrees
    scene.render.fps, scene.render.fps_base = 60, 2.0
    assert export().data["fps"] == pytest.approx(30.0)


def test_actor_without_library_or_with_its_folder_deleted(addon, scene, export, error_type, walk_library, tmp_path):
    obj = make_actor(scene, "lost", library="")
    with pytest.raises(error_type, match="actor 'lost' has no sprite library") as info:
        export()
    assert info.value.actor == "lost"
    copy = tmp_path / "copy.sprites"
    shutil.copytree(walk_library, copy)
    row = scene.video_sprites.libraries.add()
    row.name, row.path = "copy", str(copy)
    obj.video_sprites_actor.library = "copy"
    assert export().data["actors"][0]["library"] == os.path.normpath(str(copy))
    shutil.rmtree(copy)
    with pytest.raises(error_type, match="relink it in the Libraries list") as info:
        export()
    assert info.value.actor == "lost"
    bare = tmp_path / "bare.sprites"
    make_motion_library(str(bare), n_sprites=60, transitions=False)
    row.path = str(bare)
    with pytest.raises(error_type, match="has no transitions yet; run Find Transitions"):
        export()


# --------------------------------------------------------------------------- paths


def test_bezier_circle_path_is_sampled_in_world_space_and_closed(addon, scene, export, walk_library):
    walker = make_actor(scene, "walker", location=(3.0, -1.0, 0.0))
    bpy.ops.curve.primitive_bezier_circle_add(radius=2.0, location=(1.0, -1.0, 0.5))
    circle = bpy.context.active_object
    circle.scale = (1.5, 1.5, 1.5)
    add(walker, "PATH", uid="p1", name="Round", curve=circle, window_mode="RANGE", frame_start=10, frame_end=39,
        angle_strength=2.0, distance_strength=500.0, remaining_strength=300.0, tolerance=0.2)
    scene.frame_set(3)
    made = export()
    (path,) = made.data["constraints"]
    assert path["id"] == "p1" and path["type"] == "path" and path["actor"] == "walker"
    assert path["window"] == [10, 40]
    assert (path["angle_strength"], path["distance_strength"], path["remaining_strength"]) == (2.0, 500.0, 300.0)
    assert path["tolerance"] == pytest.approx(0.2)
    pts = np.array(path["points"])
    assert len(pts) == 4 * 12 + 1 and np.allclose(pts[0], pts[-1])      # 48 samples, closed
    radius = np.linalg.norm(pts - [1.0, -1.0], axis=1)
    assert np.allclose(radius, 3.0, rtol=1e-3)     # a 4-point Bezier circle is round to 0.03 %
    assert np.allclose(pts[:-1].mean(axis=0), [1.0, -1.0], atol=1e-6)
    assert made.sources == {"p1": ("walker", "Round", "PATH")}
    assert scene.frame_current == 3
    parse_with_core(addon, made.data)
    # A bevelled curve meshes as a tube; the path is still its centre line.
    circle.data.bevel_depth = 0.05
    bevelled = np.array(export().data["constraints"][0]["points"])
    assert bevelled.shape == pts.shape and np.allclose(bevelled, pts, atol=1e-5)


def nurbs_curve(name, points, order=3):
    data = bpy.data.curves.new(name, type="CURVE")
    data.dimensions = "3D"
    spline = data.splines.new("NURBS")
    spline.points.add(len(points) - 1)
    for p, co in zip(spline.points, points):
        p.co = (*co, 1.0)
    spline.order_u, spline.use_endpoint_u, spline.resolution_u = order, True, 6
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_parented_rotated_nurbs_curve_uses_its_world_matrix(addon, scene, export, walk_library):
    walker = make_actor(scene, "walker")
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.location = (2.0, 1.0, 0.0)
    rig.rotation_euler = (0.0, 0.0, math.radians(30))
    control = [(0.0, 0.0, 0.0), (1.0, 0.5, 0.3), (2.0, -0.5, 0.6), (3.0, 0.0, 0.9)]
    curve = nurbs_curve("Wiggle", control)
    curve.parent = rig
    curve.location = (0.5, 0.0, 0.2)
    add(walker, "PATH", curve=curve)
    pts = np.array(export().data["constraints"][0]["points"])
    # world = parent's matrix @ the curve's own: the sampled local points, moved by hand
    world = (Matrix.Translation((2.0, 1.0, 0.0)) @ Matrix.Rotation(math.radians(30), 4, "Z")
             @ Matrix.Translation((0.5, 0.0, 0.2)))
    ev = curve.evaluated_get(bpy.context.evaluated_depsgraph_get())
    local = [v.co.copy() for v in ev.to_mesh().vertices]
    ev.to_mesh_clear()
    expect = np.array([(world @ v).xy for v in local])
    assert pts.shape == expect.shape and np.allclose(pts, expect, atol=1e-6)
    # endpoint knots: the path starts on the first control point, and is open
    assert pts[0] == pytest.approx(list((world @ Vector(control[0])).xy), abs=1e-6)
    assert pts[-1] == pytest.approx(list((world @ Vector(control[-1])).xy), abs=1e-6)
    parse_with_core(addon, export().data)


def test_animated_curve_is_read_at_the_window_start(addon, scene, export):
    walker = make_actor(scene, "walker", start=1, end=60)
    curve = nurbs_curve("Line", [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0)])
    key_linear(curve, {1: (0.0, 0.0, 0.0), 21: (0.0, 4.0, 0.0)})
    con = add(walker, "PATH", curve=curve)
    assert export().data["constraints"][0]["points"][0] == pytest.approx([0.0, 0.0])
    con.window_mode, con.frame_start, con.frame_end = "RANGE", 11, 29
    assert export().data["constraints"][0]["points"][0] == pytest.approx([0.0, 2.0], abs=1e-6)


def test_several_splines_warn_that_only_the_first_is_used(addon, scene, export):
    walker = make_actor(scene, "walker")
    curve = nurbs_curve("Two", [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 1.0, 0.0)])
    extra = curve.data.splines.new("POLY")
    extra.points.add(1)
    extra.points[0].co, extra.points[1].co = (5.0, 5.0, 0.0, 1.0), (6.0, 5.0, 0.0, 1.0)
    add(walker, "PATH", name="Two Lines", curve=curve)
    made = export()
    pts = np.array(made.data["constraints"][0]["points"])
    assert pts.max() < 2.0 + 1e-6          # nothing of the second spline
    assert made.warnings == ("actor 'walker', constraint 'Two Lines': curve 'Two' has 2 splines; "
                             "only the first is used",)


def test_bad_curves(addon, scene, export, error_type):
    walker = make_actor(scene, "walker")
    bpy.ops.curve.primitive_bezier_circle_add(radius=1.0)
    circle = bpy.context.active_object
    con = add(walker, "PATH", uid="c1", curve=circle)
    bpy.data.objects.remove(circle)
    with pytest.raises(error_type) as info:
        export()
    assert str(info.value) == "actor 'walker', constraint 'Path': its curve was deleted; pick a curve"
    assert (info.value.actor, info.value.constraint_id) == ("walker", "c1")
    # the UI's poll keeps meshes out, a script does not
    mesh_obj = bpy.data.objects.new("Plane", bpy.data.meshes.new("Plane"))
    scene.collection.objects.link(mesh_obj)
    con.curve = mesh_obj
    with pytest.raises(error_type, match="'Plane' is a mesh object, not a curve"):
        export()
    empty = bpy.data.objects.new("Nothing", bpy.data.curves.new("Nothing", type="CURVE"))
    scene.collection.objects.link(empty)
    con.curve = empty
    with pytest.raises(error_type, match="its curve 'Nothing' is empty"):
        export()
    scene.frame_set(9)
    con.curve = nurbs_curve("Pole", [(1.0, 1.0, 0.0), (1.0, 1.0, 1.0), (1.0, 1.0, 2.0)])
    with pytest.raises(error_type, match="curve 'Pole' is vertical") as info:
        export()
    assert info.value.constraint_id == "c1"
    assert scene.frame_current == 9     # sampled at frame 1, put back although it failed
    scene.collection.objects.unlink(con.curve)
    with pytest.raises(error_type, match="its curve 'Pole' is not in this scene"):
        export()


# --------------------------------------------------------------------------- locations


def test_keyframed_empty_becomes_a_track_per_frame(addon, scene, export, walk_library):
    walker = make_actor(scene, "walker", start=1, end=60)
    base = bpy.data.objects.new("Base", None)
    scene.collection.objects.link(base)
    base.location = (10.0, 0.0, 0.0)
    goal = bpy.data.objects.new("Goal", None)
    scene.collection.objects.link(goal)
    goal.parent = base
    key_linear(goal, {1: (0.0, 0.0, 0.0), 11: (1.0, 2.0, 3.0)})
    add(walker, "LOCATION", uid="loc", target=goal, window_mode="RANGE", frame_start=5, frame_end=14,
        strength=50.0, tolerance=0.05)
    made = export()
    (loc,) = made.data["constraints"]
    assert loc["type"] == "location" and loc["window"] == [5, 15] and loc["strength"] == 50.0
    assert loc["tolerance"] == pytest.approx(0.05) and "target" not in loc
    track = np.array(loc["track"])
    assert track[:, 0].tolist() == list(range(5, 15))
    t = np.minimum((track[:, 0] - 1) / 10.0, 1.0)
    assert np.allclose(track[:, 1], 10.0 + t, atol=1e-6) and np.allclose(track[:, 2], 2.0 * t, atol=1e-6)
    parse_with_core(addon, made.data)
    # over frames where it stands still, a fixed target
    walker.video_sprites_actor.constraints[0].frame_start = 20
    walker.video_sprites_actor.constraints[0].frame_end = 29
    loc = export().data["constraints"][0]
    assert "track" not in loc and loc["target"] == pytest.approx([11.0, 2.0], abs=1e-6)


def test_location_target_follows_object_constraints_over_the_actor_frames(addon, scene, export):
    walker = make_actor(scene, "walker", start=3, end=12)
    mover = bpy.data.objects.new("Mover", None)
    scene.collection.objects.link(mover)
    key_linear(mover, {3: (0.0, 0.0, 0.0), 12: (9.0, 0.0, 0.0)})
    goal = bpy.data.objects.new("Goal", None)
    scene.collection.objects.link(goal)
    goal.location = (0.0, 5.0, 0.0)
    copy = goal.constraints.new("COPY_LOCATION")
    copy.target, copy.use_y, copy.use_z = mover, False, False
    add(walker, "LOCATION", target=goal)
    track = np.array(export().data["constraints"][0]["track"])
    assert track[:, 0].tolist() == list(range(3, 13))
    assert np.allclose(track[:, 1], track[:, 0] - 3.0, atol=1e-6) and np.allclose(track[:, 2], 5.0)


def test_location_point_and_removed_target(addon, scene, export, error_type):
    walker = make_actor(scene, "walker")
    con = add(walker, "LOCATION", uid="pt", target_mode="POINT", point=(0.5, -0.25), at_frame=30, strength=3.0)
    (loc,) = export().data["constraints"]
    assert loc == {"id": "pt", "actor": "walker", "type": "location", "strength": 3.0,
                   "tolerance": pytest.approx(0.1), "target": [0.5, -0.25], "at": 30}
    goal = bpy.data.objects.new("Goal", None)
    scene.collection.objects.link(goal)
    con.target_mode, con.target, con.name = "OBJECT", goal, "Reach"
    assert export().data["constraints"][0]["target"] == [0.0, 0.0]
    bpy.data.objects.remove(goal)
    with pytest.raises(error_type) as info:
        export()
    assert str(info.value).startswith("actor 'walker', constraint 'Reach': its target object was deleted")
    assert info.value.constraint_id == "pt"
    con.target_mode, con.at_frame = "POINT", 200
    with pytest.raises(error_type, match="At Frame 200 lies outside the actor's frames 1 to 60"):
        export()


# --------------------------------------------------------------------------- windows


def test_marker_windows_follow_the_marker(addon, scene, export, error_type):
    walker = make_actor(scene, "walker", start=1, end=120)
    marker = scene.timeline_markers.new("stand", frame=20)
    add(walker, "POSE", uid="pose", name="Stand up", tag="standing", window_mode="MARKER", marker="stand",
        duration=1.5, strength=8.0, min_fraction=0.5)
    (pose,) = export().data["constraints"]
    assert pose["window"] == [20, 65]        # 1.5 s at 30 fps
    marker.frame = 50
    assert export().data["constraints"][0]["window"] == [50, 95]
    scene.timeline_markers.remove(marker)
    with pytest.raises(error_type) as info:
        export()
    msg = str(info.value)
    assert msg.startswith("actor 'walker', constraint 'Stand up': its window opens at marker 'stand', which is "
                          "not on the timeline")
    assert info.value.constraint_id == "pose"


def test_windows_outside_the_actor_or_empty_are_refused(addon, scene, export, error_type):
    walker = make_actor(scene, "walker", start=1, end=60)
    con = add(walker, "PATH", curve=nurbs_curve("L", [(0, 0, 0), (1, 0, 0), (2, 0, 0)]), window_mode="RANGE",
              frame_start=50, frame_end=69)
    with pytest.raises(error_type, match=r"its window \(frames 50 to 69\) reaches outside the actor's frames "
                                         "1 to 60"):
        export()
    con.frame_end = 49
    with pytest.raises(error_type, match="is empty"):
        export()
    walker.video_sprites_actor.max_length = 80     # room to grow: the window fits
    con.frame_end = 69                              # inclusive in the panel, half-open in the spec
    assert export().data["constraints"][0]["window"] == [50, 70]


# --------------------------------------------------------------------------- several actors


def test_two_avoiding_actors_and_a_collection(addon, scene, export, error_type, walk_library):
    a = make_actor(scene, "A", location=(0.0, 0.0, 0.0))
    b = make_actor(scene, "B", location=(1.0, 0.0, 0.0))
    add(a, "AVOID", uid="av", other=b, d_min=0.4, strength=100.0)
    made = export()
    assert made.data["constraints"] == [{"id": "av", "type": "collision", "actors": ["A", "B"],
                                         "d_min": pytest.approx(0.4), "strength": 100.0}]
    parse_with_core(addon, made.data)
    crowd = bpy.data.collections.new("Crowd")
    scene.collection.children.link(crowd)
    c = make_actor(scene, "C", location=(2.0, 0.0, 0.0))
    for obj in (a, b, c):
        crowd.objects.link(obj)
    deco = bpy.data.objects.new("Tree", None)   # not an actor: not avoided
    crowd.objects.link(deco)
    con = a.video_sprites_actor.constraints[0]
    con.avoid_mode, con.collection = "COLLECTION", crowd
    assert export().data["constraints"][0]["actors"] == ["A", "B", "C"]
    # exporting A alone brings the actors it avoids
    assert export(objects=[a]).objects == ("A", "B", "C")
    lonely = bpy.data.collections.new("Lonely")
    lonely.objects.link(a)
    con.collection = lonely
    with pytest.raises(error_type, match="collection 'Lonely' holds no other sprite actor") as info:
        export()
    assert info.value.constraint_id == "av"


def test_formation_with_heading_offset(addon, scene, export, walk_library):
    lead = make_actor(scene, "Lead", location=(0.0, 0.0, 0.0))
    wing = make_actor(scene, "Wing", location=(-0.5, 0.3, 0.0))
    add(wing, "FOLLOW", uid="f", name="Left wing", leader=lead, offset=(-0.5, 0.3), offset_frame="HEADING",
        strength=2000.0, tolerance=0.15, window_mode="RANGE", frame_start=10, frame_end=59)
    add(wing, "AVOID", uid="keep", other=lead, d_min=0.3)      # 0.58 m offset: both can hold
    add(wing, "SPEED", uid="s", strength=0.5, enabled=False)
    made = export(objects=[wing])
    assert made.objects == ("Lead", "Wing")        # the leader comes along
    follow, avoid = made.data["constraints"]
    assert follow == {"id": "f", "actor": "Wing", "type": "location", "relative_to": "Lead",
                      "offset": pytest.approx([-0.5, 0.3]), "offset_frame": "heading", "strength": 2000.0,
                      "tolerance": pytest.approx(0.15), "window": [10, 60]}
    assert avoid["actors"] == ["Wing", "Lead"]
    assert made.sources == {"f": ("Wing", "Left wing", "FOLLOW"), "keep": ("Wing", "", "AVOID")}
    spec = parse_with_core(addon, made.data)
    assert spec.constraints[0].relative_to == 0 and spec.constraints[0].offset_frame == "heading"


def test_follow_errors(addon, scene, export, error_type):
    a = make_actor(scene, "A")
    b = make_actor(scene, "B", location=(0.0, 0.2, 0.0))
    con = add(b, "FOLLOW", uid="bf", leader=None)
    with pytest.raises(error_type, match="actor 'B', constraint 'Follow': it has no leader") as info:
        export()
    assert info.value.constraint_id == "bf"
    con.leader = b
    with pytest.raises(error_type, match="an actor cannot follow itself"):
        export()
    con.leader, con.offset = a, (0.0, 0.2)
    back = add(a, "FOLLOW", uid="af", leader=b)
    with pytest.raises(error_type, match=r"a loop \('A' follows 'B' follows 'A'\)"):
        export()
    back.enabled = False
    assert len(export().data["constraints"]) == 1
    add(a, "AVOID", uid="gap", name="Gap", other=b, d_min=0.3)
    with pytest.raises(error_type) as info:
        export()
    assert str(info.value).startswith("actor 'B' follows 'A' at 0.20 m")
    assert "but must keep 0.30 m from it" in str(info.value)
    assert str(info.value).endswith("both cannot hold; lengthen the offset or lower Min Distance")
    assert (info.value.actor, info.value.constraint_id) == ("B", "bf")
    con.offset = (0.0, 0.35)
    assert len(export().data["constraints"]) == 2


# --------------------------------------------------------------------------- poses, lengths, speeds


def test_pose_length_and_speed(addon, scene, export, error_type, walk_library):
    walker = make_actor(scene, "walker", start=1, end=90)
    pose = add(walker, "POSE", uid="p", tag="standing", strength=5.0, min_fraction=0.75, window_mode="RANGE",
               frame_start=30, frame_end=59)
    add(walker, "LENGTH", uid="l", min_length=80, strength=2.0)
    speed = add(walker, "SPEED", uid="s", strength=0.05)
    made = export()
    p, length, s = made.data["constraints"]
    assert p == {"id": "p", "actor": "walker", "type": "frame", "tag": "standing", "strength": 5.0,
                 "min_fraction": pytest.approx(0.75), "window": [30, 60]}
    assert length == {"id": "l", "actor": "walker", "type": "length", "min_length": 80, "strength": 2.0}
    assert s == {"id": "s", "actor": "walker", "type": "speed", "strength": pytest.approx(0.05)}
    speed.reference_speed = 0.4
    assert export().data["constraints"][2]["reference_speed"] == pytest.approx(0.4)
    spec = parse_with_core(addon, export().data)
    assert spec.constraints[0].tags == ("standing",) and spec.constraints[1].min_length == 80
    pose.tag = "jumping"
    with pytest.raises(error_type) as info:
        export()
    assert str(info.value).startswith("actor 'walker', constraint 'Pose': library 'walk.sprites' has no tag "
                                      "'jumping' (its tags: standing)")
    assert info.value.constraint_id == "p"


def test_repeated_ids_stay_unique(addon, scene, export):
    a = make_actor(scene, "A")
    b = make_actor(scene, "B")
    add(a, "SPEED", uid="same")
    add(b, "SPEED", uid="same")      # Shift+D copies the rows with their ids
    made = export()
    ids = [c["id"] for c in made.data["constraints"]]
    assert ids == ["same", "same@B"]
    assert made.sources["same@B"] == ("B", "", "SPEED") and len(made.warnings) == 1
    add(b, "LENGTH", min_length=10).uid = ""      # a row made by a script without an id
    assert export().data["constraints"][2]["id"] == "B:1"


def test_core_accepts_the_exported_ids(addon, scene, export, walk_library):
    walker = make_actor(scene, "walker")
    other = make_actor(scene, "other", location=(1.0, 0.0, 0.0))
    add(walker, "SPEED", uid="fast")
    add(walker, "AVOID", uid="apart", other=other)
    spec = parse_with_core(addon, export().data)
    assert [c.id for c in spec.constraints] == ["fast", "apart"]
