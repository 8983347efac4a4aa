"""The scene's list of sprite libraries (``Scene.video_sprites.libraries``).

Rows hold a name and a folder; actors refer to a row by name. Folders are
stored relative to the .blend (``//``) once it is saved, so a project folder
can move as a whole. Opened libraries are cached per folder (their arrays are
memory maps) and reopened when the manifest changes on disk.
"""

import os

import bpy

from ..core.errors import VideoSpritesError
from ..core.io.library import load_library
from ..core.io.transition_store import has_transitions

__all__ = ["library_item", "library_abspath", "stored_path", "active_library", "add_library", "remove_library",
           "open_library", "actor_library", "forget_cache", "relative_paths", "footage_library", "register", "unregister"]

_cache = {}


def library_item(scene, name):
    """The row named ``name``, or None."""
    for item in scene.video_sprites.libraries:
        if item.name == name:
            return item
    return None


def library_abspath(item):
    """The row's folder as an absolute, normalized path ('' when unset)."""
    if not item.path:
        return ""
    return os.path.normpath(bpy.path.abspath(item.path))


def stored_path(path):
    """How to store ``path``: relative to the .blend (``//...``) once the file is saved."""
    path = os.path.normpath(os.path.abspath(bpy.path.abspath(path)))
    if bpy.data.filepath:
        try:
            return bpy.path.relpath(path)
        except ValueError:  # another drive on Windows
            return path
    return path


def active_library(context):
    """``(row, absolute folder)`` of the scene's active library.

    Raises
    ------
    VideoSpritesError
        When no row is active or it has no folder.
    """
    settings = context.scene.video_sprites
    if not 0 <= settings.active_library < len(settings.libraries):
        raise VideoSpritesError("no sprite library is active; import footage or add a library folder first")
    item = settings.libraries[settings.active_library]
    path = library_abspath(item)
    if not path:
        raise VideoSpritesError(f"sprite library {item.name!r} has no folder set")
    return item, path


def _unique_name(scene, base):
    names = {lib.name for lib in scene.video_sprites.libraries}
    if base not in names:
        return base
    k = 2
    while f"{base}.{k:03d}" in names:
        k += 1
    return f"{base}.{k:03d}"


def add_library(scene, path, count=None):
    """List the library at ``path`` on the scene (or find its row) and make it active.

    The folder is checked by opening it, so a wrong folder is refused with the
    reason and the list stays as it was.

    Returns
    -------
    VSPRITES_PG_library
    """
    path = os.path.normpath(os.path.abspath(bpy.path.abspath(path)))
    if count is None:
        count = len(open_library(path))
    libs = scene.video_sprites.libraries
    for i, item in enumerate(libs):
        if library_abspath(item) == path:
            item.count = count
            scene.video_sprites.active_library = i
            return item
    item = libs.add()
    item.name = _unique_name(scene, os.path.basename(path))
    item.path = stored_path(path)
    item.count = count
    scene.video_sprites.active_library = len(libs) - 1
    return item


def remove_library(scene, index):
    """Take row ``index`` off the list (the folder on disk stays); returns its name."""
    libs = scene.video_sprites.libraries
    if not 0 <= index < len(libs):
        raise VideoSpritesError(f"no sprite library at row {index}")
    name = libs[index].name
    libs.remove(index)
    settings = scene.video_sprites
    settings.active_library = min(settings.active_library, max(len(libs) - 1, 0))
    return name


def open_library(path):
    """The core :class:`~core.io.library.Library` at ``path``, opened once and cached.

    Reopened when its ``manifest.json`` or ``tags.json`` changed since.
    """
    path = os.path.normpath(os.path.abspath(path))

    def stamp(name):
        try:
            return os.stat(os.path.join(path, name)).st_mtime_ns
        except OSError:
            return None

    key = (stamp("manifest.json"), stamp("tags.json"))
    hit = _cache.get(path)
    if hit is not None and hit[0] == key and key[0] is not None:
        return hit[1]
    lib = load_library(path)
    _cache[path] = (key, lib)
    return lib


def forget_cache():
    """Drop the opened libraries (memory maps close when nothing else holds them)."""
    _cache.clear()


def actor_library(obj, need_transitions=False, scene=None):
    """``(row, Library)`` of the actor ``obj``.

    Raises
    ------
    VideoSpritesError
        Naming the actor: no library chosen, a name not on the scene's list,
        a folder that moved or was deleted, or (``need_transitions``) a library
        without transitions.
    """
    settings = obj.video_sprites_actor
    scene = bpy.context.scene if scene is None else scene
    if not settings.library:
        raise VideoSpritesError(f"actor {obj.name!r} has no sprite library: choose one in its Actor panel",
                                actor=obj.name)
    item = library_item(scene, settings.library)
    if item is None:
        raise VideoSpritesError(f"actor {obj.name!r}: library {settings.library!r} is not listed on the scene; "
                                "add its folder to the Libraries list or choose another", actor=obj.name)
    path = library_abspath(item)
    if not path or not os.path.isdir(path):
        raise VideoSpritesError(f"actor {obj.name!r}: the folder of library {item.name!r} ({path or 'not set'}) "
                                "is gone; relink it in the Libraries list (Relink) or import the footage again",
                                actor=obj.name, path=path)
    try:
        lib = open_library(path)
    except VideoSpritesError as err:
        raise VideoSpritesError(f"actor {obj.name!r}: {err}", actor=obj.name, path=path) from None
    if need_transitions:
        if not has_transitions(lib):
            raise VideoSpritesError(f"actor {obj.name!r}: library {item.name!r} has no transitions yet; "
                                    "run Find Transitions on it", actor=obj.name, path=path)
    return item, lib


def footage_library(scene):
    """The opened library of the scene's first actor that has one, else the active library.

    Where the footage's background and camera come from.
    """
    for obj in sorted(scene.objects, key=lambda o: o.name):
        settings = getattr(obj, "video_sprites_actor", None)
        if settings is None or not settings.is_actor:
            continue
        try:
            return actor_library(obj, scene=scene)[1]
        except VideoSpritesError:
            continue
    settings = scene.video_sprites
    if 0 <= settings.active_library < len(settings.libraries):
        return open_library(library_abspath(settings.libraries[settings.active_library]))
    raise VideoSpritesError("no sprite library to take the footage's background or camera from")


def relative_paths(scene, blend_path):
    """Store every library row of ``scene`` relative to ``blend_path``'s folder (``//...``).

    Rows added before the .blend was first saved hold absolute folders;
    Blender's own relative remap does not reach add-on properties.
    """
    folder = os.path.dirname(os.path.abspath(blend_path))
    for item in scene.video_sprites.libraries:
        path = library_abspath(item)
        if not path:
            continue
        try:
            rel = os.path.relpath(path, folder)
        except ValueError:  # another drive on Windows
            continue
        item.path = "//" + rel.replace(os.sep, "/")


@bpy.app.handlers.persistent
def _save_pre(filepath, *_):
    if not filepath:
        return
    for scene in bpy.data.scenes:
        if hasattr(scene, "video_sprites"):
            relative_paths(scene, filepath)


def register():
    if _save_pre not in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.append(_save_pre)


def unregister():
    while _save_pre in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(_save_pre)
