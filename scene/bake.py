"""Bake a solved scene: every actor's sprites as an image sequence on its plane.

Per actor with a stored solution, :func:`core.playback.bake.stage_actor` writes the
composited sprites (the contact shadow under each) as ``FOLDER/<actor>/0001.png
...``; once every actor is staged they are swapped in together, so a failure
or a cancel leaves every folder and the scene as they were. Then each plane
shows its sequence through an object-linked material slot (the mesh keeps the
preview material underneath, :func:`unbake` brings it back), and is hidden
(``hide_render``, ``hide_viewport``, constant keys) outside its frames, where
the sequence has no image. The solve's ``delta_location`` keys move it and
its Locked Track faces the camera (a top-down actor lies flat and has none;
its shadow is in the same raster, on the ground under it), so a baked .blend renders with neither the
add-on's handlers nor its drivers: only images (relative paths) and keys.

The folder is the scene's Bake Folder setting (``//sprites``, beside the
.blend, unless the artist picks another; :func:`scene_bake_folder`), for the
Bake button and ``animate`` alike.

The work is split for the background operator: :func:`plan_bake` reads the
scene (main thread), :func:`run_bake` writes files (any thread, no bpy),
:func:`apply_bake` updates the scene (main thread).
"""

import os
import time
from dataclasses import dataclass

import bpy

from ..core.errors import VideoSpritesError
from ..core.io.atomic import probe_writable
from ..core.playback.bake import read_bake, stage_actor, track_digest
from ..core.progress import check_cancel
from . import actors, keyframes, materials
from . import apply_solution as solution_store
from .apply_solution import stored_solution
from .libraries import actor_library, stored_path

__all__ = ["bake_scene", "bake_state", "plan_bake", "run_bake", "apply_bake", "unbake", "baked_folder",
           "scene_bake_folder", "bake_root", "BakePlan", "DEFAULT_FOLDER"]

#: the Bake Folder setting's default (``properties.py``), and the folder when the setting is blank
DEFAULT_FOLDER = "//sprites"
_HIDE_PATHS = ("hide_render", "hide_viewport")


@dataclass
class BakePlan:
    """One actor's bake: what to write where (plain data, safe to hand to a worker thread)."""

    object_name: str
    track: object  # core.io.solution_file.ActorSolution
    library: object  # core.io.library.Library
    folder: str
    dissolve: bool = False  # cross-dissolve each jump over one frame


def _material_name(obj):
    return f"VS Baked {obj.name}"


def _folder_abspath(folder):
    folder = os.fspath(folder)
    if folder.startswith("//") and not bpy.data.filepath:
        raise VideoSpritesError(f"the bake folder {folder} is relative to the .blend, which is not saved yet; "
                                "save the .blend first (the images are stored beside it) or pick a folder")
    return os.path.normpath(os.path.abspath(bpy.path.abspath(folder)))


def scene_bake_folder(scene):
    """The folder a bake of ``scene`` writes into, as set: its Bake Folder (``//sprites`` when blank)."""
    return scene.video_sprites.bake_folder or DEFAULT_FOLDER


def _check_parent(root):
    parent = os.path.dirname(root)
    if not os.path.isdir(root) and not os.path.isdir(parent):
        raise VideoSpritesError(f"cannot bake into {root}: folder {parent} does not exist", path=root)


def bake_root(scene, folder=None):
    """The absolute folder a bake of ``scene`` writes into, checked before anything is solved or written.

    Parameters
    ----------
    scene : bpy.types.Scene
    folder : str, optional
        Default :func:`scene_bake_folder`.

    Raises
    ------
    VideoSpritesError
        A folder relative to an unsaved .blend, one whose parent does not
        exist, or one nothing can be written into.
    """
    root = _folder_abspath(scene_bake_folder(scene) if folder is None else folder)
    _check_parent(root)
    where = root if os.path.isdir(root) else os.path.dirname(root)
    try:
        probe_writable(where)
    except OSError as err:
        raise VideoSpritesError(f"cannot bake into {root}: {where} is not writable ({err.strerror})",
                                path=root) from None
    return root


