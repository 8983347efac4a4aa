"""A solution in the scene: solved tracks as keyframes, the stored solution and its costs.

The object's own ``location`` stays the artist's anchor (the start position
for a fixed start, the end position for a fixed end). A solve keyframes
``delta_location`` x and y (the solved ground position minus the anchor) and
``video_sprites_actor.sprite``, one constant key per output frame, so moving
the object moves the anchor and a re-solve follows it.

The live solve calls :func:`apply_tracks` a few times a second with up to 64
actors, so it writes keys in bulk (:mod:`.keyframes`) and refreshes only the
preview images whose sprite changed. The finished solution is kept in the
.blend: its JSON in a Text datablock, its cost rows in
``scene.video_sprites.costs`` for the panel, its convergence plot as a packed
image.
"""

import json

import bpy
import numpy as np

from ..core.errors import VideoSpritesError
from ..core.io.solution_file import Solution, validate_track
from ..core.pictures.plot import convergence_plot
from . import actors, keyframes, preview
from .images import rgba_to_image

__all__ = ["apply_tracks", "store_solution", "stored_solution", "stored_spec_parts", "clear_solution",
           "SOLUTION_TEXT", "CONVERGENCE_IMAGE", "SPEC_PARTS_PROP"]

SOLUTION_TEXT = "VS Solution"
CONVERGENCE_IMAGE = "VS Convergence"
#: custom property of the solution's Text datablock: the pieces of the spec it was solved for
#: (``scene.solve.spec_parts``, JSON), so that ``animate`` can tell a current solution from a stale one
SPEC_PARTS_PROP = "video_sprites_spec_parts"


def _checked(track):
    """``(name, frames, sprites, positions)`` of a track, or VideoSpritesError naming the actor."""
    name = str(track.name)
    return (name, *validate_track(name, track.frames, track.sprites, track.positions))


def apply_tracks(scene, tracks, previous=None, image_limit=None, left=None):
    """Keyframe solved tracks onto the scene's actors and show their current sprites.

    Parameters
    ----------
    scene : bpy.types.Scene
    tracks : iterable
        Objects with ``name``, ``frames`` (int, (n,), consecutive scene frames),
        ``sprites`` (int, (n,)) and ``positions`` (float, (n, 2), metres on the
        ground), e.g. :class:`core.io.solution_file.ActorSolution`. Each goes to the
        actor object of that name; tracks without one are skipped (the artist
        may have deleted an actor while the solve ran).
    previous : dict, optional
        What the caller applied last, name -> (frames, sprites, positions);
        tracks equal to their entry are skipped and the dict is updated. A
        live solve keeps one per run: between two updates most actors of a
        crowd did not change.
    image_limit : int, optional
        Rewrite at most this many preview images now; the other actors' names go
        into ``left`` for :func:`.preview.refresh_left` (see :func:`.preview.refresh`).
    left : set of str, optional

    Returns
    -------
    list of bpy.types.Object
        The actors that were keyed.

    Raises
    ------
    VideoSpritesError
        Naming the actor, for a malformed track
        (:func:`core.io.solution_file.validate_track`); nothing is keyed then.
    """
    checked = [_checked(t) for t in tracks]
    keyed = []
    frame = scene.frame_current
    for name, frames, sprites, positions in checked:
        obj = scene.objects.get(name)
        if obj is None or not obj.video_sprites_actor.is_actor:
            continue
        if previous is not None:
            last = previous.get(name)
            if (last is not None and np.array_equal(last[0], frames) and np.array_equal(last[1], sprites)
                    and np.array_equal(last[2], positions)):
                continue
            previous[name] = (frames, sprites, positions)
        # The keys hold the offset from where the object stands (its anchor), in the parent's
        # space where delta_location lives; the height stays the object's.
        anchor = actors.anchor_world(obj)
        world = np.column_stack([positions - anchor[:2], np.zeros(len(positions))])
        delta = world @ np.linalg.inv(actors.delta_to_world(obj)).T
        curves = keyframes.fcurves(obj, create=True)
        keyframes.set_keys(obj, "delta_location", 0, frames, delta[:, 0], curves=curves)
        keyframes.set_keys(obj, "delta_location", 1, frames, delta[:, 1], curves=curves)
        if obj.parent is not None:  # a tilted parent turns ground offsets into local z too
            keyframes.set_keys(obj, "delta_location", 2, frames, delta[:, 2], curves=curves)
        keyframes.set_keys(obj, preview.SPRITE_PATH, 0, frames, sprites, curves=curves)
        # Blender 4.2 does not re-evaluate an action whose keys were rewritten in place
        # (foreach_set on an unchanged key count): without the tag, frames show the old track.
        obj.animation_data.action.update_tag()
        if len(frames):
            # What the new keys say at the current frame, written now: the viewport
            # shows the update without waiting for a frame change.
            k = int(np.clip(np.searchsorted(frames, frame, side="right") - 1, 0, len(frames) - 1))
            obj.delta_location[0], obj.delta_location[1] = delta[k, :2]
            if obj.parent is not None:
                obj.delta_location[2] = delta[k, 2]
            obj.video_sprites_actor.sprite = int(sprites[k])
        obj.video_sprites_actor.solved = True
        keyed.append(obj)
    if keyed:
        preview.refresh(scene, keyed, limit=image_limit, left=left)
    return keyed


