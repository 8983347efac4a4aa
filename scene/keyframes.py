"""F-curves of an object on Blender 4.2 and 5.0, and bulk keyframes.

Blender 4.2 keeps an action's F-curves in ``action.fcurves``. From 4.4 on an
action is layered: F-curves live in the *channel bag* of the action slot the
object uses (``bpy_extras.anim_utils``), and 5.0 removed ``action.fcurves``.
Everything here branches on ``hasattr(action, "fcurves")`` so one code path
serves both (see /work/shared/BLENDER-API.md, section 5).

Keys are written in bulk (``keyframe_points.add`` + ``foreach_set``): a live
solve rewrites three curves of 64 actors a few times a second, and one
``keyframe_insert`` per key would take seconds.
"""

import bpy
import numpy as np

__all__ = ["fcurves", "find_fcurve", "set_keys", "clear_keys", "evaluate"]

#: ``FCurve.keyframe_points[].interpolation`` enum values (checked on 4.2 and 5.0)
_CONSTANT, _LINEAR = 0, 1


def _action(obj, create):
    ad = obj.animation_data
    if ad is None:
        if not create:
            return None
        ad = obj.animation_data_create()
    act = ad.action
    if act is None and create:
        act = bpy.data.actions.new(f"{obj.name}Action")
        ad.action = act
    return act


def _slot(obj, act, create):
    """The action slot ``obj`` animates through (5.0), assigning one when asked to."""
    ad = obj.animation_data
    slot = ad.action_slot
    if slot is None and create:
        # A fresh slot rather than the first suitable one: that may animate another object.
        slot = act.slots.new(id_type="OBJECT", name=obj.name)
        ad.action_slot = slot
    return slot


def fcurves(obj, create=False):
    """The F-curve collection that animates ``obj``.

    Parameters
    ----------
    obj : bpy.types.Object
    create : bool
        Make the animation data, action, slot and channel bag when missing.

    Returns
    -------
    bpy_prop_collection or None
        ``action.fcurves`` (4.2) or the slot's channel bag ``fcurves`` (5.0);
        None when ``obj`` has no animation and ``create`` is False.
    """
    act = _action(obj, create)
    if act is None:
        return None
    if hasattr(act, "fcurves"):  # Blender 4.2: legacy actions
        return act.fcurves
    from bpy_extras import anim_utils

    slot = _slot(obj, act, create)
    if slot is None:
        return None
    bag = anim_utils.action_get_channelbag_for_slot(act, slot)
    if bag is None and create:
        bag = anim_utils.action_ensure_channelbag_for_slot(act, slot)
    return None if bag is None else bag.fcurves


def find_fcurve(obj, data_path, index=0, curves=None):
    """The F-curve of ``data_path[index]`` on ``obj``, or None."""
    curves = fcurves(obj) if curves is None else curves
    return None if curves is None else curves.find(data_path, index=index)


def set_keys(obj, data_path, index, frames, values, constant=True, curves=None):
    """Replace the keys of ``data_path[index]`` with one key per frame.

    Parameters
    ----------
    obj : bpy.types.Object
    data_path : str
        e.g. ``"delta_location"`` or ``"video_sprites_actor.sprite"``.
    index : int
        Array index (0 for a scalar property).
    frames, values : array_like, shape (n,)
        Key times (scene frames, increasing) and values.
    constant : bool
        Constant interpolation (hold each value until the next key); else linear.
    curves : bpy_prop_collection, optional
        ``fcurves(obj, create=True)`` when the caller already has it.

    Returns
    -------
    bpy.types.FCurve
    """
    frames = np.asarray(frames, np.float32).ravel()
    values = np.asarray(values, np.float32).ravel()
    if frames.shape != values.shape:
        raise ValueError(f"{data_path}[{index}]: {frames.size} frames but {values.size} values")
    curves = fcurves(obj, create=True) if curves is None else curves
    fc = curves.find(data_path, index=index)
    if fc is None:
        fc = curves.new(data_path, index=index)
    points = fc.keyframe_points
    n = frames.size
    # Reusing the points when the count is unchanged (the live solve's usual case)
    # avoids freeing and reallocating the curve's key array on every update.
    if len(points) != n:
        points.clear()
        points.add(n)
    if n:
        co = np.empty((n, 2), np.float32)
        co[:, 0] = frames
        co[:, 1] = values
        points.foreach_set("co", co.ravel())
        points.foreach_set("interpolation", np.full(n, _CONSTANT if constant else _LINEAR, np.int32))
    # update() sorts the keys and recomputes Bezier handles. Constant keys already in
    # order need neither (handles are neither evaluated nor drawn between constant
    # keys), and skipping it saves a fifth of a live update.
    if not (constant and (n < 2 or bool(np.all(frames[1:] > frames[:-1])))):
        fc.update()
    return fc


def clear_keys(obj, data_path, curves=None):
    """Remove every F-curve of ``data_path`` (all indices) from ``obj``; returns how many."""
    curves = fcurves(obj) if curves is None else curves
    if curves is None:
        return 0
    doomed = [fc for fc in curves if fc.data_path == data_path]
    for fc in doomed:
        curves.remove(fc)
    return len(doomed)


def evaluate(obj, data_path, index, frame, default, curves=None):
    """The value of ``data_path[index]``'s F-curve at ``frame``, or ``default`` without one."""
    fc = find_fcurve(obj, data_path, index, curves)
    if fc is None or fc.mute or not len(fc.keyframe_points):
        return default
    return fc.evaluate(frame)
