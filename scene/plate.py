"""The background plate: sprites rendered on a transparent film, laid over an image or a movie.

The film is transparent, and the compositor lays the render over the plate
with Alpha Over (the render is premultiplied, as Alpha Over expects by
default). Blender 5.0 keeps the compositor in a node group
(``scene.compositing_node_group``, output through a Group Output node); 4.2 in
``scene.node_tree`` once ``scene.use_nodes`` is set, output through a
Composite node (see /work/shared/BLENDER-API.md, section 3).

The plate always passes a Scale node set to the render size, so it fills the
frame at any resolution percentage; a plate whose size differs from the
render's is scaled to cover the frame (cropped where the aspects differ) and
:func:`set_plate` says so.

Optionally the ground (z = 0) is a Cycles shadow catcher, for shadows of the
scene's own 3D objects: its pass multiplies the plate before the render is
laid over it. (EEVEE has no shadow catcher: the ground would render opaque
grey, so :func:`.render.configure_render` hides it from EEVEE renders; see
docs/render.md.)

Every node and object made here is named ``VS ...``; rebuilding removes only
those, so an artist's own compositor nodes stay (but the output is ours).
"""

import os

import bpy

from ..core.errors import VideoSpritesError
from .libraries import stored_path

__all__ = ["set_plate", "clear_plate", "plate_image", "set_shadow_catcher", "shadow_catcher", "rebuild",
           "PLATE_NODE", "GROUND_OBJECT", "COMPOSITOR_GROUP"]

