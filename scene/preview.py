"""The viewport preview: each actor shows its current sprite.

A solve keyframes ``video_sprites_actor.sprite`` with constant interpolation;
after every frame change a persistent ``frame_change_post`` handler writes that
sprite into each actor's preview image (:func:`.actors.show_sprite`, which skips
actors whose sprite did not change). Generated images are not saved with the
.blend, so a ``load_post`` handler shows the right sprites again after opening
a file.

The handler must never raise (Blender would print a traceback on every frame):
an actor whose library is not listed or whose folder is gone is skipped, with
one console line per library and session.
"""

import os

import bpy
from bpy.app.handlers import persistent

from ..core.errors import VideoSpritesError
from . import actors, keyframes
from .libraries import library_abspath, library_item, open_library

__all__ = ["register", "unregister", "refresh", "refresh_left", "current_sprite", "SPRITE_PATH"]

#: the data path a solve keyframes
SPRITE_PATH = "video_sprites_actor.sprite"

_warned = set()


def current_sprite(obj, frame):
    """The sprite ``obj`` shows at ``frame``: its F-curve's value there, else the property."""
    default = obj.video_sprites_actor.sprite
    # The F-curve rather than the property: right after a solve rewrote the keys the
    # property still holds the value of the last evaluation.
    return int(round(keyframes.evaluate(obj, SPRITE_PATH, 0, frame, default)))


def _warn_once(key, message):
    if key not in _warned:
        _warned.add(key)
        print(f"Video Sprites: {message}")


def _library(scene, name, opened):
    """The opened core Library of row ``name``, or None (warned once) when it cannot be had."""
    if name in opened:
        return opened[name]
    lib = None
    item = library_item(scene, name)
    if item is None:
        _warn_once(("unlisted", name), f"library {name!r} is not listed on the scene; its actors are not previewed")
    else:
        path = library_abspath(item)
        if not path or not os.path.isdir(path):
            _warn_once(("gone", path), f"the folder of library {name!r} ({path or 'not set'}) is gone; "
                                       "relink it in the Libraries list")
        else:
            try:
                lib = open_library(path)
            except VideoSpritesError as err:
                _warn_once(("bad", path), f"library {name!r} cannot be previewed: {err}")
    opened[name] = lib
    return lib


def refresh(scene, objects=None, limit=None, left=None):
    """Show each actor's sprite at the scene's current frame now.

    Parameters
    ----------
    scene : bpy.types.Scene
    objects : iterable of bpy.types.Object, optional
        The actors to refresh; all of the scene's by default.
    limit : int, optional
        Write at most this many preview images (each costs Blender about a
        quarter of a millisecond at 128 x 128); the actors not reached are
        added to ``left``. A live solve spreads a crowd's images over its
        next timer ticks this way, so no single update stalls the viewport.
    left : set of str, optional
        Receives the names of the actors not reached (needed with ``limit``).

    Returns
    -------
    int
        How many preview images were rewritten.
    """
    frame = scene.frame_current_final
    opened = {}
    written = 0
    for obj in actors.actor_objects(scene) if objects is None else objects:
        settings = obj.video_sprites_actor
        if not settings.library:
            continue
        if limit is not None and written >= limit:
            left.add(obj.name)
            continue
        lib = _library(scene, settings.library, opened)
        if lib is None or len(lib) == 0:
            continue
        sprite = min(max(current_sprite(obj, frame), 0), len(lib) - 1)
        written += actors.show_sprite(obj, lib, sprite)
        if left is not None:
            left.discard(obj.name)
    return written


def refresh_left(scene, left, limit):
    """Refresh up to ``limit`` of the actors named in ``left`` (see :func:`refresh`); the set shrinks."""
    objects = [scene.objects[n] for n in sorted(left) if n in scene.objects]
    left.intersection_update(o.name for o in objects)
    return refresh(scene, objects, limit=limit, left=left)


def _refresh_quietly(scene):
    try:
        refresh(scene)
    except Exception as err:  # a handler that raises prints a traceback on every frame
        _warn_once(("error", type(err).__name__, str(err)), f"preview failed: {err}")


@persistent
def video_sprites_frame_change(scene, depsgraph=None):
    _refresh_quietly(scene)


@persistent
def video_sprites_load(*_args):
    # The preview images of a loaded file are blank: show every scene's sprites anew.
    actors.forget_shown()
    _warned.clear()
    for scene in bpy.data.scenes:
        _refresh_quietly(scene)


@persistent
def video_sprites_undo(*_args):
    # Undo and redo restore the sprite keys but not the pixels on show.
    actors.forget_shown()
    for scene in bpy.data.scenes:
        _refresh_quietly(scene)


_HANDLERS = ((bpy.app.handlers.frame_change_post, video_sprites_frame_change),
             (bpy.app.handlers.load_post, video_sprites_load),
             (bpy.app.handlers.undo_post, video_sprites_undo),
             (bpy.app.handlers.redo_post, video_sprites_undo))


def register():
    for handlers, fn in _HANDLERS:
        # A reload of the add-on brings new function objects: drop the old ones by name.
        for h in [h for h in handlers if getattr(h, "__name__", None) == fn.__name__
                  and getattr(h, "__module__", None) == fn.__module__]:
            handlers.remove(h)
        handlers.append(fn)


def unregister():
    for handlers, fn in _HANDLERS:
        for h in [h for h in handlers if getattr(h, "__name__", None) == fn.__name__
                  and getattr(h, "__module__", None) == fn.__module__]:
            handlers.remove(h)
    actors.forget_shown()