def _solved_actors(scene, objects):
    solution = stored_solution(scene)
    if solution is None:
        raise VideoSpritesError("the scene has no solution to bake: solve first")
    chosen = None if objects is None else {o.name for o in objects}
    out = []
    for track in solution.actors:
        obj = scene.objects.get(track.name)
        if obj is None or not obj.video_sprites_actor.is_actor:
            continue
        if chosen is not None and obj.name not in chosen:
            continue
        out.append((obj, track))
    if not out:
        raise VideoSpritesError("no sprite actor of the scene has a stored solution: solve first")
    return out


def plan_bake(scene, objects=None, folder=None):
    """What :func:`run_bake` should write: one :class:`BakePlan` per solved actor.

    ``folder`` defaults to the scene's Bake Folder (:func:`scene_bake_folder`).

    Raises
    ------
    VideoSpritesError
        No stored solution ("solve first"), an actor whose library cannot be
        opened (naming the actor), a folder relative to an unsaved .blend or
        whose parent does not exist.
    """
    root = _folder_abspath(scene_bake_folder(scene) if folder is None else folder)
    plans = []
    for obj, track in _solved_actors(scene, objects):
        _item, library = actor_library(obj, scene=scene)
        plans.append(BakePlan(obj.name, track, library, os.path.join(root, bpy.path.clean_name(obj.name)),
                              bool(scene.video_sprites.dissolve_jumps)))
    _check_parent(root)
    return plans


def run_bake(plans, progress=None, cancel=None):
    """Write every plan's sequence: all staged first, then swapped in together. No bpy.

    Returns
    -------
    list of core.playback.bake.BakeRecord
        In plan order.
    """
    if not plans:
        return []
    root = os.path.dirname(plans[0].folder)
    made_root = False
    if not os.path.isdir(root):
        try:
            os.mkdir(root)
        except OSError as err:
            raise VideoSpritesError(f"cannot make the bake folder {root}: {err.strerror}", path=root) from None
        made_root = True
    staged = []
    try:
        n = len(plans)
        for k, plan in enumerate(plans):
            sub = None if progress is None else \
                (lambda f, msg="", k=k: progress((k + f) / n, msg))
            staged.append(stage_actor(plan.track, plan.library, plan.folder, sub, cancel, plan.dissolve))
        check_cancel(cancel)
        return [s.commit() for s in staged]
    except BaseException:
        for s in staged:
            s.discard()
        if made_root and not os.listdir(root):
            os.rmdir(root)
        raise


def _set_hidden_outside(obj, first, last):
    """Constant keys: hidden before ``first`` and after ``last``, shown between."""
    curves = keyframes.fcurves(obj, create=True)
    frames = [first - 1, first, last + 1]
    values = [1.0, 0.0, 1.0]
    for path in _HIDE_PATHS:
        keyframes.set_keys(obj, path, 0, frames, values, curves=curves)


def _load_sequence(obj, record):
    name = _material_name(obj)
    image = bpy.data.images.get(name)
    path = record.first_path
    if image is not None:
        bpy.data.images.remove(image)
    image = bpy.data.images.load(path, check_existing=False)
    image.name = name
    image.source = "SEQUENCE"
    image.alpha_mode = "STRAIGHT"
    image.filepath = stored_path(path)
    return image


def apply_bake(scene, plans, records):
    """Show each record's sequence on its actor, hidden outside its frames, and mark it baked."""
    _changed()
    objs = []
    for plan, record in zip(plans, records):
        obj = scene.objects.get(plan.object_name)
        if obj is None:  # deleted while the bake ran: its files stay for a later bake
            continue
        image = _load_sequence(obj, record)
        mat = materials.sequence_material(_material_name(obj), image, record.first_frame, record.count)
        if not obj.material_slots:
            obj.data.materials.append(None)
        slot = obj.material_slots[0]
        # An object-linked slot: the mesh keeps its preview material for unbake().
        slot.link = "OBJECT"
        slot.material = mat
        _set_hidden_outside(obj, record.first_frame, record.first_frame + record.count - 1)
        obj.video_sprites_actor.baked = True
        objs.append(obj)
    return objs


