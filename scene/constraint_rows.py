"""An actor's constraint rows: adding them with sensible defaults, finding them by id, path curves.

Each row (``VSPRITES_PG_constraint``) gets a ``uid`` when it is made. The
exported spec carries it as the constraint's ``id`` and the solve's cost rows
echo it, so a cost, an error or a click in the panel leads back to the row and
to the curve or empty it names.
"""

import math
import uuid

import bpy

from ..core.costs.footage import run_motion
from ..core.errors import VideoSpritesError
from .libraries import actor_library

__all__ = ["new_uid", "add_constraint", "find_constraint", "constraint_sources", "source_object", "label",
           "make_path_curve", "fit_length_to_path", "PATH_TIME_MARGIN"]

#: a new path gets this much more time than the footage's usual walk needs for it
PATH_TIME_MARGIN = 1.3

#: how a new row of each kind starts
_DEFAULTS = {
    "PATH": {"angle_strength": 1.0, "distance_strength": 1000.0, "remaining_strength": 1000.0},
    "LOCATION": {"strength": 10.0},
    "AVOID": {"strength": 100.0, "d_min": 0.3},
    "FOLLOW": {"strength": 2000.0},
    "POSE": {"strength": 5.0},
    "LENGTH": {"strength": 2.0},
    "SPEED": {"strength": 0.05},
    # A hold is over frames of its own ("hold 3 s, then walk the path"): a range, not the whole actor.
    "HOLD": {"strength": 1000.0, "radius": 0.05, "window_mode": "RANGE"},
}


def new_uid():
    """A fresh constraint id (random: ids only need to be unique, results do not depend on them)."""
    return uuid.uuid4().hex[:12]


def add_constraint(obj, kind, name=None):
    """Append a ``kind`` row to actor ``obj`` with its defaults, make it active and return it."""
    rows = obj.video_sprites_actor.constraints
    row = rows.add()
    row.kind = kind
    row.uid = new_uid()
    for key, value in _DEFAULTS.get(kind, {}).items():
        setattr(row, key, value)
    row.frame_start, row.frame_end = obj.video_sprites_actor.frame_start, obj.video_sprites_actor.frame_end
    row.at_frame = obj.video_sprites_actor.frame_end
    row.min_length = max(1, obj.video_sprites_actor.frame_end - obj.video_sprites_actor.frame_start + 1)
    row.name = name or kind.title()
    obj.video_sprites_actor.active_constraint = len(rows) - 1
    return row


def find_constraint(scene, uid, actor=None):
    """``(actor object, row index, row)`` of the constraint ``uid``, or ``(None, -1, None)``.

    A duplicated actor copies its rows' ids; ``actor`` (a name) says which copy is meant.
    """
    if uid and actor:
        obj = scene.objects.get(actor)
        settings = getattr(obj, "video_sprites_actor", None) if obj is not None else None
        if settings is not None and settings.is_actor:
            for i, row in enumerate(settings.constraints):
                if row.uid == uid:
                    return obj, i, row
    if uid:
        for obj in scene.objects:
            settings = getattr(obj, "video_sprites_actor", None)
            if settings is None or not settings.is_actor:
                continue
            for i, row in enumerate(settings.constraints):
                if row.uid == uid:
                    return obj, i, row
    return None, -1, None


def label(row):
    """How a row is named to a person: its name, else its kind."""
    return row.name or row.kind.title()


def constraint_sources(scene):
    """uid -> (actor object name, row label, kind) for every constraint row of the scene."""
    out = {}
    for obj in scene.objects:
        settings = getattr(obj, "video_sprites_actor", None)
        if settings is None or not settings.is_actor:
            continue
        for row in settings.constraints:
            if row.uid:
                out[row.uid] = (obj.name, label(row), row.kind)
    return out


def source_object(row):
    """The Blender object a row is authored with (its curve, target, leader, other actor), or None."""
    return {"PATH": row.curve, "LOCATION": row.target if row.target_mode == "OBJECT" else None,
            "AVOID": row.other if row.avoid_mode == "ACTOR" else None, "FOLLOW": row.leader}.get(row.kind)


def make_path_curve(collection, start, shape="CIRCLE", size=1.0, name="Path"):
    """A ground-level Bezier curve whose first point is ``start`` (x, y).

    ``CIRCLE``: radius ``size``, walked counter-clockwise from its lowest point,
    so an actor standing at ``start`` sets off along it. ``LINE``: ``size``
    metres along +X.
    """
    curve = bpy.data.curves.new(name, "CURVE")
    curve.dimensions = "3D"
    curve.resolution_u = 12
    spline = curve.splines.new("BEZIER")
    sx, sy = float(start[0]), float(start[1])
    if shape == "CIRCLE":
        r = float(size)
        cx, cy = sx, sy + r
        spline.bezier_points.add(3)
        k = 4.0 / 3.0 * math.tan(math.pi / 8.0) * r  # handle length of a 4-point circle
        for i, bp in enumerate(spline.bezier_points):
            a = -math.pi / 2 + i * math.pi / 2
            px, py = cx + r * math.cos(a), cy + r * math.sin(a)
            tx, ty = -math.sin(a), math.cos(a)
            bp.co = (px, py, 0.0)
            bp.handle_left_type = bp.handle_right_type = "ALIGNED"
            bp.handle_left = (px - k * tx, py - k * ty, 0.0)
            bp.handle_right = (px + k * tx, py + k * ty, 0.0)
        spline.use_cyclic_u = True
    elif shape == "LINE":
        spline.bezier_points.add(1)
        for bp, x in zip(spline.bezier_points, (sx, sx + float(size))):
            bp.co = (x, sy, 0.0)
            bp.handle_left_type = bp.handle_right_type = "VECTOR"
        spline.use_cyclic_u = False
    else:
        raise ValueError(f"unknown path shape {shape!r}")
    obj = bpy.data.objects.new(name, curve)
    collection.objects.link(obj)
    return obj


def fit_length_to_path(obj, path_length):
    """Raise actor ``obj``'s Max Length to the frames its footage's usual walk takes over ``path_length``.

    A slow subject (a mouse walks about 8 cm/s) needs more frames for a path
    than the scene's range may give; a new path that cannot be walked in the
    frames allowed would leave the solve unmet from the start. The frames are
    the path's length at the footage's usual speed
    (:func:`core.costs.footage.run_motion`), times :data:`PATH_TIME_MARGIN`.

    Returns
    -------
    (int, float) or None
        The new Max Length and the usual speed (m/s) when it was raised;
        None when the frames allowed suffice or the library cannot tell
        (none chosen, or no natural runs that move).
    """
    try:
        _, lib = actor_library(obj)
    except VideoSpritesError:
        return None
    usual = run_motion(lib.successor, lib.displacement, lib.fps)["usual_speed"]
    if not usual > 0:
        return None
    s = obj.video_sprites_actor
    allowed = s.max_length or (s.frame_end - s.frame_start + 1)
    need = int(math.ceil(PATH_TIME_MARGIN * float(path_length) / usual * lib.fps))
    if need <= allowed:
        return None
    s.max_length = need
    return need, usual