PLATE_NODE = "VS Plate"
GROUND_OBJECT = "VS Ground"
COMPOSITOR_GROUP = "VS Compositor"
_PREFIX = "VS "
_IS_5 = bpy.app.version >= (5, 0, 0)
_MOVIE_EXT = {".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".ogv"}


def _tree(scene, create):
    """The scene's compositor node tree (made when ``create``), or None."""
    if _IS_5:
        tree = scene.compositing_node_group
        if tree is None and create:
            tree = bpy.data.node_groups.new(COMPOSITOR_GROUP, "CompositorNodeTree")
            tree.interface.new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
            scene.compositing_node_group = tree
        return tree
    if create and not scene.use_nodes:
        scene.use_nodes = True
    return scene.node_tree if scene.use_nodes else None


def _output(tree):
    """The node whose first input is the composited image (Group Output on 5.0, Composite on 4.2)."""
    kind = "NodeGroupOutput" if _IS_5 else "CompositorNodeComposite"
    for node in tree.nodes:
        if node.bl_idname == kind:
            return node
    node = tree.nodes.new(kind)
    node.location = (600, 0)
    return node


def plate_image(scene):
    """The image the plate node shows, or None."""
    tree = _tree(scene, False)
    node = tree.nodes.get(PLATE_NODE) if tree is not None else None
    return getattr(node, "image", None)


def shadow_catcher(scene):
    """True when the ground shadow catcher is on."""
    obj = bpy.data.objects.get(GROUND_OBJECT)
    return obj is not None and obj.name in scene.objects and obj.is_shadow_catcher


def _scale_node(tree):
    node = tree.nodes.new("CompositorNodeScale")
    if _IS_5:
        node.inputs["Type"].default_value = "Render Size"
        node.inputs["Frame Type"].default_value = "Crop"
    else:
        node.space = "RENDER_SIZE"
        node.frame_method = "CROP"
    return node


def _multiply_node(tree):
    """A colour multiply: ``(node, input A, input B, output)``."""
    if _IS_5:
        node = tree.nodes.new("ShaderNodeMix")
        node.data_type = "RGBA"
        node.blend_type = "MULTIPLY"
        node.inputs["Factor"].default_value = 1.0
        return node, node.inputs["A"], node.inputs["B"], node.outputs["Result"]
    node = tree.nodes.new("CompositorNodeMixRGB")
    node.blend_type = "MULTIPLY"
    node.inputs[0].default_value = 1.0
    return node, node.inputs[1], node.inputs[2], node.outputs["Image"]


def _alpha_over(tree):
    """Alpha Over: ``(node, background input, foreground input)``."""
    node = tree.nodes.new("CompositorNodeAlphaOver")
    if _IS_5:
        return node, node.inputs["Background"], node.inputs["Foreground"]
    return node, node.inputs[1], node.inputs[2]


def rebuild(scene):
    """Rebuild the compositor for the scene's plate, catcher and engine (after the engine changed)."""
    if _tree(scene, False) is not None:
        _rebuild(scene, plate_image(scene), shadow_catcher(scene))


def _rebuild(scene, image, catcher):
    """Replace our nodes with: plate -> scale (-> x shadow catcher) -> alpha over render -> output."""
    # Render Layers has the shadow catcher pass only under Cycles.
    catcher = catcher and scene.render.engine == "CYCLES"
    tree = _tree(scene, True)
    for node in [n for n in tree.nodes if n.name.startswith(_PREFIX)]:
        tree.nodes.remove(node)
    nodes, links = tree.nodes, tree.links
    rl = nodes.new("CompositorNodeRLayers")
    rl.name = rl.label = "VS Render Layers"
    rl.scene = scene
    rl.location = (-400, 200)
    out = _output(tree)
    if image is None:
        links.new(rl.outputs["Image"], out.inputs[0])
        return tree
    plate = nodes.new("CompositorNodeImage")
    plate.name = plate.label = PLATE_NODE
    plate.image = image
    plate.location = (-600, -150)
    if image.source in {"MOVIE", "SEQUENCE"}:
        plate.frame_start = scene.frame_start
        plate.frame_duration = max(int(image.frame_duration), 1)
        plate.use_auto_refresh = True
    scale = _scale_node(tree)
    scale.name = scale.label = "VS Plate Scale"
    scale.location = (-400, -150)
    links.new(plate.outputs["Image"], scale.inputs["Image"])
    background = scale.outputs["Image"]
    if catcher:
        mult, a, b, res = _multiply_node(tree)
        mult.name = mult.label = "VS Shadow Catcher"
        mult.location = (-150, -150)
        links.new(background, a)
        links.new(rl.outputs["Shadow Catcher"], b)
        background = res
    over, bg, fg = _alpha_over(tree)
    over.name = over.label = "VS Over Plate"
    over.location = (150, 0)
    links.new(background, bg)
    links.new(rl.outputs["Image"], fg)
    links.new(over.outputs["Image"], out.inputs[0])
    return tree


def _load(path):
    abspath = os.path.normpath(os.path.abspath(bpy.path.abspath(os.fspath(path))))
    if not os.path.isfile(abspath):
        raise VideoSpritesError(f"plate {abspath}: no such file", path=abspath)
    try:
        image = bpy.data.images.load(abspath, check_existing=True)
    except RuntimeError as err:
        raise VideoSpritesError(f"plate {abspath}: not an image or movie Blender can read ({err})",
                                path=abspath) from None
    if os.path.splitext(abspath)[1].lower() in _MOVIE_EXT:
        image.source = "MOVIE"
    w, h = image.size
    if w == 0 or h == 0:
        bpy.data.images.remove(image)
        raise VideoSpritesError(f"plate {abspath}: not an image or movie Blender can read", path=abspath)
    image.filepath = stored_path(abspath)
    return image


def set_plate(scene, path):
    """Show ``path`` (an image or a movie) behind the sprites in the final render.

    Parameters
    ----------
    scene : bpy.types.Scene
    path : str
        Image (PNG, JPEG, EXR ...) or movie file; ``//`` relative allowed. Stored
        relative to the .blend once it is saved.

    Returns
    -------
    list of str
        Warnings: the plate's size differs from the render's (it is fitted).

    Raises
    ------
    VideoSpritesError
        A missing or unreadable file; the scene is not changed then.
    """
    image = _load(path)
    warnings = []
    r = scene.render
    w, h = image.size
    if (w, h) != (r.resolution_x, r.resolution_y):
        warnings.append(f"the plate {os.path.basename(image.filepath)} is {w}x{h} but the render is "
                        f"{r.resolution_x}x{r.resolution_y}: it is scaled to fill the frame"
                        + (" and cropped where the shapes differ" if w * r.resolution_y != h * r.resolution_x
                           else ""))
    old = plate_image(scene)
    r.film_transparent = True
    r.use_compositing = True
    _rebuild(scene, image, shadow_catcher(scene))
    if old is not None and old != image and old.users == 0:
        bpy.data.images.remove(old)
    return warnings


def clear_plate(scene):
    """Take the plate away (the render is composited alone; the film stays transparent)."""
    old = plate_image(scene)
    if _tree(scene, False) is not None:
        _rebuild(scene, None, shadow_catcher(scene))
    if old is not None and old.users == 0:
        bpy.data.images.remove(old)


def _ground_size(scene):
    from .actors import actor_objects

    far = [max(abs(o.location.x), abs(o.location.y)) for o in actor_objects(scene)]
    return 2.0 * max([20.0] + [4.0 * d for d in far])


def set_shadow_catcher(scene, enabled):
    """Make the ground (z = 0) a Cycles shadow catcher, or take it away.

    On: a plane ``VS Ground`` at z = 0 (large enough for the actors), marked as
    shadow catcher, and its pass multiplies the plate; the engine becomes
    Cycles (the only one with a shadow catcher). Shadows need the
    scene's own lights and 3D objects; sprites themselves cast none (their
    contact shadow is baked). The ground hides the rows of a sprite below its
    feet (the part of the contact shadow in front of it).

    Returns
    -------
    bpy.types.Object or None
        The ground plane when enabled.
    """
    obj = bpy.data.objects.get(GROUND_OBJECT)
    view_layer = scene.view_layers[0]
    if not enabled:
        if obj is not None:
            mesh = obj.data
            bpy.data.objects.remove(obj)
            if mesh is not None and mesh.users == 0:
                bpy.data.meshes.remove(mesh)
        if hasattr(view_layer, "cycles"):
            view_layer.cycles.use_pass_shadow_catcher = False
        if _tree(scene, False) is not None:
            _rebuild(scene, plate_image(scene), False)
        return None
    if obj is None:
        half = 0.5 * _ground_size(scene)
        mesh = bpy.data.meshes.new(GROUND_OBJECT)
        mesh.from_pydata([(-half, -half, 0.0), (half, -half, 0.0), (half, half, 0.0), (-half, half, 0.0)], [],
                         [(0, 1, 2, 3)])
        mesh.update()
        obj = bpy.data.objects.new(GROUND_OBJECT, mesh)
    if obj.name not in scene.collection.all_objects:
        scene.collection.objects.link(obj)
    obj.is_shadow_catcher = True
    obj.hide_select = True
    obj.hide_render = False
    scene.render.engine = "CYCLES"
    if hasattr(view_layer, "cycles"):
        view_layer.cycles.use_pass_shadow_catcher = True
    scene.render.film_transparent = True
    _rebuild(scene, plate_image(scene), True)
    return obj
