"""The tagging tool's sprite browser: a scrubbable strip of a library's sprites.

``WindowManager.video_sprites_browser`` holds which library is browsed and the
sprite on show; changing the sprite redraws the image ``VS Sprite Browser``
(:func:`core.pictures.sprite_sheet.sprite_strip`), which the panel shows as a preview
and an Image Editor can show full size.
"""

import numpy as np

from ..core.errors import VideoSpritesError
from ..core.pictures.sprite_sheet import sprite_strip
from . import images, libraries

__all__ = ["BROWSER_IMAGE", "browsed_library", "show_sprite"]

BROWSER_IMAGE = "VS Sprite Browser"


def browsed_library(context, state):
    """``(row, Library)`` that ``state`` browses; raises VideoSpritesError."""
    item = libraries.library_item(context.scene, state.library)
    if item is None:
        raise VideoSpritesError(f"no library {state.library!r} on the scene to browse; pick one")
    return item, libraries.open_library(libraries.library_abspath(item))


def show_sprite(context, state):
    """Redraw the browser image for ``state.sprite``; returns the image, or None when there is nothing to show."""
    try:
        _, lib = browsed_library(context, state)
    except VideoSpritesError:
        return None
    n = len(lib)
    if n == 0:
        return None
    sprite = min(state.sprite, n - 1)
    tagged = None
    members = lib.tags.get(state.tag)
    if members is not None:
        tagged = np.zeros(n, bool)
        tagged[members] = True
    strip = sprite_strip(lib.rgba, sprite, count=7, tagged=tagged, source_frame=lib.source_frame)
    image = images.rgba_to_image(BROWSER_IMAGE, strip)
    if image.preview is not None:
        image.preview.reload()
    # Written through the RNA setters only when they differ: this runs inside an update callback.
    source = int(lib.source_frame[sprite])
    if state.source_frame != source:
        state.source_frame = source
    here = ", ".join(sorted(k for k, v in lib.tags.items() if np.any(np.asarray(v) == sprite))) or "none"
    if state.tags_here != here:
        state.tags_here = here
    if state.image_name != image.name:
        state.image_name = image.name
    return image
