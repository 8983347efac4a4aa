"""Sprite materials: footage shown unshaded, transparent by its alpha; the baked one an image sequence.

Emission from the texture's colour, mixed with a Transparent BSDF by its
alpha (straight, as the bake writes it): the footage is already lit, so scene
lights must not shade it twice, and where the sprite is transparent the plate
(or an actor behind) shows. The texture is an image *sequence*: its image user
maps scene frame ``F`` to file ``F - frame_start + 1`` (BLENDER-API.md,
section 1), so nothing of the add-on is needed to render it. ``CLIP``
extension keeps the opposite edge from bleeding into a sprite's border.
"""

import bpy

__all__ = ["unshaded_sprite", "sequence_material", "sequence_node", "BAKED_NODE"]

#: name of the baked material's image-sequence node
BAKED_NODE = "VS Baked Sequence"


def sequence_node(material):
    """The image-sequence node of a baked material, or None."""
    tree = material.node_tree if material is not None else None
    return tree.nodes.get(BAKED_NODE) if tree is not None else None


def unshaded_sprite(mat, image, node_name, shadow_method="NONE"):
    """Rebuild ``mat``'s nodes: ``image`` as emission, transparent by its alpha; returns the texture node.

    The preview material (one sprite, rewritten live) and the baked one (an
    image sequence) are this same shader.
    """
    if mat.node_tree is None:  # Blender 4.2; 5.0 makes the tree at once and deprecates use_nodes
        mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    tex = nodes.new("ShaderNodeTexImage")
    tex.name = tex.label = node_name
    tex.image = image
    tex.extension = "CLIP"
    tex.interpolation = "Linear"
    tex.location = (-500, 0)
    emission = nodes.new("ShaderNodeEmission")
    emission.location = (-200, -120)
    transparent = nodes.new("ShaderNodeBsdfTransparent")
    transparent.location = (-200, 80)
    mix = nodes.new("ShaderNodeMixShader")
    mix.location = (50, 0)
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (280, 0)
    links.new(tex.outputs["Color"], emission.inputs["Color"])
    links.new(tex.outputs["Alpha"], mix.inputs["Fac"])
    links.new(transparent.outputs[0], mix.inputs[1])
    links.new(emission.outputs[0], mix.inputs[2])
    links.new(mix.outputs[0], out.inputs["Surface"])
    # EEVEE and the material preview show alpha only when blended, sorted per object by its
    # origin's distance (docs/render.md); 4.2 and 5.0 keep blend_method in sync with it.
    if hasattr(mat, "surface_render_method"):
        mat.surface_render_method = "BLENDED"
    else:
        mat.blend_method = "BLEND"
    if hasattr(mat, "shadow_method"):  # gone in 5.0
        mat.shadow_method = shadow_method
    mat.use_backface_culling = False
    return tex


def sequence_material(name, image, first_frame, count):
    """Make (or rebuild) material ``name`` showing ``image`` as a sequence from ``first_frame``.

    Parameters
    ----------
    name : str
    image : bpy.types.Image
        Source ``SEQUENCE``, loaded from the first file.
    first_frame : int
        Scene frame of the first file.
    count : int
        Number of files.

    Returns
    -------
    bpy.types.Material
    """
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    tex = unshaded_sprite(mat, image, BAKED_NODE)
    user = tex.image_user
    # Loading a sequence reads frame_duration as 1 (the length is not detected): set it here.
    user.frame_start = int(first_frame)
    user.frame_duration = int(count)
    user.frame_offset = 0
    user.use_cyclic = False
    user.use_auto_refresh = True
    return mat