def bake_scene(scene, objects=None, folder=None, progress=None, cancel=None):
    """Bake every solved actor of ``scene`` (or of ``objects``) into ``folder/<actor name>/``.

    Parameters
    ----------
    scene : bpy.types.Scene
    objects : iterable of bpy.types.Object, optional
        Actors to bake; every actor with a stored solution by default.
    folder : str, optional
        ``//`` relative to the .blend (which must then be saved) or absolute;
        default the scene's Bake Folder (:func:`scene_bake_folder`).
    progress, cancel : callable, optional
        See :mod:`core.progress`.

    Returns
    -------
    list of core.playback.bake.BakeRecord

    Raises
    ------
    VideoSpritesError
        See :func:`plan_bake` and :func:`core.playback.bake.stage_actor`; nothing
        changes on disk or in the scene then, nor when cancelled.
    """
    plans = plan_bake(scene, objects, folder)
    records = run_bake(plans, progress, cancel)
    apply_bake(scene, plans, records)
    return records


def unbake(scene, objects=None):
    """Show the preview material again on ``objects`` (all actors by default); the files stay."""
    _changed()
    for obj in actors.actor_objects(scene) if objects is None else objects:
        if obj.material_slots and obj.material_slots[0].link == "OBJECT":
            obj.material_slots[0].material = None
            obj.material_slots[0].link = "DATA"
        curves = keyframes.fcurves(obj)
        for path in _HIDE_PATHS:
            keyframes.clear_keys(obj, path, curves)
        obj.hide_render = obj.hide_viewport = False
        obj.video_sprites_actor.baked = False


def baked_folder(obj):
    """The absolute folder of the sequence ``obj`` shows, or None when it shows none."""
    if not obj.material_slots:
        return None
    node = materials.sequence_node(obj.material_slots[0].material)
    image = getattr(node, "image", None)
    if image is None or not image.filepath:
        return None
    return os.path.dirname(os.path.normpath(bpy.path.abspath(image.filepath)))


def bake_state(scene):
    """None when every solved actor is baked, up to date and its images exist; else why not.

    Returns
    -------
    str or None
        e.g. "the scene has no solution: solve and bake first", "actor 'walker'
        is not baked: bake first", "actor 'walker': the baked images (...) are
        missing or moved; bake again", "actor 'walker' was solved again since
        its bake: bake again".
    """
    try:
        solution = stored_solution(scene)
    except VideoSpritesError as err:
        return str(err)
    if solution is None:
        return "the scene has no solution: solve and bake first"
    found = 0
    for track in solution.actors:
        obj = scene.objects.get(track.name)
        if obj is None or not obj.video_sprites_actor.is_actor:
            continue
        found += 1
        name = obj.name
        if not obj.video_sprites_actor.baked:
            return f"actor {name!r} is not baked: bake first"
        folder = baked_folder(obj)
        if folder is None:
            return f"actor {name!r} is marked baked but its material shows no baked sequence: bake again"
        try:
            record = read_bake(folder)
        except VideoSpritesError as err:
            return f"actor {name!r}: {err}; bake again"
        missing = [f for f in record.files if not os.path.isfile(os.path.join(folder, f))] if record else []
        if record is None or missing:
            return (f"actor {name!r}: the baked images in {folder} are missing or moved "
                    f"({missing[0] if missing else 'bake.json'} is not there); bake again or put them back")
        if record.digest != track_digest(track.sprites, track.frames):
            return f"actor {name!r} was solved again since its bake: bake again"
        if record.dissolve != bool(scene.video_sprites.dissolve_jumps):
            return (f"actor {name!r} was baked {'with' if record.dissolve else 'without'} Dissolve Jumps, "
                    "which is now " + ("off" if record.dissolve else "on") + ": bake again")
    if not found:
        return "no sprite actor of the scene has a stored solution: solve and bake first"
    return None


_state_memo = {}
#: counts bakes and unbakes (see bake_state_for_panel)
_generation = 0


def _changed():
    global _generation
    _generation += 1


def bake_state_for_panel(scene, max_age=1.0):
    """:func:`bake_state`, recomputed at most every ``max_age`` seconds per scene.

    The panel redraws on every mouse move; reading the stored solution and
    the bake folders each time would make the sidebar sluggish on big scenes.
    A solve, bake or unbake since the last reading makes it read afresh at
    once, so the panel never shows the state from before them.
    """
    now = time.monotonic()
    token = (_generation, solution_store.generation)
    hit = _state_memo.get(scene.name)
    if hit is None or now - hit[0] > max_age or hit[1] != token:
        hit = (now, token, bake_state(scene))
        _state_memo[scene.name] = hit
    return hit[2]
