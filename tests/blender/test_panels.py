"""The sidebar panels draw without a window: every property they show exists and every button's
operator is registered, for each state a panel has (no actor, an actor with each kind of
constraint, a solved scene, the tag browser; the render panel unsolved, solved and baked)."""

import importlib

import pytest

import bpy

from motion_library import make_motion_library


class _Props:
    """What ``layout.operator`` returns: accepts only the operator's own properties."""

    def __init__(self, idname):
        module, _, name = idname.partition(".")
        self._rna = getattr(getattr(bpy.ops, module), name).get_rna_type()

    def __setattr__(self, key, value):
        if key != "_rna":
            assert key in self._rna.properties, f"operator {self._rna.identifier} has no property {key!r}"
        object.__setattr__(self, key, value)


class Layout:
    """Records a panel's drawing and checks each ``prop``/``operator``/``template_list`` call."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False
        self.enabled = True
        self.alert = False
        self.scale_y = 1.0

    def _check_prop(self, data, name):
        assert name in data.bl_rna.properties, f"{data.bl_rna.identifier} has no property {name!r}"

    def prop(self, data, name, **kw):
        self._check_prop(data, name)
        self.log.append(("prop", name))

    def prop_search(self, data, name, search_data, search_name, **kw):
        self._check_prop(data, name)
        self._check_prop(search_data, search_name)
        self.log.append(("prop_search", name))

    def operator(self, idname, **kw):
        module, _, name = idname.partition(".")
        assert hasattr(bpy.types, f"{module.upper()}_OT_{name}"), f"no operator {idname}"
        self.log.append(("operator", idname))
        return _Props(idname)

    def menu(self, idname, **kw):
        assert hasattr(bpy.types, idname), f"no menu {idname}"
        self.log.append(("menu", idname))

    def template_list(self, list_type, list_id, data, name, active_data, active_name, **kw):
        assert hasattr(bpy.types, list_type), f"no UIList {list_type}"
        self._check_prop(data, name)
        self._check_prop(active_data, active_name)
        self.log.append(("list", name))

    def template_icon(self, icon_value=0, scale=1.0):
        self.log.append(("icon", icon_value))

    def label(self, text="", icon="NONE"):
        self.log.append(("label", text))

    def icon(self, data):
        return bpy.types.UILayout.icon(data)

    def progress(self, **kw):
        self.log.append(("progress", kw.get("text")))

    def separator(self, **kw):
        pass

    def row(self, **kw):
        return self

    column = box = row


def draw(addon, module, panel):
    cls = getattr(importlib.import_module(f"{addon.__name__}.panels.{module}"), panel)
    if hasattr(cls, "poll") and not cls.poll(bpy.context):
        return None
    log = []
    cls.draw(type("Panel", (), {"layout": Layout(log)})(), bpy.context)
    return log


@pytest.fixture(scope="module")
def library_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("panels") / "walk.sprites"
    make_motion_library(str(path), 400, seed=1)
    return str(path)


def test_panels_draw_in_every_state(addon, library_path):
    scene = bpy.context.scene
    scene.render.fps = 30
    assert "Select a sprite actor to edit it" in [t for k, t in draw(addon, "actor_panel", "VSPRITES_PT_actor")
                                                  if k == "label"]
    assert draw(addon, "actor_panel", "VSPRITES_PT_constraints") is None
    draw(addon, "main_panel", "VSPRITES_PT_main")
    draw(addon, "solve_panel", "VSPRITES_PT_solve")

    importlib.import_module(f"{addon.__name__}.scene.libraries").add_library(scene, library_path)
    assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
    obj = bpy.context.active_object
    log = draw(addon, "actor_panel", "VSPRITES_PT_actor")
    assert ("prop_search", "library") in log
    for kind in ("PATH", "LOCATION", "AVOID", "FOLLOW", "POSE", "LENGTH", "SPEED"):
        assert bpy.ops.video_sprites.constraint_add(kind=kind) == {"FINISHED"}
        row = obj.video_sprites_actor.constraints[obj.video_sprites_actor.active_constraint]
        for mode in ("NONE", "RANGE", "MARKER"):
            row.window_mode = mode
            log = draw(addon, "actor_panel", "VSPRITES_PT_constraints")
            assert ("prop", "kind") in log
        if kind == "LOCATION":
            row.target_mode = "POINT"
            assert ("prop", "point") in draw(addon, "actor_panel", "VSPRITES_PT_constraints")
        if kind == "AVOID":
            row.avoid_mode = "COLLECTION"
            assert ("prop", "collection") in draw(addon, "actor_panel", "VSPRITES_PT_constraints")

    # a solved scene: costs, the reason of an unmet row, the convergence picture
    for _ in range(len(obj.video_sprites_actor.constraints)):
        bpy.ops.video_sprites.constraint_remove()
    assert bpy.ops.video_sprites.add_path(shape="LINE", size=0.5) == {"FINISHED"}
    curve = obj.video_sprites_actor.constraints[0].curve
    # a refused solve: the reason stays in the panel until the next one
    obj.video_sprites_actor.constraints[0].curve = None
    with pytest.raises(RuntimeError):
        bpy.ops.video_sprites.solve()
    labels = [t for k, t in draw(addon, "solve_panel", "VSPRITES_PT_solve") if k == "label"]
    assert any("curve" in t for t in labels), labels

    obj.video_sprites_actor.constraints[0].curve = curve
    scene.video_sprites.patience = 50
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    log = draw(addon, "solve_panel", "VSPRITES_PT_solve")
    assert ("list", "costs") in log and ("operator", "video_sprites.select_constraint") in log
    assert any(k == "icon" for k, _ in log)
    assert any(k == "label" and t.startswith("Total cost") for k, t in log)

    assert bpy.ops.video_sprites.browse_sprites() == {"FINISHED"}
    log = draw(addon, "actor_panel", "VSPRITES_PT_tagging")
    assert ("operator", "video_sprites.tag_range") in log and any(k == "icon" for k, _ in log)


def _labels(log):
    return [t for k, t in log if k == "label"]


def test_render_panel_draws_before_and_after_a_bake(addon, library_path, tmp_path):
    """Unsolved, solved, baked: the panel's bake line says which, and the plate and camera lines
    follow the scene."""
    import cv2
    import numpy as np

    bake = importlib.import_module(f"{addon.__name__}.scene.bake")
    plate = importlib.import_module(f"{addon.__name__}.scene.plate")

    def draw_render():
        # The panel memoizes the bake state (it redraws on every mouse move), but a solve or a
        # bake since the last draw is shown at once, however fast the steps ran.
        log = draw(addon, "render_panel", "VSPRITES_PT_render")
        for needed in (("operator", "video_sprites.bake"), ("prop", "render_engine"), ("prop", "bake_folder"),
                       ("operator", "video_sprites.render_animation"), ("operator", "video_sprites.set_plate")):
            assert needed in log, needed
        labels = _labels(log)
        # the bake box: its title, then the state wrapped over lines, then the Plate box
        state = " ".join(labels[labels.index("Bake") + 1:labels.index("Plate")])
        return state, labels

    scene = bpy.context.scene
    scene.render.fps = 30
    # unsolved: the bake line asks for a solve; no plate, no camera
    state, unsolved = draw_render()
    assert state == "the scene has no solution: solve and bake first", state
    assert "No plate" in unsolved and "No scene camera" in unsolved

    importlib.import_module(f"{addon.__name__}.scene.libraries").add_library(scene, library_path)
    assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
    obj = bpy.context.active_object
    assert bpy.ops.video_sprites.add_path(shape="LINE", size=0.5) == {"FINISHED"}
    scene.video_sprites.patience = 50
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}
    # solved, not baked: the bake line names the actor to bake
    state, solved = draw_render()
    assert state == f"actor {obj.name!r} is not baked: bake first", state
    assert "No plate" in solved

    bake.bake_scene(scene, folder=str(tmp_path / "sprites"))
    png = tmp_path / "plate.png"
    cv2.imwrite(str(png), np.full((36, 64, 3), 128, np.uint8))
    plate.set_plate(scene, str(png))
    cam = bpy.data.objects.new("Shot Camera", bpy.data.cameras.new("Shot Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    # baked: up to date, with the plate's file and the camera named
    state, baked = draw_render()
    assert state == "Baked and up to date", state
    assert "plate.png" in baked and "No plate" not in baked
    assert "Shot Camera" in baked and "No scene camera" not in baked
