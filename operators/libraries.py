"""The scene's Libraries list: add an existing library folder, remove a row,
relink a row whose folder moved, and match the scene's frame rate to a library.

Rows only point at folders: removing a row leaves the files on disk, and a
relinked row keeps its name, so the actors that use it keep working. Every
folder is checked by opening it as a library before the list changes
(:func:`scene.libraries.add_library`, :func:`scene.libraries.open_library`);
a wrong one is refused with the reason and the list stays as it was.
"""

import os

import bpy
from bpy.props import IntProperty, StringProperty

from ..core.errors import VideoSpritesError
from ..scene import frame_rate
from ..scene.libraries import add_library, library_abspath, library_item, open_library, remove_library, stored_path
from ._report import reports_errors


def _row(context, index):
    """``(index, row)`` for ``index``, the active row when it is negative; raises VideoSpritesError."""
    settings = context.scene.video_sprites
    if index < 0:
        index = settings.active_library
    if not 0 <= index < len(settings.libraries):
        raise VideoSpritesError("no sprite library is selected in the Libraries list")
    return index, settings.libraries[index]


def _has_rows(cls, context):
    settings = context.scene.video_sprites
    if not 0 <= settings.active_library < len(settings.libraries):
        cls.poll_message_set("The Libraries list is empty" if not settings.libraries
                             else "Select a row of the Libraries list")
        return False
    return True


def _chosen_folder(op):
    if not op.directory:
        raise VideoSpritesError("choose a sprite library folder (the folder that holds manifest.json)")
    return os.path.normpath(os.path.abspath(bpy.path.abspath(op.directory)))


class VIDEO_SPRITES_OT_add_library(bpy.types.Operator):
    """Add an existing sprite library folder to the scene's Libraries list"""

    bl_idname = "video_sprites.add_library"
    bl_label = "Add Library"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(name="Library Folder", subtype="DIR_PATH", options={"SKIP_SAVE"},
                              description="A sprite library folder (it holds manifest.json)")
    filter_folder: bpy.props.BoolProperty(default=True, options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        if context.scene is None:
            cls.poll_message_set("No scene")
            return False
        return True

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reports_errors(prefix=lambda op: f"cannot add {op.directory or 'the folder'}")
    def execute(self, context):
        scene = context.scene
        folder = _chosen_folder(self)
        before = {library_abspath(item) for item in scene.video_sprites.libraries}
        item = add_library(scene, folder)
        if folder in before:
            self.report({"INFO"}, f"{folder} is already listed as {item.name!r}; selected it")
        else:
            self.report({"INFO"}, f"added library {item.name!r} ({item.count} sprites)")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_remove_library(bpy.types.Operator):
    """Take the library off the scene's list (its folder and files stay on disk)"""

    bl_idname = "video_sprites.remove_library"
    bl_label = "Remove Library"
    bl_options = {"REGISTER", "UNDO"}

    index: IntProperty(name="Row", default=-1, description="Row to remove; -1 is the active row",
                       options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return _has_rows(cls, context)

    @reports_errors
    def execute(self, context):
        scene = context.scene
        index, item = _row(context, self.index)
        users = [obj.name for obj in scene.objects
                 if obj.video_sprites_actor.is_actor and obj.video_sprites_actor.library == item.name]
        name = remove_library(scene, index)
        if users:
            self.report({"WARNING"}, f"removed {name!r} from the list; actors still use it: {', '.join(users)}")
        else:
            self.report({"INFO"}, f"removed {name!r} from the list; its files stay on disk")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_relink_library(bpy.types.Operator):
    """Point the library row at another folder (the library was moved); the row keeps its name"""

    bl_idname = "video_sprites.relink_library"
    bl_label = "Relink Library"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(name="Library Folder", subtype="DIR_PATH", options={"SKIP_SAVE"},
                              description="Where the library is now (the folder that holds manifest.json)")
    filter_folder: bpy.props.BoolProperty(default=True, options={"HIDDEN"})
    index: IntProperty(name="Row", default=-1, description="Row to relink; -1 is the active row",
                       options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return _has_rows(cls, context)

    @reports_errors
    def invoke(self, context, event):
        _, item = _row(context, self.index)
        # Start the browser near the old place, which is often next to the new one.
        old = library_abspath(item)
        parent = os.path.dirname(old) if old else ""
        if parent and os.path.isdir(parent):
            self.directory = parent + os.sep
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reports_errors(prefix=lambda op: f"cannot relink to {op.directory or 'the folder'}")
    def execute(self, context):
        settings = context.scene.video_sprites
        index, item = _row(context, self.index)
        folder = _chosen_folder(self)
        for k, other in enumerate(settings.libraries):
            if k != index and library_abspath(other) == folder:
                raise VideoSpritesError(f"{folder} is already listed as {other.name!r}")
        lib = open_library(folder)
        item.path = stored_path(folder)
        item.count = len(lib)
        settings.active_library = index
        self.report({"INFO"}, f"library {item.name!r} now reads {folder} ({item.count} sprites)")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_match_frame_rate(bpy.types.Operator):
    """Set the scene's frame rate to the library's, so scene frames and footage frames agree"""

    bl_idname = "video_sprites.match_frame_rate"
    bl_label = "Match Frame Rate"
    bl_options = {"REGISTER", "UNDO"}

    library: StringProperty(name="Library", options={"SKIP_SAVE"},
                            description="Name of a listed library; empty is the active one")

    @classmethod
    def poll(cls, context):
        return _has_rows(cls, context)

    @reports_errors
    def execute(self, context):
        scene = context.scene
        if self.library:
            item = library_item(scene, self.library)
            if item is None:
                raise VideoSpritesError(f"no library named {self.library!r} is listed on the scene")
        else:
            _, item = _row(context, -1)
        path = library_abspath(item)
        if not path or not os.path.isdir(path):
            raise VideoSpritesError(f"the folder of library {item.name!r} ({path or 'not set'}) is gone; "
                                    "relink it in the Libraries list", path=path)
        fps = open_library(path).fps
        whole, base = frame_rate.render_rate(fps)
        render = scene.render
        before = render.fps / render.fps_base
        render.fps, render.fps_base = whole, base
        self.report({"INFO"}, f"scene frame rate {before:.6g} -> {fps:.6g} fps (library {item.name!r})")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_add_library, VIDEO_SPRITES_OT_remove_library, VIDEO_SPRITES_OT_relink_library,
           VIDEO_SPRITES_OT_match_frame_rate)
