"""Tagging tool: browse a library's sprites and tag a range of them as a pose group.

Frame (pose) constraints ask for sprites of a tag. The browser shows the
sprite under a slider with its neighbours (``scene.browser``); Mark From / Mark
To take the source frame on show, and Tag Range adds every sprite cut from
those footage frames (mirrored copies too) to the tag, in ``LIBRARY/tags.json``.
"""

import bpy
from bpy.props import BoolProperty, EnumProperty

from ..core.errors import VideoSpritesError
from ..core.io.tags import tag_frames, untag
from ..scene import browser, images, libraries
from ._report import reports_errors


def _poll_browsing(cls, context):
    state = context.window_manager.video_sprites_browser
    if libraries.library_item(context.scene, state.library) is None:
        cls.poll_message_set("Browse a library first")
        return False
    return True


class VIDEO_SPRITES_OT_browse_sprites(bpy.types.Operator):
    """Browse the sprites of the active actor's library (or the active library) to tag poses"""

    bl_idname = "video_sprites.browse_sprites"
    bl_label = "Browse Sprites"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        if not context.scene.video_sprites.libraries:
            cls.poll_message_set("The scene lists no sprite library")
            return False
        return True

    @reports_errors
    def execute(self, context):
        state = context.window_manager.video_sprites_browser
        obj = context.active_object
        name = obj.video_sprites_actor.library if obj is not None and obj.video_sprites_actor.is_actor else ""
        if not name:
            name = libraries.active_library(context)[0].name
        state.library = name
        _, lib = browser.browsed_library(context, state)
        if state.sprite >= len(lib):
            state.sprite = 0
        image = browser.show_sprite(context, state)
        if image is not None and not images.show_image(context, image):
            self.report({"INFO"}, f"drag Sprite to scrub; an Image Editor shows {image.name!r} full size")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_browser_mark(bpy.types.Operator):
    """Take the source frame of the sprite on show as the start or end of the range to tag"""

    bl_idname = "video_sprites.browser_mark"
    bl_label = "Mark"
    bl_options = {"REGISTER"}

    which: EnumProperty(items=(("START", "From", ""), ("END", "To", "")))

    @classmethod
    def poll(cls, context):
        return _poll_browsing(cls, context)

    def execute(self, context):
        state = context.window_manager.video_sprites_browser
        if state.source_frame < 0:
            browser.show_sprite(context, state)
        if self.which == "START":
            state.range_start = state.source_frame
            state.range_end = max(state.range_end, state.source_frame)
        else:
            state.range_end = state.source_frame
            state.range_start = min(state.range_start, state.source_frame)
        return {"FINISHED"}


class VIDEO_SPRITES_OT_tag_range(bpy.types.Operator):
    """Add the sprites of the marked footage frames to the tag (or take them out of it)"""

    bl_idname = "video_sprites.tag_range"
    bl_label = "Tag Range"
    bl_options = {"REGISTER"}

    remove: BoolProperty(name="Remove", default=False, description="Take the range out of the tag instead")

    @classmethod
    def poll(cls, context):
        return _poll_browsing(cls, context)

    @reports_errors
    def execute(self, context):
        state = context.window_manager.video_sprites_browser
        a, b = state.range_start, state.range_end
        item, _ = browser.browsed_library(context, state)
        path = libraries.library_abspath(item)
        if b < a:
            raise VideoSpritesError(f"the range {a}-{b} ends before it starts; mark From and To again")
        if self.remove:
            left = untag(path, state.tag, [(a, b)])
            message = f"took frames {a}-{b} out of tag {state.tag!r}: {left} sprites left"
        else:
            added, total = tag_frames(path, state.tag, [(a, b)])
            message = f"tagged {added} more sprites {state.tag!r} (frames {a}-{b}); {total} in all"
        browser.show_sprite(context, state)
        self.report({"INFO"}, message)
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_browse_sprites, VIDEO_SPRITES_OT_browser_mark, VIDEO_SPRITES_OT_tag_range)
