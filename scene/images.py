"""numpy RGBA <-> ``bpy.data.images``, and showing an image in an editor.

Blender stores an image's rows bottom first, as floats in [0, 1]; core's
arrays are top row first, uint8. Everything that crosses goes through here.
"""

import os

import bpy
import numpy as np

from ..core.io.library import transitions_dir
from ..core.transitions.find import STRUCTURE_PNG

__all__ = ["write_rgba", "rgba_to_image", "image_to_rgba", "load_image_file", "show_image", "load_structure_image",
           "STRUCTURE_IMAGE"]


def write_rgba(image, rgba):
    """Write ``rgba`` (H, W, 4) uint8, top row first, into ``image``, resizing it when needed."""
    rgba = np.asarray(rgba)
    h, w = rgba.shape[:2]
    if tuple(image.size) != (w, h):
        image.scale(w, h)
    px = rgba[::-1].astype(np.float32)
    px *= np.float32(1.0 / 255.0)
    image.pixels.foreach_set(px.ravel())
    image.update()
    return image

#: name prefix of the picture of a library's transitions (``"VS Transitions <library folder>"``)
STRUCTURE_IMAGE = "VS Transitions"


def rgba_to_image(name, rgba):
    """Write ``rgba`` (H, W, 4) uint8, top row first, into image ``name`` (made or resized as needed)."""
    h, w = np.shape(rgba)[:2]
    image = bpy.data.images.get(name)
    if image is None:
        image = bpy.data.images.new(name, width=w, height=h, alpha=True)
    return write_rgba(image, rgba)


def image_to_rgba(image):
    """The pixels of ``image`` as (H, W, 4) uint8, top row first."""
    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    return (np.clip(px.reshape(h, w, 4)[::-1], 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def load_image_file(path, name):
    """Load ``path`` as image ``name``, reloading it when that image already shows this file."""
    image = bpy.data.images.get(name)
    if image is not None and os.path.normpath(bpy.path.abspath(image.filepath)) == os.path.normpath(path):
        image.reload()
        return image
    if image is not None:
        bpy.data.images.remove(image)
    image = bpy.data.images.load(path, check_existing=False)
    image.name = name
    return image


def show_image(context, image):
    """Show ``image`` in the first open Image Editor; False when there is none."""
    screen = getattr(context, "screen", None)
    for area in screen.areas if screen else ():
        if area.type == "IMAGE_EDITOR":
            area.spaces.active.image = image
            area.tag_redraw()
            return True
    return False


def load_structure_image(library_path):
    """Load (or reload) the picture ``LIBRARY/transitions/structure.png`` as an image, one per library."""
    path = os.path.join(transitions_dir(library_path), STRUCTURE_PNG)
    return load_image_file(path, f"{STRUCTURE_IMAGE} {os.path.basename(os.path.normpath(library_path))}")
