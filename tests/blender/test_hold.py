"""A HOLD constraint row (issue 25): the sidebar's row becomes the spec's hold, and the hold wins over a path."""

import importlib

import bpy
import pytest

from motion_library import make_motion_library

LIB = "walk.sprites"


def module(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


@pytest.fixture(scope="module")
def walk_library(tmp_path_factory):
    path = tmp_path_factory.mktemp("hold") / LIB
    make_motion_library(str(path), n_sprites=300, fps=30.0, seed=3)
    return str(path)


@pytest.fixture
def walker(addon, walk_library):
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = 30, 1.0
    lib = sc.video_sprites.libraries.add()
    lib.name, lib.path, lib.count = LIB, walk_library, 300
    obj = bpy.data.objects.new("walker", None)
    sc.collection.objects.link(obj)
    s = obj.video_sprites_actor
    s.is_actor, s.library, s.fixed = True, LIB, "START"
    s.frame_start, s.frame_end = 1, 240
    return obj


def test_hold_then_walk_is_two_rows(addon, walker):
    rows = module(addon, "scene.constraint_rows")
    scene = bpy.context.scene
    hold = rows.add_constraint(walker, "HOLD")
    # A new hold starts as a frame range of its own, 5 cm, strong.
    assert hold.window_mode == "RANGE" and hold.radius == pytest.approx(0.05) and hold.strength == 1000.0
    hold.frame_start, hold.frame_end, hold.radius = 1, 90, 0.04       # hold 3 s
    path = rows.add_constraint(walker, "PATH")                         # then walk the path
    path.curve = rows.make_path_curve(scene.collection, (0.0, 0.0), shape="LINE", size=1.0)
    made = module(addon, "scene.spec_from_scene").spec_from_scene(scene)
    h, p = made.data["constraints"]
    assert h == {"id": hold.uid, "actor": "walker", "type": "hold", "window": [1, 91],
                 "radius": pytest.approx(0.04), "strength": 1000.0}
    assert p["type"] == "path" and "window" not in p
    spec = module(addon, "core.spec.resolve").resolve_spec(made.data).spec
    parsed_hold, parsed_path = spec.constraints
    assert parsed_hold.window == (1, 91) and parsed_hold.radius == pytest.approx(0.04)
    # The hold wins over its frames; the path is walked after it.
    assert parsed_path.window == (91, 241)
    assert "hold wins over path constraint 1" in parsed_hold.note
    # No window chosen: the hold is over the whole actor, and then the path has nothing left.
    hold.window_mode = "NONE"
    data = module(addon, "scene.spec_from_scene").spec_from_scene(scene).data
    assert data["constraints"][0]["window"] == [1, 241]
    err = module(addon, "core.errors").SpecError
    with pytest.raises(err) as info:
        module(addon, "core.spec.resolve").resolve_spec(data)
    assert "covers all of it" in str(info.value) and info.value.constraint_id == hold.uid


class _Layout:
    """Records the properties a draw shows, checking that each exists."""

    def __init__(self):
        self.log = []

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"{data.bl_rna.identifier} has no property {name!r}"
        self.log.append(name)

    def prop_search(self, data, name, *args, **kw):
        self.prop(data, name)

    def row(self, **kw):
        return self

    column = box = row


def test_the_hold_row_draws_its_radius_and_window(addon, walker):
    bpy.context.view_layer.objects.active = walker
    assert bpy.ops.video_sprites.constraint_add(kind="HOLD") == {"FINISHED"}
    row = walker.video_sprites_actor.constraints[-1]
    assert row.kind == "HOLD"
    layout = _Layout()
    module(addon, "panels.actor_panel")._draw_fields(layout, bpy.context, row)
    assert layout.log == ["radius", "strength", "window_mode", "frame_start", "frame_end"]