def _cost_name(row, sources):
    uid = row.get("id")
    if uid is not None and uid in sources:
        obj_name, con_name, _ = sources[uid]
        return f"{con_name} ({obj_name})"
    kind = str(row.get("type", "cost"))
    who = ", ".join(str(a) for a in row.get("actors", ()))
    return f"{kind} of {who}" if who else kind


def _store_costs(settings, rows, sources):
    settings.costs.clear()
    for row in rows:
        item = settings.costs.add()
        uid = row.get("id")
        item.name = _cost_name(row, sources)
        item.kind = str(row.get("type", ""))
        item.uid = "" if uid is None else str(uid)
        item.actors = ", ".join(str(a) for a in row.get("actors", ()))
        item.cost = float(row.get("cost", 0.0))
        item.unmet = bool(row.get("unmet", False))
        item.reason = str(row.get("reason", "") or "")
    settings.active_cost = 0


def _store_plot(settings, history):
    name = settings.convergence_image or CONVERGENCE_IMAGE
    image = rgba_to_image(name, convergence_plot(history))
    # A generated image's pixels are not saved with the .blend unless packed, and an
    # image nothing uses is not saved at all.
    image.pack()
    image.use_fake_user = True
    if image.preview is not None:  # the panel shows the preview, which would keep the last solve's curve
        image.preview.reload()
    settings.convergence_image = image.name
    return image


#: counts writes and clears of stored solutions: a panel that memoizes what depends on them
#: (``scene.bake.bake_state_for_panel``) reads it afresh when this moves
generation = 0


def _changed():
    global generation
    generation += 1


def store_solution(scene, solution, sources=None, spec_parts=None):
    """Keep ``solution`` in the .blend: JSON text, cost rows, convergence plot.

    Parameters
    ----------
    scene : bpy.types.Scene
    solution : core.io.solution_file.Solution
    sources : dict, optional
        Constraint id -> ``(object name, constraint name, kind)`` (from
        ``spec_from_scene``), naming the cost rows after the constraints in the UI.
    spec_parts : dict, optional
        The pieces of the spec it solves (``scene.solve.spec_parts``), kept on
        the text; without them (a solution loaded from a file) the solution
        never counts as current for the scene (:func:`stored_spec_parts`).

    Returns
    -------
    bpy.types.Text
        The text datablock holding the JSON.
    """
    _changed()
    sources = sources or {}
    data = solution.to_dict()
    text_json = json.dumps(data, indent=1)
    settings = scene.video_sprites
    name = settings.solution_text or SOLUTION_TEXT
    text = bpy.data.texts.get(name)
    if text is None:
        text = bpy.data.texts.new(name)
    text.from_string(text_json)
    if spec_parts is not None:
        text[SPEC_PARTS_PROP] = json.dumps(spec_parts, sort_keys=True)
    elif SPEC_PARTS_PROP in text:
        del text[SPEC_PARTS_PROP]  # the old pieces describe the old solution, not this one
    settings.solution_text = text.name
    _store_costs(settings, data.get("costs", ()), sources)
    total = data.get("total_cost")
    settings.total_cost = -1.0 if total is None else float(total)  # -1: the panel's "no cost"
    settings.solve_stopped = str((getattr(solution, "stats", None) or {}).get("stopped") or "")
    history = data.get("history") or []
    if len(history):
        _store_plot(settings, history)
    return text


def stored_solution(scene):
    """The solution stored by :func:`store_solution`, or None.

    Raises
    ------
    VideoSpritesError
        When the text datablock holds no valid solution (e.g. edited by hand).
    """
    name = scene.video_sprites.solution_text
    text = bpy.data.texts.get(name) if name else None
    if text is None:
        return None
    try:
        data = json.loads(text.as_string())
    except ValueError as err:
        raise VideoSpritesError(f"the stored solution (text {text.name!r}) is not valid JSON: {err}") from None
    return Solution.from_dict(data, source=f"text {text.name!r}")


def stored_spec_parts(scene):
    """The spec pieces stored with the scene's solution (:func:`store_solution`), or None.

    None when there is no stored solution, or it was stored without them
    (loaded from a file, or solved by a version of the add-on that did not
    keep them), or they do not read (edited by hand).
    """
    name = scene.video_sprites.solution_text
    text = bpy.data.texts.get(name) if name else None
    if text is None or SPEC_PARTS_PROP not in text:
        return None
    try:
        parts = json.loads(str(text[SPEC_PARTS_PROP]))
    except ValueError:
        return None
    return parts if isinstance(parts, dict) else None


def clear_solution(scene, objects=None):
    """Remove the solved keys from ``objects`` (all actors by default) and mark them unsolved."""
    _changed()
    for obj in actors.actor_objects(scene) if objects is None else objects:
        curves = keyframes.fcurves(obj)
        keyframes.clear_keys(obj, "delta_location", curves)
        keyframes.clear_keys(obj, preview.SPRITE_PATH, curves)
        obj.delta_location[0] = obj.delta_location[1] = 0.0
        obj.video_sprites_actor.solved = False
